//! [`FilterModel::propagation`] for a pack of filters of a bank, one per
//! lane: the wheel torques with their derivatives, the momentum, the
//! Jacobian and the RK4 stages of four filters at once.
//!
//! A bank's filters share the spacecraft, the health assumed for the
//! wheels their hypotheses do not estimate, the command and the sample
//! interval; only their states and hypotheses differ. Each operation of
//! the scalar model (`model.rs`, through `nalgebra`'s products, whose
//! order of summation is written out here) becomes the same operation on
//! each lane, the branches of the wheel law become selections, and the
//! `tanh` and `exp` of the friction law are `libm`'s lane by lane
//! ([`Vector`]), so every lane's result equals the scalar propagation of
//! its filter bit for bit (tested, here and by the banks' path tests).
//! The lanes are AVX registers in the function compiled for AVX2
//! ([`Avx`](super::lanes::Avx), each operation one instruction), a
//! [`Pack`](super::lanes::Pack) elsewhere. A bank steps a pack from its
//! filters' states to their updates in lane form (`bank::group_run`); a
//! lane whose sample is stiff is left to the scalar model (its linearly
//! implicit steps are its own).

use nalgebra::{SMatrix, SVector};

#[cfg(all(test, target_arch = "x86_64"))]
use super::lanes::Avx;
#[cfg(test)]
use super::lanes::Pack;
use super::lanes::{fill, Mat, Vector, LANES};
use super::model::{FilterModel, Hypothesis, Propagation, STIFF_STEP};
use crate::models::wheel::STRIBECK_CUTOFF;
use crate::models::{Cause, WheelHealth};

/// `nalgebra`'s `m x` for a constant 3 × C matrix (column-major) and a
/// vector of lanes: `y = m₀ x₀`, then `y = m_j x_j + y` column by column.
#[inline(always)]
fn gemv<T: Vector, const C: usize>(m: &[[f64; 3]; C], x: &[T; C]) -> [T; 3] {
    let mut y: [T; 3] = fill(x[0], |r| T::splat(m[0][r]) * x[0]);
    for j in 1..C {
        for r in 0..3 {
            y[r] = T::splat(m[j][r]) * x[j] + y[r];
        }
    }
    y
}

/// [`gemv`] of a matrix of lanes and a constant vector.
#[inline(always)]
fn gemv_lanes<T: Vector>(m: &[[T; 3]; 3], x: &[f64; 3]) -> [T; 3] {
    let mut y: [T; 3] = fill(m[0][0], |r| m[0][r] * T::splat(x[0]));
    for j in 1..3 {
        for r in 0..3 {
            y[r] = m[j][r] * T::splat(x[j]) + y[r];
        }
    }
    y
}

/// `nalgebra`'s dot product of 3-vectors, `(a₀b₀ + a₁b₁) + a₂b₂`.
#[inline(always)]
fn dot3<T: Vector>(a: &[f64; 3], b: &[T; 3]) -> T {
    T::splat(a[0]) * b[0] + T::splat(a[1]) * b[1] + T::splat(a[2]) * b[2]
}

/// `y + k s`, element by element.
#[inline(always)]
fn along<T: Vector, const SS: usize>(y: &[T; SS], k: &[T; SS], s: T) -> [T; SS] {
    fill(y[0], |i| y[i] + k[i] * s)
}

/// `[a ×]` as `math::skew` builds it (its zeros included), column-major.
#[inline(always)]
fn skew<T: Vector>(a: &[T; 3]) -> [[T; 3]; 3] {
    let o = T::splat(0.0);
    [
        [o, a[2], a[1].neg()],
        [a[2].neg(), o, a[0]],
        [a[1], a[0].neg(), o],
    ]
}

/// What each lane's hypothesis makes of one wheel.
#[derive(Clone, Copy)]
struct WheelLanes {
    /// The lane's hypothesis estimates this wheel.
    target: [bool; LANES],
    /// ... and `θ` is its delivered torque (EMMAE).
    delivered: [bool; LANES],
    /// ... and `θ` is this health parameter (MEMMAE's causes).
    motor_scale: [bool; LANES],
    bias: [bool; LANES],
    viscous: [bool; LANES],
    coulomb: [bool; LANES],
    /// The wheel's health where `θ` does not replace it: the base health,
    /// or the nominal wheel on the hypothesis wheel.
    health: [WheelHealth; LANES],
}

