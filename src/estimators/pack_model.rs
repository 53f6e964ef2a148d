//! [`FilterModel::propagation`] for a pack of filters of a bank, one per
//! lane of a [`Pack`]: the wheel torques with their derivatives, the
//! momentum, the Jacobian and the RK4 stages of four filters at once.
//!
//! A bank's filters share the spacecraft, the health assumed for the
//! wheels their hypotheses do not estimate, the command and the sample
//! interval; only their states and hypotheses differ. Each operation of
//! the scalar model (`model.rs`, through `nalgebra`'s products, whose
//! order of summation is written out here) becomes the same operation on
//! each lane, the branches of the wheel law become selections, and the
//! `tanh` and `exp` of the friction law are `libm`'s lane by lane
//! ([`super::pack_math`]), so every lane's result equals the scalar
//! propagation of its filter bit for bit (tested, and by the banks' path
//! tests). A lane whose sample is stiff is left to the scalar model (its
//! linearly implicit steps are its own).

use nalgebra::{SMatrix, SVector};

use super::lanes::{fill, Mat, Pack, LANES};
use super::model::{FilterModel, Hypothesis, Propagation, STIFF_STEP};
#[cfg(target_arch = "x86_64")]
use super::pack_math::Avx2;
use super::pack_math::{LaneMath, Portable};
use crate::models::wheel::STRIBECK_CUTOFF;
use crate::models::{Cause, WheelHealth};

#[inline(always)]
fn lanes(mut f: impl FnMut(usize) -> f64) -> Pack {
    let mut p = [0.0; LANES];
    for (l, v) in p.iter_mut().enumerate() {
        *v = f(l);
    }
    Pack(p)
}

#[inline(always)]
fn splat(v: f64) -> Pack {
    Pack([v; LANES])
}

#[inline(always)]
fn neg(a: Pack) -> Pack {
    lanes(|l| -a.0[l])
}

/// A mask: all ones in a lane where a condition holds, zero elsewhere
/// (so selections are bitwise, and compile to vector instructions).
#[derive(Clone, Copy)]
#[repr(C, align(32))]
struct Mask([u64; LANES]);

impl Mask {
    #[inline(always)]
    fn of(mut f: impl FnMut(usize) -> bool) -> Self {
        let mut m = [0u64; LANES];
        for (l, v) in m.iter_mut().enumerate() {
            *v = if f(l) { u64::MAX } else { 0 };
        }
        Mask(m)
    }
    #[inline(always)]
    fn and(self, o: Mask) -> Mask {
        Mask::from_bits(|l| self.0[l] & o.0[l])
    }
    #[inline(always)]
    fn or(self, o: Mask) -> Mask {
        Mask::from_bits(|l| self.0[l] | o.0[l])
    }
    #[inline(always)]
    fn from_bits(mut f: impl FnMut(usize) -> u64) -> Self {
        let mut m = [0u64; LANES];
        for (l, v) in m.iter_mut().enumerate() {
            *v = f(l);
        }
        Mask(m)
    }
    #[inline(always)]
    fn lane(&self, l: usize) -> bool {
        self.0[l] != 0
    }
}

/// `a` where `m`, else `b`, lane by lane (bitwise).
#[inline(always)]
fn pick(m: Mask, a: Pack, b: Pack) -> Pack {
    lanes(|l| f64::from_bits((m.0[l] & a.0[l].to_bits()) | (!m.0[l] & b.0[l].to_bits())))
}

/// Lanes where `a < b`.
#[inline(always)]
fn gt(a: Pack, b: Pack) -> Mask {
    Mask::of(|l| a.0[l] > b.0[l])
}

/// Lanes where `a >= b`.
#[inline(always)]
fn ge(a: Pack, b: Pack) -> Mask {
    Mask::of(|l| a.0[l] >= b.0[l])
}

#[inline(always)]
fn abs(a: Pack) -> Pack {
    lanes(|l| a.0[l].abs())
}

/// `nalgebra`'s `m x` for a constant 3 × C matrix (column-major) and a
/// vector of lanes: `y = m₀ x₀`, then `y = m_j x_j + y` column by column.
#[inline(always)]
fn gemv<const C: usize>(m: &[[f64; 3]; C], x: &[Pack; C]) -> [Pack; 3] {
    let mut y: [Pack; 3] = fill(x[0], |r| splat(m[0][r]) * x[0]);
    for j in 1..C {
        for r in 0..3 {
            y[r] = splat(m[j][r]) * x[j] + y[r];
        }
    }
    y
}

