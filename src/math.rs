//! Attitude and small numeric helpers shared by the plant, the controller and
//! the estimators.
//!
//! Quaternions follow the method docs, Conventions: `q = [q1, q2, q3, q4]`, vector part first,
//! scalar last, rotating inertial into body coordinates. The product is the
//! one for which `A(q ⊗ p) = A(q) A(p)` (Markley & Crassidis, *Fundamentals of
//! Spacecraft Attitude Determination and Control*, eq. 2.82), so that the
//! kinematics of paper eq. 3 (typo fixed) read `dq/dt = ½ Ω(ω) q = ½ [ω; 0] ⊗ q`.

use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

/// Quaternion `[q1, q2, q3, q4]`, scalar last.
pub type Quat = Vector4<f64>;

/// The identity attitude.
pub fn quat_identity() -> Quat {
    Vector4::new(0.0, 0.0, 0.0, 1.0)
}

/// `Ω(ω)` of paper eq. 3 with its typo fixed (the method docs: Conventions).
pub fn omega_matrix(w: &Vector3<f64>) -> Matrix4<f64> {
    let (wx, wy, wz) = (w.x, w.y, w.z);
    Matrix4::new(
        0.0, wz, -wy, wx, //
        -wz, 0.0, wx, wy, //
        wy, -wx, 0.0, wz, //
        -wx, -wy, -wz, 0.0,
    )
}

/// The attitude rate `dq/dt = ½ Ω(ω) q`, written out: the products of
/// `Ω`'s nonzero entries in the order the matrix product sums them, so
/// the same numbers as `omega_matrix(w) * q * 0.5` (tested bit for bit)
/// without forming the 4 x 4 matrix or multiplying its zeros (the plant's
/// derivative, 40 times a sample).
#[inline]
pub fn quat_rate(w: &Vector3<f64>, q: &Quat) -> Quat {
    let (wx, wy, wz) = (w.x, w.y, w.z);
    Vector4::new(
        (wz * q[1] - wy * q[2] + wx * q[3]) * 0.5,
        (-wz * q[0] + wx * q[2] + wy * q[3]) * 0.5,
        (wy * q[0] - wx * q[1] + wz * q[3]) * 0.5,
        (-wx * q[0] - wy * q[1] - wz * q[2]) * 0.5,
    )
}

/// Quaternion product with `A(q ⊗ p) = A(q) A(p)`.
pub fn quat_mul(q: &Quat, p: &Quat) -> Quat {
    let qv = Vector3::new(q[0], q[1], q[2]);
    let pv = Vector3::new(p[0], p[1], p[2]);
    let v = pv * q[3] + qv * p[3] - qv.cross(&pv);
    Vector4::new(v.x, v.y, v.z, q[3] * p[3] - qv.dot(&pv))
}

/// Conjugate (the inverse of a unit quaternion).
pub fn quat_conj(q: &Quat) -> Quat {
    Vector4::new(-q[0], -q[1], -q[2], q[3])
}

/// Unit quaternion with the sign chosen so that `q4 >= 0` (the method docs: Conventions).
pub fn quat_canonical(q: &Quat) -> Quat {
    let n = q.norm();
    let q = q / n;
    if q[3] < 0.0 {
        -q
    } else {
        q
    }
}

/// Attitude matrix `A(q)`: `v_body = A(q) v_inertial`.
pub fn quat_to_dcm(q: &Quat) -> Matrix3<f64> {
    let v = Vector3::new(q[0], q[1], q[2]);
    let s = q[3];
    Matrix3::identity() * (s * s - v.dot(&v)) + v * v.transpose() * 2.0 - skew(&v) * (2.0 * s)
}

/// Skew-symmetric cross-product matrix: `skew(a) b = a × b`.
pub fn skew<T: nalgebra::RealField + Copy>(a: &Vector3<T>) -> Matrix3<T> {
    let o = T::zero();
    Matrix3::new(o, -a.z, a.y, a.z, o, -a.x, -a.y, a.x, o)
}

/// Quaternion of a rotation by the vector `theta` (axis × angle, rad): the
/// frame rotation whose attitude matrix is `exp(-[theta ×])`.
pub fn quat_from_rotation_vector(theta: &Vector3<f64>) -> Quat {
    let angle = theta.norm();
    if angle < 1e-12 {
        return quat_canonical(&Vector4::new(
            theta.x / 2.0,
            theta.y / 2.0,
            theta.z / 2.0,
            1.0,
        ));
    }
    let (s, c) = (libm::sin(angle / 2.0), libm::cos(angle / 2.0));
    let axis = theta / angle;
    Vector4::new(axis.x * s, axis.y * s, axis.z * s, c)
}