/// [`WheelLanes`] in the lane type `T`.
struct WheelVectors<T: Vector> {
    target: T::Mask,
    delivered: T::Mask,
    motor_scale: T::Mask,
    viscous: T::Mask,
    coulomb: T::Mask,
    /// `delivered` or `bias`: `∂τ/∂θ = 1`.
    unit: T::Mask,
    bias: T::Mask,
    /// Dead, or the health's parameters where `θ` does not replace them.
    dead: T::Mask,
    health_motor_scale: T,
    health_bias: T,
    health_viscous: T,
    health_coulomb: T,
}

impl<T: Vector> Clone for WheelVectors<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T: Vector> Copy for WheelVectors<T> {}

impl WheelLanes {
    #[inline(always)]
    fn vectors<T: Vector>(&self) -> WheelVectors<T> {
        let h = |f: fn(&WheelHealth) -> f64| T::from_lanes(fill(0.0, |l| f(&self.health[l])));
        WheelVectors {
            target: T::mask(self.target),
            delivered: T::mask(self.delivered),
            motor_scale: T::mask(self.motor_scale),
            viscous: T::mask(self.viscous),
            coulomb: T::mask(self.coulomb),
            unit: T::mask(fill(false, |l| self.delivered[l] || self.bias[l])),
            bias: T::mask(self.bias),
            dead: T::mask(fill(false, |l| self.health[l].dead)),
            health_motor_scale: h(|h| h.motor_scale),
            health_bias: h(|h| h.bias),
            health_viscous: h(|h| h.viscous),
            health_coulomb: h(|h| h.coulomb),
        }
    }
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
        // each lane's hypothesis wheel, and what θ is there
        let target: [Option<usize>; LANES] = fill(None, |l| models[l].hypothesis.wheel());
        let cause: [Option<Cause>; LANES] = fill(None, |l| match models[l].hypothesis {
            Hypothesis::Cause { cause, .. } => Some(cause),
            _ => None,
        });
        let delivered: [bool; LANES] = fill(false, |l| {
            matches!(models[l].hypothesis, Hypothesis::DeliveredTorque { .. })
        });
        let nominal = WheelHealth::nominal(&sc.wheels()[0]);
        let empty = WheelLanes {
            target: [false; LANES],
            delivered: [false; LANES],
            motor_scale: [false; LANES],
            bias: [false; LANES],
            viscous: [false; LANES],
            coulomb: [false; LANES],
            health: [nominal; LANES],
        };
        let wheels = fill(empty, |i| {
            let on: [bool; LANES] = fill(false, |l| target[l] == Some(i));
            let by = |c: Cause| fill(false, |l| on[l] && cause[l] == Some(c));
            let nominal = WheelHealth::nominal(&sc.wheels()[i]);
            WheelLanes {
                target: on,
                delivered: fill(false, |l| on[l] && delivered[l]),
                motor_scale: by(Cause::MotorConstant),
                bias: by(Cause::Bias),
                viscous: by(Cause::Viscous),
                coulomb: by(Cause::Coulomb),
                health: fill(nominal, |l| if on[l] { nominal } else { models[l].base[i] }),
            }
        });
        Self { models, wheels }
    }

    /// The net wheel torques and, with `DERIVATIVES`, their derivatives by
    /// each wheel's own speed and by `θ` (`FilterModel::torques_body`).
    #[inline(always)]
    fn torques<T: Vector, const DERIVATIVES: bool>(
        &self,
        wheels: &[WheelVectors<T>; N],
        speed: &[T; N],
        theta: T,
        u: &SVector<f64, N>,
    ) -> ([T; N], [T; N], [T; N]) {
        let sc = self.models[0].sc;
        let zero = T::splat(0.0);
        let mut tau = [zero; N];
        let mut d_speed = [zero; N];
        let mut d_theta = [zero; N];
        for i in 0..N {
            let wl = &wheels[i];
            let p = &sc.wheels()[i];
            let law = sc.law(i);
            let (inv_eps, inv_ws, inv_ws2) = law.friction_reciprocals();
            let w = speed[i];
            let viscous = T::pick(wl.viscous, theta, wl.health_viscous);
            let coulomb = T::pick(wl.coulomb, theta, wl.health_coulomb);
            // friction (WheelLaw::friction_terms, friction_parts)
            let s = (w * T::splat(inv_eps)).tanh();
            let x = w * T::splat(inv_ws);
            let cut = (x * x).gt(T::splat(STRIBECK_CUTOFF));
            // beyond the cutoff in every lane (a spinning wheel) the exp
            // is not needed
            let stribeck = if T::all(cut) {
                zero
            } else {
                let e = T::pick(cut, zero, x.neg() * x).exp();
                T::pick(cut, zero, T::splat(p.stribeck) * e)
            };
            let f = viscous * w + s * (coulomb + stribeck);
            // motor (WheelLaw::motor_torque): the command's current is the
            // same in every lane
            let current = law.commanded_current(u[i]);
            let motor_scale = T::pick(wl.motor_scale, theta, wl.health_motor_scale);
            let bias = T::pick(wl.bias, theta, wl.health_bias);
            let m = motor_scale * T::splat(p.motor_constant) * T::splat(current) + bias;
            let limited = T::and(w.abs().ge(T::splat(p.max_speed)), (m * w).gt(zero));
            let motor = T::pick(T::or(wl.dead, limited), zero, m);
            tau[i] = T::pick(wl.delivered, theta, motor) - f;
            if DERIVATIVES {
                let ds = (T::splat(1.0) - s * s) * T::splat(inv_eps);
                let df = viscous
                    + ds * (coulomb + stribeck)
                    + s * stribeck * (T::splat(-2.0) * w * T::splat(inv_ws2));
                d_speed[i] = df.neg();
                let gain = T::splat(p.motor_constant * current);
                d_theta[i] = T::pick(
                    wl.unit,
                    T::splat(1.0),
                    T::pick(
                        wl.motor_scale,
                        gain,
                        T::pick(wl.viscous, w.neg(), T::pick(wl.coulomb, s.neg(), zero)),
                    ),
                );
            }
        }
        (tau, d_speed, d_theta)
    }

    /// `H = J ω + A (Js ∘ W)`.
    #[inline(always)]
    fn momentum<T: Vector>(&self, w: &[T; 3], speed: &[T; N]) -> [T; 3] {
        let sc = self.models[0].sc;
        let js = sc.wheel_inertias();
        let a = gemv(&sc.inertia().data.0, w);
        let stored: [T; N] = fill(speed[0], |i| T::splat(js[i]) * speed[i]);
        let b = gemv(&sc.axes().data.0, &stored);
        fill(a[0], |r| a[r] + b[r])
    }

    /// `dx/dt` at `x` from its torques and momentum
    /// (`FilterModel::derivative_at`).
    #[inline(always)]
    fn derivative_at<T: Vector, const SS: usize>(
        &self,
        x: &[T; SS],
        tau: &[T; N],
        h: &[T; 3],
    ) -> [T; SS] {
        let sc = self.models[0].sc;
        let (axes, js) = (&sc.axes().data.0, sc.wheel_inertias());
        let zero = T::splat(0.0);
        let w = [x[0], x[1], x[2]];
        let cross = [
            w[1] * h[2] - w[2] * h[1],
            w[2] * h[0] - w[0] * h[2],
            w[0] * h[1] - w[1] * h[0],
        ];
        let at = gemv(axes, tau);
        let v: [T; 3] = fill(zero, |r| zero - cross[r] - at[r]);
        let dw = gemv(&sc.body_inertia_inv().data.0, &v);
        let mut f = [zero; SS];
        f[..3].copy_from_slice(&dw);
        for i in 0..N {
            f[3 + i] = tau[i] / T::splat(js[i]) - dot3(&axes[i], &dw);
        }
        f
    }

    /// `∂f/∂x` (`FilterModel::jacobian_at`), column-major.
    #[inline(always)]
    fn jacobian_at<T: Vector, const SS: usize>(
        &self,
        wheels: &[WheelVectors<T>; N],
        x: &[T; SS],
        d_speed: &[T; N],
        d_theta: &[T; N],
        h: &[T; 3],
    ) -> Mat<T, SS> {
        let sc = self.models[0].sc;
        let (axes, js) = (&sc.axes().data.0, sc.wheel_inertias());
        let jbi = &sc.body_inertia_inv().data.0;
        let inertia = &sc.inertia().data.0;
        let biax = &sc.body_inertia_inv_axes().data.0;
        let zero = T::splat(0.0);
        let w = [x[0], x[1], x[2]];
        let wx = skew(&w);
        let sh = skew(h);
        // J_b⁻¹ ([H×] − [ω×] J), column by column
        let mut dw_dw = [[zero; 3]; 3];
        for j in 0..3 {
            let wj = gemv_lanes(&wx, &inertia[j]);
            let m: [T; 3] = fill(zero, |r| sh[j][r] - wj[r]);
            dw_dw[j] = gemv(jbi, &m);
        }
        let mut a = [[zero; SS]; SS];
        for c in 0..3 {
            a[c][..3].copy_from_slice(&dw_dw[c]);
        }
        // J_b⁻¹ (−[ω×] a_i Js_i − a_i ∂τ_i/∂W_i)
        let mut dw_dspeed = [[zero; 3]; N];
        for i in 0..N {
            let axis = &axes[i];
            let t = gemv_lanes(&wx, axis);
            let v: [T; 3] = fill(zero, |r| {
                t[r].neg() * T::splat(js[i]) - T::splat(axis[r]) * d_speed[i]
            });
            dw_dspeed[i] = gemv(jbi, &v);
            a[3 + i][..3].copy_from_slice(&dw_dspeed[i]);
        }
        // −J_b⁻¹ a_j ∂τ_j/∂θ for each lane's hypothesis wheel j (zero
        // where there is none)
        let mut has_target = T::mask([false; LANES]);
        let mut dw_dtheta = [zero; 3];
        for j in 0..N {
            let on = wheels[j].target;
            has_target = T::or(has_target, on);
            for r in 0..3 {
                let v = zero - T::splat(biax[j][r]) * d_theta[j];
                dw_dtheta[r] = T::pick(on, v, dw_dtheta[r]);
            }
        }
        a[N + 3][..3].copy_from_slice(&dw_dtheta);
        for i in 0..N {
            let axis = &axes[i];
            for c in 0..3 {
                a[c][3 + i] = dot3(axis, &dw_dw[c]).neg();
            }
            for k in 0..N {
                let own = if i == k {
                    d_speed[i] / T::splat(js[i])
                } else {
                    zero
                };
                a[3 + k][3 + i] = own - dot3(axis, &dw_dspeed[k]);
            }
            let own = T::pick(wheels[i].target, d_theta[i] / T::splat(js[i]), zero);
            let entry = own - dot3(axis, &dw_dtheta);
            a[N + 3][3 + i] = T::pick(has_target, entry, zero);
        }
        a
    }

    /// `dx/dt` at `x` (`FilterModel::derivative`).
    #[inline(always)]
    fn derivative<T: Vector, const SS: usize>(
        &self,
        wheels: &[WheelVectors<T>; N],
        x: &[T; SS],
        u: &SVector<f64, N>,
    ) -> [T; SS] {
        let speed: [T; N] = fill(x[3], |i| x[3 + i]);
        let (tau, _, _) = self.torques::<T, false>(wheels, &speed, x[N + 3], u);
        let h = self.momentum(&[x[0], x[1], x[2]], &speed);
        self.derivative_at(x, &tau, &h)
    }

    /// Each lane's [`FilterModel::propagation`] from its state `x` (lane
    /// `l` filter `l`'s), in lane form: which lanes are stiff (their
    /// results are to be ignored) and which take the linearized step,
    /// `Ac`, `k₁ = f(x)` and, where any lane takes RK4, its state after
    /// the sample (`x` where none does).
    #[inline(always)]
    pub(crate) fn lanes_propagation<T: Vector, const SS: usize>(
        &self,
        x: &[T; SS],
        u: &SVector<f64, N>,
        dt: f64,
        substeps: u32,
    ) -> LaneProp<T, SS> {
        const { assert!(SS == N + 4) };
        let sc = self.models[0].sc;
        let js = sc.wheel_inertias();
        // a plain loop, not `fill`'s closure: the closure, too large to be
        // inlined, was compiled without the caller's AVX2 and called the
        // masks' intrinsics out of line (5 % of an EMMAE step's instructions)
        let wheels: [WheelVectors<T>; N] = {
            let mut w = [self.wheels[0].vectors::<T>(); N];
            for (v, lanes) in w.iter_mut().zip(&self.wheels).skip(1) {
                *v = lanes.vectors::<T>();
            }
            w
        };
        let speed: [T; N] = fill(x[3], |i| x[3 + i]);
        let (tau, d_speed, d_theta) = self.torques::<T, true>(&wheels, &speed, x[N + 3], u);
        let mut pole = T::splat(0.0);
        for i in 0..N {
            pole = (d_speed[i].abs() / T::splat(js[i])).max_of(pole);
        }
        let pole = pole.lanes();
        let stiff: [bool; LANES] = fill(false, |l| pole[l] * dt > STIFF_STEP);
        let h = self.momentum(&[x[0], x[1], x[2]], &speed);
        let mut ac = self.jacobian_at(&wheels, x, &d_speed, &d_theta, &h);
        for col in ac.iter_mut() {
            for v in col.iter_mut().take(SS - 1) {
                *v = *v * T::splat(dt);
            }
        }
        let k1 = self.derivative_at(x, &tau, &h);
        let linear: [bool; LANES] = if substeps == 0 {
            let spl: [[f64; LANES]; N] = fill([0.0; LANES], |i| speed[i].lanes());
            let k1l: [[f64; LANES]; SS] = fill([0.0; LANES], |i| k1[i].lanes());
            fill(false, |l| {
                !stiff[l] && {
                    let mut sp = SVector::<f64, N>::zeros();
                    let mut rate = SVector::<f64, SS>::zeros();
                    for i in 0..N {
                        sp[i] = spl[i][l];
                    }
                    for i in 0..SS {
                        rate[i] = k1l[i][l];
                    }
                    self.models[l].linear_over(&sp, &rate, dt)
                }
            })
        } else {
            [false; LANES]
        };
        let mut y = *x;
        if (0..LANES).any(|l| !stiff[l] && !linear[l]) {
            let n = substeps.max(1);
            let hstep = dt / f64::from(n);
            let (half, sixth) = (T::splat(hstep / 2.0), T::splat(hstep / 6.0));
            for step in 0..n {
                let k1 = if step == 0 {
                    k1
                } else {
                    self.derivative(&wheels, &y, u)
                };
                let k2 = self.derivative(&wheels, &along(&y, &k1, half), u);
                let k3 = self.derivative(&wheels, &along(&y, &k2, half), u);
                let k4 = self.derivative(&wheels, &along(&y, &k3, T::splat(hstep)), u);
                for i in 0..SS {
                    y[i] = y[i] + (k1[i] + (k2[i] + k3[i]) * T::splat(2.0) + k4[i]) * sixth;
                }
            }
        }
        LaneProp {
            stiff,
            linear,
            ac,
            k1,
            y,
        }
    }

    /// Each lane's [`FilterModel::propagation`] from its state `xs[l]`,
    /// into `out[l]`: `None` where the sample is stiff (for the tests; a
    /// bank steps its packs from state to update in lane form).
    #[cfg(test)]
    #[inline(always)]
    pub(crate) fn propagation<T: Vector, const SS: usize>(
        &self,
        xs: [&SVector<f64, SS>; LANES],
        u: &SVector<f64, N>,
        dt: f64,
        substeps: u32,
        out: &mut PackPropagation<SS>,
    ) {
        let x: [T; SS] = fill(T::splat(0.0), |i| T::from_lanes(fill(0.0, |l| xs[l][i])));
        self.lanes_propagation(&x, u, dt, substeps).unpack(dt, out);
    }
}