/// [`gemv`] of a matrix of lanes and a constant vector.
#[inline(always)]
fn gemv_lanes(m: &[[Pack; 3]; 3], x: &[f64; 3]) -> [Pack; 3] {
    let mut y: [Pack; 3] = fill(m[0][0], |r| m[0][r] * splat(x[0]));
    for j in 1..3 {
        for r in 0..3 {
            y[r] = m[j][r] * splat(x[j]) + y[r];
        }
    }
    y
}

/// `nalgebra`'s dot product of 3-vectors, `(a₀b₀ + a₁b₁) + a₂b₂`.
#[inline(always)]
fn dot3(a: &[f64; 3], b: &[Pack; 3]) -> Pack {
    splat(a[0]) * b[0] + splat(a[1]) * b[1] + splat(a[2]) * b[2]
}

/// `[a ×]` as `math::skew` builds it (its zeros included), column-major.
#[inline(always)]
fn skew(a: &[Pack; 3]) -> [[Pack; 3]; 3] {
    let o = splat(0.0);
    [[o, a[2], neg(a[1])], [neg(a[2]), o, a[0]], [a[1], neg(a[0]), o]]
}

/// What each lane's hypothesis makes of one wheel.
#[derive(Clone, Copy)]
struct WheelLanes {
    /// The lane's hypothesis estimates this wheel.
    target: Mask,
    /// ... and `θ` is its delivered torque (EMMAE).
    delivered: Mask,
    /// ... and `θ` is this health parameter (MEMMAE's causes).
    motor_scale: Mask,
    bias: Mask,
    viscous: Mask,
    coulomb: Mask,
    /// `delivered` or `bias`: `∂τ/∂θ = 1`.
    unit: Mask,
    /// The wheel's health where `θ` does not replace it: the base health,
    /// or the nominal wheel on the hypothesis wheel.
    health_motor_scale: Pack,
    health_bias: Pack,
    health_viscous: Pack,
    health_coulomb: Pack,
    dead: Mask,
}

/// A bank's model for a pack of hypotheses, one per lane.
pub(crate) struct PackModel<'m, 'a, const N: usize> {
    models: [&'m FilterModel<'a, N>; LANES],
    wheels: [WheelLanes; N],
}

/// The propagations of a pack: each lane's, or `None` where its sample is
/// stiff (for the scalar model to propagate).
pub(crate) type PackPropagation<const SS: usize> = [Option<Propagation<SS>>; LANES];

impl<'m, 'a, const N: usize> PackModel<'m, 'a, N> {
    /// The model of the lanes' hypotheses (one filter model per lane, all
    /// of the same spacecraft and base health).
    pub(crate) fn new(models: [&'m FilterModel<'a, N>; LANES]) -> Self {
        let sc = models[0].sc;
        let targets: [Option<usize>; LANES] = fill(None, |l| models[l].hypothesis.wheel());
        let cause = |l: usize| match models[l].hypothesis {
            Hypothesis::Cause { cause, .. } => Some(cause),
            _ => None,
        };
        let delivered = Mask::of(|l| {
            matches!(models[l].hypothesis, Hypothesis::DeliveredTorque { .. })
        });
        let mut wheels = [None; N];
        for (i, w) in wheels.iter_mut().enumerate() {
            let on = Mask::of(|l| targets[l] == Some(i));
            let by = |c: Cause| on.and(Mask::of(|l| cause(l) == Some(c)));
            let nominal = WheelHealth::nominal(&sc.wheels()[i]);
            let health = |l: usize| {
                if on.lane(l) {
                    nominal
                } else {
                    models[l].base[i]
                }
            };
            let bias = by(Cause::Bias);
            *w = Some(WheelLanes {
                target: on,
                delivered: on.and(delivered),
                motor_scale: by(Cause::MotorConstant),
                bias,
                viscous: by(Cause::Viscous),
                coulomb: by(Cause::Coulomb),
                unit: on.and(delivered).or(bias),
                health_motor_scale: lanes(|l| health(l).motor_scale),
                health_bias: lanes(|l| health(l).bias),
                health_viscous: lanes(|l| health(l).viscous),
                health_coulomb: lanes(|l| health(l).coulomb),
                dead: Mask::of(|l| health(l).dead),
            });
        }
        Self {
            models,
            wheels: wheels.map(|w| w.expect("every wheel set")),
        }
    }