/// Quaternion from Euler angles `[roll, pitch, yaw]` in radians, sequence
/// 3-2-1 (yaw about z, then pitch about y, then roll about x; the method docs: Conventions), so
/// that `A(q) = R1(roll) R2(pitch) R3(yaw)`.
pub fn quat_from_euler321(roll: f64, pitch: f64, yaw: f64) -> Quat {
    let (sr, cr) = (libm::sin(roll / 2.0), libm::cos(roll / 2.0));
    let (sp, cp) = (libm::sin(pitch / 2.0), libm::cos(pitch / 2.0));
    let (sy, cy) = (libm::sin(yaw / 2.0), libm::cos(yaw / 2.0));
    quat_canonical(&Vector4::new(
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ))
}

/// Euler angles `[roll, pitch, yaw]` (rad, 3-2-1) of a quaternion.
pub fn quat_to_euler321(q: &Quat) -> Vector3<f64> {
    let a = quat_to_dcm(q);
    // A = R1(roll) R2(pitch) R3(yaw): A[0][2] = -sin(pitch),
    // A[1][2] = sin(roll) cos(pitch), A[2][2] = cos(roll) cos(pitch),
    // A[0][1] = cos(pitch) sin(yaw), A[0][0] = cos(pitch) cos(yaw).
    let pitch = libm::asin((-a[(0, 2)]).clamp(-1.0, 1.0));
    let roll = libm::atan2(a[(1, 2)], a[(2, 2)]);
    let yaw = libm::atan2(a[(0, 1)], a[(0, 0)]);
    Vector3::new(roll, pitch, yaw)
}

/// Rotation angle (rad, in `[0, π]`) between two attitudes.
pub fn quat_angle_between(q: &Quat, p: &Quat) -> f64 {
    let e = quat_mul(q, &quat_conj(p));
    let v = Vector3::new(e[0], e[1], e[2]).norm();
    2.0 * libm::atan2(v, libm::fabs(e[3]))
}

/// The smooth sign of the method docs: Plant, `tanh(x / eps)`.
pub fn smooth_sign(x: f64, eps: f64) -> f64 {
    libm::tanh(x / eps)
}

/// Derivative of [`smooth_sign`] with respect to `x`.
pub fn smooth_sign_derivative(x: f64, eps: f64) -> f64 {
    let t = libm::tanh(x / eps);
    (1.0 - t * t) / eps
}