/// [`PackModel::lanes_propagation`]'s results.
pub(crate) struct LaneProp<T, const SS: usize> {
    /// Lanes whose sample is stiff (the rest of these results not theirs).
    pub(crate) stiff: [bool; LANES],
    /// Lanes that take the linearized step.
    pub(crate) linear: [bool; LANES],
    /// `Ac = A dt`, the last row zero.
    pub(crate) ac: Mat<T, SS>,
    /// `f(x)`.
    pub(crate) k1: [T; SS],
    /// The RK4 lanes' state after the sample.
    pub(crate) y: [T; SS],
}

impl<T: Vector, const SS: usize> LaneProp<T, SS> {
    /// Each lane's [`Propagation`] (`None` where stiff).
    #[inline(always)]
    pub(crate) fn unpack(&self, dt: f64, out: &mut PackPropagation<SS>) {
        let (ac, k1, y) = (&self.ac, &self.k1, &self.y);
        let yl: [[f64; LANES]; SS] = fill([0.0; LANES], |i| y[i].lanes());
        let k1l: [[f64; LANES]; SS] = fill([0.0; LANES], |i| k1[i].lanes());
        let acl: Mat<[f64; LANES], SS> = fill([[0.0; LANES]; SS], |c| {
            fill([0.0; LANES], |r| ac[c][r].lanes())
        });
        for (l, o) in out.iter_mut().enumerate() {
            let mut acm = SMatrix::<f64, SS, SS>::zeros();
            for c in 0..SS {
                for r in 0..SS {
                    acm.data.0[c][r] = acl[c][r][l];
                }
            }
            *o = if self.stiff[l] {
                None
            } else if self.linear[l] {
                let mut g = SVector::<f64, SS>::zeros();
                for i in 0..SS {
                    g[i] = k1l[i][l] * dt;
                }
                Some(Propagation::Linear { ac: acm, g })
            } else {
                let mut yv = SVector::<f64, SS>::zeros();
                for i in 0..SS {
                    yv[i] = yl[i][l];
                }
                Some(Propagation::Explicit { y: yv, ac: acm })
            };
        }
    }
}