    /// The net wheel torques and, with `DERIVATIVES`, their derivatives by
    /// each wheel's own speed and by `θ` (`FilterModel::torques_body`).
    #[inline(always)]
    fn torques<const DERIVATIVES: bool>(
        &self,
        math: impl LaneMath,
        speed: &[Pack; N],
        theta: Pack,
        u: &SVector<f64, N>,
    ) -> ([Pack; N], [Pack; N], [Pack; N]) {
        let sc = self.models[0].sc;
        let mut tau = [splat(0.0); N];
        let mut d_speed = [splat(0.0); N];
        let mut d_theta = [splat(0.0); N];
        for i in 0..N {
            let wl = &self.wheels[i];
            let p = &sc.wheels()[i];
            let law = sc.law(i);
            let (inv_eps, inv_ws, inv_ws2) = law.friction_reciprocals();
            let w = speed[i];
            let viscous = pick(wl.viscous, theta, wl.health_viscous);
            let coulomb = pick(wl.coulomb, theta, wl.health_coulomb);
            // friction (WheelLaw::friction_terms, friction_parts)
            let s = math.tanh(w * splat(inv_eps));
            let x = w * splat(inv_ws);
            let cut = gt(x * x, splat(STRIBECK_CUTOFF));
            let e = math.exp(pick(cut, splat(0.0), neg(x) * x));
            let stribeck = pick(cut, splat(0.0), splat(p.stribeck) * e);
            let f = viscous * w + s * (coulomb + stribeck);
            // motor (WheelLaw::motor_torque): the command's current is the
            // same in every lane
            let current = law.commanded_current(u[i]);
            let motor_scale = pick(wl.motor_scale, theta, wl.health_motor_scale);
            let bias = pick(wl.bias, theta, wl.health_bias);
            let m = motor_scale * splat(p.motor_constant) * splat(current) + bias;
            let limited = ge(abs(w), splat(p.max_speed)).and(gt(m * w, splat(0.0)));
            let motor = pick(wl.dead.or(limited), splat(0.0), m);
            tau[i] = pick(wl.delivered, theta, motor) - f;
            if DERIVATIVES {
                let ds = (splat(1.0) - s * s) * splat(inv_eps);
                let df = viscous
                    + ds * (coulomb + stribeck)
                    + s * stribeck * (splat(-2.0) * w * splat(inv_ws2));
                d_speed[i] = neg(df);
                let gain = splat(p.motor_constant * current);
                d_theta[i] = pick(
                    wl.unit,
                    splat(1.0),
                    pick(
                        wl.motor_scale,
                        gain,
                        pick(wl.viscous, neg(w), pick(wl.coulomb, neg(s), splat(0.0))),
                    ),
                );
            }
        }
        (tau, d_speed, d_theta)
    }

    /// `H = J ω + A (Js ∘ W)`.
    #[inline(always)]
    fn momentum(&self, w: &[Pack; 3], speed: &[Pack; N]) -> [Pack; 3] {
        let sc = self.models[0].sc;
        let js = sc.wheel_inertias();
        let a = gemv(&sc.inertia().data.0, w);
        let stored: [Pack; N] = fill(splat(0.0), |i| splat(js[i]) * speed[i]);
        let b = gemv(&sc.axes().data.0, &stored);
        fill(a[0], |r| a[r] + b[r])
    }

    /// `dx/dt` at `x` from its torques and momentum
    /// (`FilterModel::derivative_at`).
    #[inline(always)]
    fn derivative_at<const SS: usize>(
        &self,
        x: &[Pack; SS],
        tau: &[Pack; N],
        h: &[Pack; 3],
    ) -> [Pack; SS] {
        let sc = self.models[0].sc;
        let (axes, js) = (&sc.axes().data.0, sc.wheel_inertias());
        let w = [x[0], x[1], x[2]];
        let cross = [
            w[1] * h[2] - w[2] * h[1],
            w[2] * h[0] - w[0] * h[2],
            w[0] * h[1] - w[1] * h[0],
        ];
        let at = gemv(axes, tau);
        let mut v = [splat(0.0); 3];
        for r in 0..3 {
            v[r] = splat(0.0) - cross[r] - at[r];
        }
        let dw = gemv(&sc.body_inertia_inv().data.0, &v);
        let mut f = [splat(0.0); SS];
        f[..3].copy_from_slice(&dw);
        for i in 0..N {
            f[3 + i] = tau[i] / splat(js[i]) - dot3(&axes[i], &dw);
        }
        f
    }