/// The smallest eigenvalue of the symmetric 3 × 3 `m`, from below: the
/// largest shift `s` (bisected to the last bit) for which `m − s I` has a
/// Cholesky factor. Setup code (the spacecraft's validation, the screen's
/// acceleration bound) needs no more than this, and a Cholesky factor is
/// small code where an eigenvalue solver is 3.9 KB of the Cortex-M4F's
/// flash. The search starts from Gershgorin's bracket, `min_i (m_ii −
/// Σ_j≠i |m_ij|) ≤ λ_min ≤ min_i m_ii`. NaN for a non-finite `m`.
pub fn smallest_eigenvalue(m: &Matrix3<f64>) -> f64 {
    if !m.iter().all(|v| v.is_finite()) {
        return f64::NAN;
    }
    let row = |i: usize| {
        m[(i, i)]
            - (0..3)
                .filter(|&j| j != i)
                .map(|j| libm::fabs(m[(i, j)]))
                .sum::<f64>()
    };
    let mut lo = min(min(row(0), row(1)), row(2));
    let mut hi = min(min(m[(0, 0)], m[(1, 1)]), m[(2, 2)]);
    let definite = |s: f64| (m - Matrix3::identity() * s).cholesky().is_some();
    // Gershgorin's bound is one the factorization can miss by rounding:
    // step it down until it factors
    let mut step = f64::EPSILON * libm::fabs(lo) + f64::MIN_POSITIVE;
    while !definite(lo) {
        lo -= step;
        step *= 2.0;
        if !lo.is_finite() {
            return f64::NAN;
        }
    }
    while hi > lo {
        let mid = lo + 0.5 * (hi - lo);
        if mid <= lo || mid >= hi {
            break;
        }
        if definite(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// The largest eigenvalue of the symmetric 3 × 3 `m`, from above (see
/// [`smallest_eigenvalue`]).
pub fn largest_eigenvalue(m: &Matrix3<f64>) -> f64 {
    -smallest_eigenvalue(&-m)
}

/// `a.max(b)` with one result on every target: `b` where `a < b` or `a` is
/// NaN, else `a`. That is what `f64::max` gives on x86-64, ties included
/// (`max(-0.0, 0.0)` is `-0.0`), but `f64::max` may return either zero of
/// a tie and does on other targets (AArch64's `fmaxnm` orders `-0 < +0`),
/// and where doubles are software (the Cortex-M4F) it is a call to libm's
/// `fmax`: a NaN test, a comparison and a multiplication by one. There this
/// is a call to integer comparisons of the bits, with the same results
/// ([`soft`]).
#[inline(always)]
pub fn max(a: f64, b: f64) -> f64 {
    if SOFT_DOUBLES {
        soft::max(a, b)
    } else if a < b || a.is_nan() {
        b
    } else {
        a
    }
}

/// `max(x, 0.0)` (so `-0.0` stays `-0.0` and NaN gives `0.0`), inline
/// integer tests where doubles are software.
#[inline(always)]
pub fn positive_part(x: f64) -> f64 {
    if SOFT_DOUBLES {
        soft::positive_part(x)
    } else {
        max(x, 0.0)
    }
}

/// `a.min(b)` with one result on every target: `b` where `b < a` or `a` is
/// NaN, else `a` (ties give `a`, as `f64::min` on x86-64; libm's `fmin`
/// gives `b`). See [`max`].
#[inline(always)]
pub fn min(a: f64, b: f64) -> f64 {
    if SOFT_DOUBLES {
        soft::min(a, b)
    } else if b < a || a.is_nan() {
        b
    } else {
        a
    }
}

/// `x.is_nan()`, inline integer operations where doubles are software
/// (there `is_nan` is a call to `__aeabi_dcmpun`).
#[inline(always)]
pub fn is_nan(x: f64) -> bool {
    if SOFT_DOUBLES {
        soft::is_nan(x)
    } else {
        x.is_nan()
    }
}

/// Whether doubles are software routines on this target (32-bit Arm: the
/// Cortex-M4F's FPU is single precision). Only the speed of [`max`],
/// [`min`] and [`is_nan`] depends on it, never their results.
const SOFT_DOUBLES: bool = cfg!(target_arch = "arm");

/// IEEE 754 comparisons and selections of doubles in integer arithmetic,
/// for targets whose doubles are software. Their results equal the
/// hardware's on every input (the tests compare them on the host).
pub mod soft {
    const MAGNITUDE: u64 = !(1 << 63);
    const INFINITY: u64 = 0x7ff0_0000_0000_0000;

    /// `x.is_nan()`.
    #[inline(always)]
    pub fn is_nan(x: f64) -> bool {
        x.to_bits() & MAGNITUDE > INFINITY
    }

    /// A key that orders non-NaN doubles as `<` does, with both zeros equal.
    #[inline(always)]
    fn key(x: f64) -> i64 {
        let b = x.to_bits();
        let magnitude = (b & MAGNITUDE) as i64;
        if b >> 63 == 1 {
            -magnitude
        } else {
            magnitude
        }
    }

    /// `a < b`.
    #[inline(always)]
    pub fn lt(a: f64, b: f64) -> bool {
        !is_nan(a) && !is_nan(b) && key(a) < key(b)
    }

    /// [`super::max`]. A call of its own: inline it is 1.8 KB more of
    /// the Cortex-M4F's flash for 1 % fewer instructions per step.
    #[inline(never)]
    pub fn max(a: f64, b: f64) -> f64 {
        if is_nan(a) || lt(a, b) {
            b
        } else {
            a
        }
    }

    /// [`super::positive_part`]: `0.0` for a NaN or a value below zero.
    #[inline(always)]
    pub fn positive_part(x: f64) -> f64 {
        let b = x.to_bits();
        if b & MAGNITUDE > INFINITY || (b >> 63 == 1 && b & MAGNITUDE != 0) {
            0.0
        } else {
            x
        }
    }

    /// [`super::min`].
    #[inline(never)]
    pub fn min(a: f64, b: f64) -> f64 {
        if is_nan(a) || lt(b, a) {
            b
        } else {
            a
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn r1(a: f64) -> Matrix3<f64> {
        let (s, c) = (a.sin(), a.cos());
        Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c)
    }
    fn r2(a: f64) -> Matrix3<f64> {
        let (s, c) = (a.sin(), a.cos());
        Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c)
    }
    fn r3(a: f64) -> Matrix3<f64> {
        let (s, c) = (a.sin(), a.cos());
        Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0)
    }

    #[test]
    fn euler321_matches_elementary_rotations() {
        let (r, p, y) = (0.3, -0.7, 1.9);
        let q = quat_from_euler321(r, p, y);
        let expected = r1(r) * r2(p) * r3(y);
        assert_relative_eq!(quat_to_dcm(&q), expected, epsilon = 1e-14);
        let e = quat_to_euler321(&q);
        assert_relative_eq!(e, Vector3::new(r, p, y), epsilon = 1e-12);
    }

    #[test]
    fn product_composes_attitude_matrices() {
        let q = quat_from_euler321(0.1, 0.2, 0.3);
        let p = quat_from_euler321(-1.0, 0.5, 2.0);
        let lhs = quat_to_dcm(&quat_mul(&q, &p));
        assert_relative_eq!(lhs, quat_to_dcm(&q) * quat_to_dcm(&p), epsilon = 1e-14);
    }

    #[test]
    fn omega_matrix_is_left_product_with_rate() {
        let w = Vector3::new(0.1, -0.2, 0.3);
        let q = quat_from_euler321(0.4, 0.5, -0.6);
        let lhs = omega_matrix(&w) * q;
        let rhs = quat_mul(&Vector4::new(w.x, w.y, w.z, 0.0), &q);
        assert_relative_eq!(lhs, rhs, epsilon = 1e-15);
    }

    #[test]
    fn the_attitude_rate_is_the_matrix_products_bit_for_bit() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            // signed values over many magnitudes, and exact zeros
            let m = ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0;
            match (state >> 3) % 8 {
                0 => 0.0,
                k => m * 10f64.powi(k as i32 - 5),
            }
        };
        for _ in 0..20_000 {
            let w = Vector3::new(next(), next(), next());
            let q = Vector4::new(next(), next(), next(), next());
            let a = quat_rate(&w, &q);
            let b = omega_matrix(&w) * q * 0.5;
            for i in 0..4 {
                // equal as numbers, zeros of either sign included
                assert!(a[i] == b[i], "{w:?} {q:?}: {} against {}", a[i], b[i]);
                if a[i] != 0.0 {
                    assert_eq!(a[i].to_bits(), b[i].to_bits(), "{w:?} {q:?}");
                }
            }
        }
    }

    #[test]
    fn kinematics_rotate_body_about_rate_axis() {
        // Integrate dq/dt = ½Ω(ω)q exactly for a constant rate about z: the
        // body frame turns by +angle about z, so an inertial x vector is seen
        // at -angle in body axes.
        let w = Vector3::new(0.0, 0.0, 0.2);
        let t: f64 = 2.0;
        let m = omega_matrix(&w) * (0.5 * t);
        let q = m.exp() * quat_identity();
        let v = quat_to_dcm(&q) * Vector3::x();
        assert_relative_eq!(
            v,
            Vector3::new((0.4f64).cos(), -(0.4f64).sin(), 0.0),
            epsilon = 1e-12
        );
    }

    #[test]
    fn rotation_vector_and_angle_agree() {
        let th = Vector3::new(0.01, -0.02, 0.015);
        let q = quat_from_rotation_vector(&th);
        assert_relative_eq!(
            quat_angle_between(&q, &quat_identity()),
            th.norm(),
            epsilon = 1e-12
        );
    }

    #[test]
    fn smooth_sign_derivative_matches_finite_difference() {
        for &x in &[-0.3, -0.01, 0.0, 0.02, 1.0] {
            let h = 1e-7;
            let fd = (smooth_sign(x + h, 0.05) - smooth_sign(x - h, 0.05)) / (2.0 * h);
            assert_relative_eq!(smooth_sign_derivative(x, 0.05), fd, epsilon = 1e-6);
        }
    }

    /// Doubles that exercise every branch of [`soft`]: both zeros, both
    /// infinities, NaNs of both signs and payloads, subnormals, neighbours.
    fn awkward() -> Vec<f64> {
        let mut v = vec![
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
            f64::from_bits(0x7ff0_0000_0000_0001),
            f64::from_bits(0xfff8_0000_dead_beef),
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            f64::from_bits(1),
            -f64::from_bits(1),
            f64::MAX,
            f64::MIN,
            1.0,
            -1.0,
            1.0 + f64::EPSILON,
            -1.0 - f64::EPSILON,
            0.1,
            -0.1,
        ];
        // and pseudo-random bit patterns (an LCG), NaNs among them
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        for _ in 0..400 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            v.push(f64::from_bits(state));
        }
        v
    }

    #[test]
    fn integer_comparisons_equal_the_hardware_ones() {
        let v = awkward();
        for &a in &v {
            assert_eq!(soft::is_nan(a), a.is_nan(), "{a:e}");
            for &b in &v {
                assert_eq!(soft::lt(a, b), a < b, "{a:e} < {b:e}");
                // the selections return one of their arguments: compare bits
                let (m, n) = (soft::max(a, b), soft::min(a, b));
                if b == 0.0 && b.is_sign_positive() {
                    assert_eq!(soft::positive_part(a).to_bits(), max(a, b).to_bits());
                    assert_eq!(positive_part(a).to_bits(), max(a, b).to_bits());
                }
                let (hm, hn) = (max(a, b), min(a, b));
                if !(a.is_nan() && b.is_nan()) {
                    assert_eq!(m.to_bits(), hm.to_bits(), "max({a:e}, {b:e})");
                    assert_eq!(n.to_bits(), hn.to_bits(), "min({a:e}, {b:e})");
                }
            }
        }
    }

    #[test]
    fn max_and_min_are_f64s_with_the_ties_fixed() {
        // the values of f64::max and f64::min, NaN handling included
        let v = awkward();
        for &a in &v {
            for &b in &v {
                let (m, n) = (max(a, b), min(a, b));
                if a == b {
                    assert_eq!(m.to_bits(), a.to_bits(), "ties give the first");
                    assert_eq!(n.to_bits(), a.to_bits(), "ties give the first");
                } else if a.is_nan() && b.is_nan() {
                    assert!(m.is_nan() && n.is_nan());
                } else {
                    assert_eq!(m.to_bits(), a.max(b).to_bits(), "max({a:e}, {b:e})");
                    assert_eq!(n.to_bits(), a.min(b).to_bits(), "min({a:e}, {b:e})");
                }
            }
        }
        assert_eq!(max(-0.0, 0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(min(0.0, -0.0).to_bits(), 0);
    }

    #[test]
    fn eigenvalue_bounds_equal_the_eigen_solvers_values() {
        // random symmetric matrices (an LCG), definite and not, and the
        // reference inertia's shapes: a diagonal, equal and near-equal moments
        let mut state: u64 = 7;
        let mut uniform = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64 - 0.5
        };
        let mut cases = vec![
            Matrix3::from_diagonal(&Vector3::new(8.0, 12.0, 10.0)),
            Matrix3::identity() * 3.0,
            Matrix3::new(2.0, 1e-9, 0.0, 1e-9, 2.0, 0.0, 0.0, 0.0, 5.0),
            Matrix3::from_diagonal(&Vector3::new(1e-5, 1e9, 1.0)),
        ];
        for k in 0..300 {
            let a = Matrix3::from_fn(|_, _| uniform()) * 10f64.powi(k % 7 - 3);
            cases.push(a + a.transpose());
            cases.push(a * a.transpose() + Matrix3::identity() * 1e-3);
        }
        for m in &cases {
            let eig = m.symmetric_eigenvalues();
            let scale = m.abs().max();
            let (lo, hi) = (smallest_eigenvalue(m), largest_eigenvalue(m));
            assert!(
                (lo - eig.min()).abs() <= 1e-13 * scale,
                "{m} {lo} {}",
                eig.min()
            );
            assert!(
                (hi - eig.max()).abs() <= 1e-13 * scale,
                "{m} {hi} {}",
                eig.max()
            );
            // from below and above: m - lo I factors, m - hi I does not flip
            assert!((m - Matrix3::identity() * lo).cholesky().is_some());
            assert!((Matrix3::identity() * hi - m).cholesky().is_some());
        }
        assert!(smallest_eigenvalue(&Matrix3::from_element(f64::NAN)).is_nan());
        assert!(smallest_eigenvalue(&Matrix3::from_element(f64::INFINITY)).is_nan());
    }
}