/// [`PackModel::propagation`] compiled for AVX2, its lanes AVX registers.
///
/// # Safety
/// The processor must support AVX2.
#[cfg(all(test, target_arch = "x86_64"))]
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
    model.propagation::<Avx, SS>(xs, u, dt, substeps, out)
}

/// [`PackModel::propagation`] on AVX2 where `avx2` (the caller has found
/// the processor to support it), else on the build's baseline target.
#[cfg(test)]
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
    model.propagation::<Pack, SS>(xs, u, dt, substeps, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::Spacecraft;
    use rand::{RngExt, SeedableRng};

    /// The bits of a propagation (`None`: stiff).
    fn bits<const SS: usize>(p: &Option<Propagation<SS>>) -> Vec<u64> {
        let m = |v: &SMatrix<f64, SS, SS>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let v = |v: &SVector<f64, SS>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        match p {
            None => vec![],
            Some(Propagation::Linear { ac, g }) => [vec![1], m(ac), v(g)].concat(),
            Some(Propagation::Explicit { y, ac }) => [vec![2], v(y), m(ac)].concat(),
            Some(Propagation::Done(y, f)) => [vec![3], v(y), m(f)].concat(),
        }
    }

    /// Random states of every kind a filter meets: wheels at rest, in the
    /// Stribeck and smooth-sign ranges, far from rest and at the speed
    /// limit; parameters from nominal to large (stiff Coulomb levels).
    fn state<const N: usize, const SS: usize>(
        rng: &mut impl rand::Rng,
        sc: &Spacecraft<N>,
        h: Hypothesis,
    ) -> SVector<f64, SS> {
        let mut x = SVector::<f64, SS>::zeros();
        for i in 0..3 {
            x[i] = rng.random_range(-0.05..0.05);
        }
        // one state in four has every wheel where its torque is linear
        let linear = rng.random_range(0..4) == 0;
        for i in 0..N {
            let max = sc.wheels()[i].max_speed;
            let band = if linear { 7 } else { rng.random_range(0..7) };
            x[3 + i] = match band {
                0 => 0.0,
                1 => rng.random_range(-0.1..0.1),
                2 => rng.random_range(-2.0..2.0),
                3 => rng.random_range(-30.0..30.0),
                4 => rng.random_range(-max..max),
                5 => max * if rng.random::<bool>() { 1.0 } else { -1.0 },
                6 => rng.random_range(-1e-3..1e-3),
                _ => {
                    rng.random_range(100.0..0.8 * max)
                        * if rng.random::<bool>() { 1.0 } else { -1.0 }
                }
            };
        }
        let nominal = h.nominal_parameter(sc);
        x[N + 3] = match rng.random_range(0..3) {
            0 => nominal,
            1 => nominal * rng.random_range(0.0..3.0) + rng.random_range(-1e-3..1e-3),
            _ => rng.random_range(-0.05..0.05),
        };
        x
    }

    fn check<const N: usize, const SS: usize>(sc: &Spacecraft<N>, seed: u64) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut hyps = vec![Hypothesis::NoFault];
        for wheel in 0..N {
            hyps.push(Hypothesis::DeliveredTorque { wheel });
            for cause in Cause::ALL {
                hyps.push(Hypothesis::Cause { wheel, cause });
            }
        }
        let (mut stiff, mut linear, mut explicit) = (0, 0, 0);
        for round in 0..3000 {
            let base: [WheelHealth; N] = core::array::from_fn(|i| {
                let mut h = WheelHealth::nominal(&sc.wheels()[i]);
                match rng.random_range(0..6) {
                    0 => h.dead = true,
                    1 => h.coulomb *= 4.0,
                    2 => h.motor_scale = 0.5,
                    3 => h.bias = 2e-3,
                    _ => {}
                }
                h
            });
            let lanes: [Hypothesis; LANES] =
                core::array::from_fn(|_| hyps[rng.random_range(0..hyps.len())]);
            let models: [FilterModel<'_, N>; LANES] = core::array::from_fn(|l| FilterModel {
                sc,
                base: &base,
                hypothesis: lanes[l],
            });
            let xs: [SVector<f64, SS>; LANES] =
                core::array::from_fn(|l| state::<N, SS>(&mut rng, sc, lanes[l]));
            let u = SVector::<f64, N>::from_fn(|_, _| rng.random_range(-0.1..0.1));
            let substeps = [0, 0, 1, 3][round % 4];
            let dt = [0.1, 0.05, 0.5][round % 3];
            let pack = PackModel::new(core::array::from_fn(|l| &models[l]));
            let xr = core::array::from_fn(|l| &xs[l]);
            let mut paths: Vec<PackPropagation<SS>> = Vec::new();
            let mut out = [None; LANES];
            pack.propagation::<Pack, SS>(xr, &u, dt, substeps, &mut out);
            paths.push(out);
            #[cfg(target_arch = "x86_64")]
            if std::is_x86_feature_detected!("avx2") {
                let mut out = [None; LANES];
                propagation_on(true, &pack, xr, &u, dt, substeps, &mut out);
                paths.push(out);
            }
            for l in 0..LANES {
                let scalar = models[l].propagation(&xs[l], &u, dt, substeps);
                match scalar {
                    Propagation::Done(..) => stiff += 1,
                    Propagation::Linear { .. } => linear += 1,
                    Propagation::Explicit { .. } => explicit += 1,
                }
                let want = match scalar {
                    Propagation::Done(..) => None,
                    p => Some(p),
                };
                for got in &paths {
                    assert_eq!(
                        bits(&got[l]),
                        bits(&want),
                        "lane {l} of {lanes:?} at {:?}",
                        xs[l]
                    );
                }
            }
        }
        // every kind of sample was met
        assert!(
            stiff > 100 && linear > 100 && explicit > 1000,
            "{stiff} {linear} {explicit}"
        );
    }

    #[test]
    fn a_pack_propagates_each_lane_as_its_filter_alone_bit_for_bit() {
        check::<3, 7>(&Spacecraft::reference(), 1);
        check::<4, 8>(&Spacecraft::pyramid4(), 2);
    }
}