    /// `∂f/∂x` (`FilterModel::jacobian_at`), column-major.
    #[inline(always)]
    fn jacobian_at<const SS: usize>(
        &self,
        x: &[Pack; SS],
        d_speed: &[Pack; N],
        d_theta: &[Pack; N],
        h: &[Pack; 3],
    ) -> Mat<Pack, SS> {
        let sc = self.models[0].sc;
        let (axes, js) = (&sc.axes().data.0, sc.wheel_inertias());
        let jbi = &sc.body_inertia_inv().data.0;
        let inertia = &sc.inertia().data.0;
        let biax = &sc.body_inertia_inv_axes().data.0;
        let w = [x[0], x[1], x[2]];
        let wx = skew(&w);
        let sh = skew(h);
        // J_b⁻¹ ([H×] − [ω×] J), column by column
        let mut dw_dw = [[splat(0.0); 3]; 3];
        for j in 0..3 {
            let wj = gemv_lanes(&wx, &inertia[j]);
            let mut m = [splat(0.0); 3];
            for r in 0..3 {
                m[r] = sh[j][r] - wj[r];
            }
            dw_dw[j] = gemv(jbi, &m);
        }
        let mut a = [[splat(0.0); SS]; SS];
        for c in 0..3 {
            a[c][..3].copy_from_slice(&dw_dw[c]);
        }
        let mut dw_dspeed = [[splat(0.0); 3]; N];
        for i in 0..N {
            let axis = &axes[i];
            let t = gemv_lanes(&wx, axis);
            let mut v = [splat(0.0); 3];
            for r in 0..3 {
                v[r] = neg(t[r]) * splat(js[i]) - splat(axis[r]) * d_speed[i];
            }
            dw_dspeed[i] = gemv(jbi, &v);
        }
        for i in 0..N {
            a[3 + i][..3].copy_from_slice(&dw_dspeed[i]);
        }
        // −J_b⁻¹ a_j ∂τ_j/∂θ for each lane's hypothesis wheel j (zero
        // where there is none)
        let mut has_target = Mask::of(|_| false);
        let mut dw_dtheta = [splat(0.0); 3];
        for j in 0..N {
            let on = self.wheels[j].target;
            has_target = has_target.or(on);
            for r in 0..3 {
                let v = splat(0.0) - splat(biax[j][r]) * d_theta[j];
                dw_dtheta[r] = pick(on, v, dw_dtheta[r]);
            }
        }
        a[N + 3][..3].copy_from_slice(&dw_dtheta);
        for i in 0..N {
            let axis = &axes[i];
            for c in 0..3 {
                a[c][3 + i] = neg(dot3(axis, &dw_dw[c]));
            }
            for k in 0..N {
                let own = if i == k {
                    d_speed[i] / splat(js[i])
                } else {
                    splat(0.0)
                };
                a[3 + k][3 + i] = own - dot3(axis, &dw_dspeed[k]);
            }
            let own = pick(
                self.wheels[i].target,
                d_theta[i] / splat(js[i]),
                splat(0.0),
            );
            let entry = own - dot3(axis, &dw_dtheta);
            a[N + 3][3 + i] = pick(has_target, entry, splat(0.0));
        }
        a
    }

    /// `dx/dt` at `x` (`FilterModel::derivative`).
    #[inline(always)]
    fn derivative<const SS: usize>(
        &self,
        math: impl LaneMath,
        x: &[Pack; SS],
        u: &SVector<f64, N>,
    ) -> [Pack; SS] {
        let speed: [Pack; N] = fill(x[3], |i| x[3 + i]);
        let (tau, _, _) = self.torques::<false>(math, &speed, x[N + 3], u);
        let h = self.momentum(&[x[0], x[1], x[2]], &speed);
        self.derivative_at(x, &tau, &h)
    }

    /// Each lane's [`FilterModel::propagation`] from its state `xs[l]`,
    /// into `out[l]`: `None` where the sample is stiff.
    #[inline(always)]
    pub(crate) fn propagation<const SS: usize>(
        &self,
        math: impl LaneMath,
        xs: [&SVector<f64, SS>; LANES],
        u: &SVector<f64, N>,
        dt: f64,
        substeps: u32,
        out: &mut PackPropagation<SS>,
    ) {
        const { assert!(SS == N + 4) };
        let sc = self.models[0].sc;
        let js = sc.wheel_inertias();
        let x: [Pack; SS] = fill(splat(0.0), |i| lanes(|l| xs[l][i]));
        let speed: [Pack; N] = fill(x[3], |i| x[3 + i]);
        let (tau, d_speed, d_theta) = self.torques::<true>(math, &speed, x[N + 3], u);
        let mut pole = splat(0.0);
        for i in 0..N {
            pole = lanes(|l| pole.0[l].max(d_speed[i].0[l].abs() / js[i]));
        }
        let stiff: [bool; LANES] = fill(false, |l| pole.0[l] * dt > STIFF_STEP);
        let w = [x[0], x[1], x[2]];
        let h = self.momentum(&w, &speed);
        let mut ac = self.jacobian_at(&x, &d_speed, &d_theta, &h);
        for col in ac.iter_mut() {
            for v in col.iter_mut().take(SS - 1) {
                *v = *v * splat(dt);
            }
        }
        let k1 = self.derivative_at(&x, &tau, &h);
        let lane_vector = |v: &[Pack; SS], l: usize| {
            let mut o = SVector::<f64, SS>::zeros();
            for i in 0..SS {
                o[i] = v[i].0[l];
            }
            o
        };
        let linear: [bool; LANES] = fill(false, |l| {
            substeps == 0 && !stiff[l] && {
                let mut sp = SVector::<f64, N>::zeros();
                for i in 0..N {
                    sp[i] = speed[i].0[l];
                }
                self.models[l].linear_over(&sp, &lane_vector(&k1, l), dt)
            }
        });
        let ac_of = |l: usize| {
            let mut o = SMatrix::<f64, SS, SS>::zeros();
            for c in 0..SS {
                for r in 0..SS {
                    o.data.0[c][r] = ac[c][r].0[l];
                }
            }
            o
        };
        let mut y = x;
        if (0..LANES).any(|l| !stiff[l] && !linear[l]) {
            let n = substeps.max(1);
            let hstep = dt / f64::from(n);
            let (half, sixth) = (splat(hstep / 2.0), splat(hstep / 6.0));
            let along = |y: &[Pack; SS], k: &[Pack; SS], s: Pack| -> [Pack; SS] {
                fill(y[0], |i| y[i] + k[i] * s)
            };
            for step in 0..n {
                let k1 = if step == 0 {
                    k1
                } else {
                    self.derivative(math, &y, u)
                };
                let k2 = self.derivative(math, &along(&y, &k1, half), u);
                let k3 = self.derivative(math, &along(&y, &k2, half), u);
                let k4 = self.derivative(math, &along(&y, &k3, splat(hstep)), u);
                for i in 0..SS {
                    y[i] = y[i] + (k1[i] + (k2[i] + k3[i]) * splat(2.0) + k4[i]) * sixth;
                }
            }
        }
        for (l, o) in out.iter_mut().enumerate() {
            *o = if stiff[l] {
                None
            } else if linear[l] {
                Some(Propagation::Linear {
                    ac: ac_of(l),
                    g: {
                        let mut g = SVector::<f64, SS>::zeros();
                        for i in 0..SS {
                            g[i] = k1[i].0[l] * dt;
                        }
                        g
                    },
                })
            } else {
                Some(Propagation::Explicit {
                    y: lane_vector(&y, l),
                    ac: ac_of(l),
                })
            };
        }
    }
}

/// [`PackModel::propagation`] compiled for AVX2 (four `f64` lanes per
/// instruction).
///
/// # Safety
/// The processor must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(unsafe_code)]
unsafe fn propagation_avx2<const N: usize, const SS: usize>(
    model: &PackModel<'_, '_, N>,
    xs: [&SVector<f64, SS>; LANES],
    u: &SVector<f64, N>,
    dt: f64,
    substeps: u32,
    out: &mut PackPropagation<SS>,
) {
    // SAFETY: this function runs only where the processor supports AVX2
    let math = unsafe { Avx2::new() };
    model.propagation(math, xs, u, dt, substeps, out)
}

/// [`PackModel::propagation`] on AVX2 where `avx2` (the caller has found
/// the processor to support it), else on the build's baseline target.
#[inline(never)]
pub(crate) fn propagation_on<const N: usize, const SS: usize>(
    avx2: bool,
    model: &PackModel<'_, '_, N>,
    xs: [&SVector<f64, SS>; LANES],
    u: &SVector<f64, N>,
    dt: f64,
    substeps: u32,
    out: &mut PackPropagation<SS>,
) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: the caller has found the processor to support AVX2.
        #[allow(unsafe_code)]
        return unsafe { propagation_avx2(model, xs, u, dt, substeps, out) };
    }
    let _ = avx2;
    model.propagation(Portable, xs, u, dt, substeps, out)
}
