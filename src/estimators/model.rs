//! The filters' process model: the plant of the method docs: Plant without attitude, with
//! the state augmented by one hypothesis parameter (paper eqs. 10-17).
//!
//! State `x = [ω (3), W (N), θ]` (`SS = N + 4`), observation `z = [gyro (3),
//! tachometers (N)]` (`OS = N + 3`), so `h(x) = [I 0] x` (eqs. 15-16: the
//! parameter is not observed directly). The commands `u` are the wheel
//! torques issued at the previous sample, held over the interval.
//!
//! What `θ` means depends on the [`Hypothesis`]:
//!
//! | hypothesis | wheel j's net torque | `∂τ_j/∂θ` |
//! |---|---|---|
//! | no fault | nominal, `θ` unused (zero variance) | 0 |
//! | `K` (motor constant) | `θ K_j sat(u_j) − τ_f(W_j)`, `θ` the gain ratio | `K_j sat(u_j)` |
//! | `b` (viscous) | `K_j sat(u_j) − τ_f(W_j; b = θ)` | `−W_j` |
//! | `c` (Coulomb) | `K_j sat(u_j) − τ_f(W_j; c = θ)` | `−s(W_j)` |
//! | bias | `K_j sat(u_j) + θ − τ_f(W_j)` | `1` |
//! | EMMAE `δ_j` | `θ − τ_f(W_j)`: the command of wheel j is not used (eqs. 13-14) | `1` |
//!
//! Continuous dynamics (the method docs: Plant, `M_ext` unknown and left to process noise):
//! `dω/dt = J_b⁻¹ (−ω × H − A τ)`, `dW_i/dt = τ_i / Js_i − a_iᵀ dω/dt`,
//! `dθ/dt = 0`. The Jacobian is analytic; the discrete transition over one
//! sample is, for the state, one step of the linearized model where the
//! wheels' torques are linear over the sample and RK4 elsewhere (see
//! [`FilterModel::propagate`]), and `F = I + A_c dt + (A_c dt)² / 2` for the
//! covariance.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::lanes;
use super::real::{self, real, wide, Real};
use super::Cause;
use crate::math::skew;
use crate::models::{Spacecraft, WheelHealth};

/// What one filter of a bank assumes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hypothesis {
    /// Every wheel as `base` says (nominal unless known otherwise).
    NoFault,
    /// `wheel`'s parameter `cause` is unknown and estimated (MEMMAE, step 2).
    Cause {
        /// Wheel index, 0-based.
        wheel: usize,
        /// Which parameter.
        cause: Cause,
    },
    /// `wheel` delivers an unknown torque; its command is ignored (EMMAE).
    DeliveredTorque {
        /// Wheel index, 0-based.
        wheel: usize,
    },
}

impl Hypothesis {
    /// The wheel this hypothesis blames, if any.
    pub fn wheel(&self) -> Option<usize> {
        match *self {
            Hypothesis::NoFault => None,
            Hypothesis::Cause { wheel, .. } | Hypothesis::DeliveredTorque { wheel } => Some(wheel),
        }
    }

    /// The nominal (fault-free) value of the augmented parameter.
    pub fn nominal_parameter<const N: usize>(&self, sc: &Spacecraft<N>) -> f64 {
        match *self {
            Hypothesis::NoFault | Hypothesis::DeliveredTorque { .. } => 0.0,
            Hypothesis::Cause { wheel, cause } => cause.nominal(&sc.wheels()[wheel]),
        }
    }

    /// The parameter in the physical unit users see: `K` in N m/A, `b` in
    /// N m s/rad, `c` and bias and `δ` in N m.
    pub fn physical_parameter<const N: usize>(&self, sc: &Spacecraft<N>, theta: f64) -> f64 {
        match *self {
            Hypothesis::Cause { wheel, cause } => cause.physical(&sc.wheels()[wheel], theta),
            _ => theta,
        }
    }

    /// Projects the parameter onto its physical domain (the cause table's).
    pub fn clamp_parameter(&self, theta: f64) -> f64 {
        match *self {
            Hypothesis::Cause { cause, .. } => cause.clamp(theta),
            _ => theta,
        }
    }

    /// The health of the hypothesis wheel when its parameter is `theta`, for
    /// use as a known model in other banks (`None` for EMMAE's torque).
    pub fn health<const N: usize>(
        &self,
        sc: &Spacecraft<N>,
        theta: f64,
    ) -> Option<(usize, WheelHealth)> {
        let Hypothesis::Cause { wheel, cause } = *self else {
            return None;
        };
        let mut h = WheelHealth::nominal(&sc.wheels()[wheel]);
        cause.apply(&mut h, theta);
        Some((wheel, h))
    }
}

/// The process model of one filter.
#[derive(Debug, Clone, Copy)]
pub struct FilterModel<'a, const N: usize> {
    /// The spacecraft.
    pub sc: &'a Spacecraft<N>,
    /// Health assumed for every wheel the hypothesis does not estimate.
    pub base: &'a [WheelHealth; N],
    /// What the augmented parameter is.
    pub hypothesis: Hypothesis,
}

impl<const N: usize> FilterModel<'_, N> {
    /// Net wheel torques, their derivative with respect to each wheel's own
    /// speed, and with respect to `θ`.
    fn torques(
        &self,
        speed: &SVector<Real, N>,
        theta: Real,
        u: &SVector<Real, N>,
    ) -> (SVector<Real, N>, SVector<Real, N>, SVector<Real, N>) {
        #[cfg(feature = "std")]
        return self.torques_of::<true>(speed, theta, u);
        #[cfg(not(feature = "std"))]
        return self.torques_any(speed, theta, u, true);
    }

    /// Net wheel torques only (the later RK4 stages): the same numbers as
    /// [`Self::torques`]' first, without the derivatives.
    fn net_torques(
        &self,
        speed: &SVector<Real, N>,
        theta: Real,
        u: &SVector<Real, N>,
    ) -> SVector<Real, N> {
        #[cfg(feature = "std")]
        return self.torques_of::<false>(speed, theta, u).0;
        #[cfg(not(feature = "std"))]
        return self.torques_any(speed, theta, u, false).0;
    }

    /// [`Self::torques_body`] compiled twice, with and without the
    /// derivatives (a host build; the later RK4 stages' net torques then
    /// skip the derivatives' branches and zeros: 1-2 % of a bank's
    /// instructions).
    #[cfg(feature = "std")]
    #[inline(never)]
    fn torques_of<const DERIVATIVES: bool>(
        &self,
        speed: &SVector<Real, N>,
        theta: Real,
        u: &SVector<Real, N>,
    ) -> (SVector<Real, N>, SVector<Real, N>, SVector<Real, N>) {
        self.torques_body(speed, theta, u, DERIVATIVES)
    }

    /// [`Self::torques_body`] compiled once for both (on a small processor
    /// flash is short: a second copy costs the Cortex-M4F 552 B).
    #[cfg(not(feature = "std"))]
    fn torques_any(
        &self,
        speed: &SVector<Real, N>,
        theta: Real,
        u: &SVector<Real, N>,
        derivatives: bool,
    ) -> (SVector<Real, N>, SVector<Real, N>, SVector<Real, N>) {
        self.torques_body(speed, theta, u, derivatives)
    }

    /// [`Self::torques`], the derivatives left zero unless `derivatives`.
    #[inline(always)]
    fn torques_body(
        &self,
        speed: &SVector<Real, N>,
        theta: Real,
        u: &SVector<Real, N>,
        derivatives: bool,
    ) -> (SVector<Real, N>, SVector<Real, N>, SVector<Real, N>) {
        let sc = self.sc;
        let target = self.hypothesis.wheel();
        let mut tau = SVector::<Real, N>::zeros();
        let mut d_speed = SVector::<Real, N>::zeros();
        let mut d_theta = SVector::<Real, N>::zeros();
        for i in 0..N {
            let p = &sc.wheels()[i];
            let w = speed[i];
            let mut h = self.base[i];
            // what θ replaces on the hypothesis wheel
            let mut delivered = None;
            let mut cause = None;
            if target == Some(i) {
                h = WheelHealth::nominal(p);
                match self.hypothesis {
                    Hypothesis::DeliveredTorque { .. } => delivered = Some(wide(theta)),
                    Hypothesis::Cause { cause: c, .. } => {
                        c.apply(&mut h, wide(theta));
                        cause = Some(c);
                    }
                    Hypothesis::NoFault => {}
                }
            }
            #[cfg(not(feature = "f32-filters"))]
            let law = sc.law(i);
            #[cfg(not(feature = "f32-filters"))]
            let (f, df, sign) = if derivatives {
                law.friction_parts(h.viscous, h.coulomb, w)
            } else {
                (law.friction_terms(h.viscous, h.coulomb, w).0, 0.0, 0.0)
            };
            #[cfg(not(feature = "f32-filters"))]
            let motor = law.motor_torque(&h, u[i], w);
            #[cfg(not(feature = "f32-filters"))]
            let d_cause = |c: Cause| c.torque_derivative(&law, u[i], w, sign);
            // in single precision the wheel law is evaluated in f32 too
            // (tanhf, expf): in f64 it was most of a flagged step's cost
            #[cfg(feature = "f32-filters")]
            let fc = &sc.filter_constants().wheels[i];
            #[cfg(feature = "f32-filters")]
            let eps = sc.filter_constants().sign_eps;
            #[cfg(feature = "f32-filters")]
            let (f, df, sign) = real::friction_parts(fc, h.viscous, h.coulomb, w, eps);
            #[cfg(feature = "f32-filters")]
            let motor = real::motor_torque(fc, &h, u[i], w);
            #[cfg(feature = "f32-filters")]
            let d_cause = |c: Cause| real::torque_derivative(c, fc, u[i], w, sign);
            tau[i] = delivered.map_or(motor, real) - f;
            if derivatives {
                d_theta[i] = match (delivered, cause) {
                    (Some(_), _) => 1.0,
                    (None, Some(c)) => d_cause(c),
                    (None, None) => 0.0,
                };
                d_speed[i] = -df;
            }
        }
        (tau, d_speed, d_theta)
    }

    /// `dx/dt` for the augmented state `x = [ω, W, θ]` (length `N + 4`).
    pub fn derivative<const SS: usize>(
        &self,
        x: &SVector<Real, SS>,
        u: &SVector<Real, N>,
    ) -> SVector<Real, SS> {
        assert_sizes::<N, SS>();
        let speed = SVector::<Real, N>::from_fn(|i, _| x[3 + i]);
        let tau = self.net_torques(&speed, x[N + 3], u);
        self.derivative_with(x, &speed, &tau)
    }

    /// [`Self::derivative`] with the wheel torques already evaluated.
    fn derivative_with<const SS: usize>(
        &self,
        x: &SVector<Real, SS>,
        speed: &SVector<Real, N>,
        tau: &SVector<Real, N>,
    ) -> SVector<Real, SS> {
        let h = self.momentum(x, speed);
        self.derivative_at(x, tau, &h)
    }

    /// The total angular momentum `H` at `x` (what the derivative and the
    /// Jacobian at one state share).
    fn momentum<const SS: usize>(
        &self,
        x: &SVector<Real, SS>,
        speed: &SVector<Real, N>,
    ) -> Vector3<Real> {
        self.constants()
            .momentum(&Vector3::new(x[0], x[1], x[2]), speed)
    }

    /// [`Self::derivative_with`] with the momentum `h` at `x` too.
    fn derivative_at<const SS: usize>(
        &self,
        x: &SVector<Real, SS>,
        tau: &SVector<Real, N>,
        h: &Vector3<Real>,
    ) -> SVector<Real, SS> {
        let w = Vector3::new(x[0], x[1], x[2]);
        // body_acceleration's operations, in Real
        let c = self.constants();
        let dw = c.body_inertia_inv * (Vector3::zeros() - w.cross(h) - c.axes * tau);
        let mut f = SVector::<Real, SS>::zeros();
        f.fixed_rows_mut::<3>(0).copy_from(&dw);
        for i in 0..N {
            f[3 + i] = tau[i] / c.wheel_inertias[i] - c.axes.column(i).dot(&dw);
        }
        f
    }

    /// The spacecraft constants in the filters' scalar: the spacecraft's
    /// own in `f64`, its copy rounded once in `f32` builds.
    #[inline]
    fn constants(&self) -> Constants<'_, N> {
        let sc = self.sc;
        #[cfg(not(feature = "f32-filters"))]
        return Constants {
            inertia: sc.inertia(),
            body_inertia_inv: sc.body_inertia_inv(),
            body_inertia_inv_axes: sc.body_inertia_inv_axes(),
            axes: sc.axes(),
            wheel_inertias: sc.wheel_inertias(),
        };
        #[cfg(feature = "f32-filters")]
        {
            let c = sc.filter_constants();
            Constants {
                inertia: &c.inertia,
                body_inertia_inv: &c.body_inertia_inv,
                body_inertia_inv_axes: &c.body_inertia_inv_axes,
                axes: &c.axes,
                wheel_inertias: c.wheel_inertias,
            }
        }
    }

    /// Analytic Jacobian `∂f/∂x` of [`Self::derivative`].
    pub fn jacobian<const SS: usize>(
        &self,
        x: &SVector<Real, SS>,
        u: &SVector<Real, N>,
    ) -> SMatrix<Real, SS, SS> {
        assert_sizes::<N, SS>();
        let speed = SVector::<Real, N>::from_fn(|i, _| x[3 + i]);
        let (_, d_speed, d_theta) = self.torques(&speed, x[N + 3], u);
        self.jacobian_with(x, &speed, &d_speed, &d_theta)
    }

    /// [`Self::jacobian`] with the torques' derivatives already evaluated.
    fn jacobian_with<const SS: usize>(
        &self,
        x: &SVector<Real, SS>,
        speed: &SVector<Real, N>,
        d_speed: &SVector<Real, N>,
        d_theta: &SVector<Real, N>,
    ) -> SMatrix<Real, SS, SS> {
        let h = self.momentum(x, speed);
        self.jacobian_at(x, d_speed, d_theta, &h)
    }

    /// [`Self::jacobian_with`] with the momentum `h` at `x` too.
    fn jacobian_at<const SS: usize>(
        &self,
        x: &SVector<Real, SS>,
        d_speed: &SVector<Real, N>,
        d_theta: &SVector<Real, N>,
        h: &Vector3<Real>,
    ) -> SMatrix<Real, SS, SS> {
        let w = Vector3::new(x[0], x[1], x[2]);
        let c = self.constants();
        let jbi = c.body_inertia_inv;
        let wx = skew(&w);
        // ∂(dω)/∂ω = J_b⁻¹ ([H×] − [ω×] J)
        let dw_dw = jbi * (skew(h) - wx * c.inertia);
        let mut a = SMatrix::<Real, SS, SS>::zeros();
        a.fixed_view_mut::<3, 3>(0, 0).copy_from(&dw_dw);
        // ∂(dω)/∂W_i = J_b⁻¹ (−[ω×] a_i Js_i − a_i ∂τ_i/∂W_i)
        let mut dw_dspeed = [Vector3::zeros(); N];
        for (i, col) in dw_dspeed.iter_mut().enumerate() {
            let axis = c.axes.column(i);
            *col = jbi * (-(wx * axis) * c.wheel_inertias[i] - axis * d_speed[i]);
            a.fixed_view_mut::<3, 1>(0, 3 + i).copy_from(col);
        }
        // ∂(dω)/∂θ = −J_b⁻¹ a_j ∂τ_j/∂θ: only the hypothesis wheel's torque
        // depends on θ (the other wheels' ∂τ/∂θ are exactly zero and would
        // add nothing)
        let mut dw_dtheta = Vector3::zeros();
        let target = self.hypothesis.wheel();
        if let Some(j) = target {
            dw_dtheta -= c.body_inertia_inv_axes.column(j) * d_theta[j];
        }
        a.fixed_view_mut::<3, 1>(0, N + 3).copy_from(&dw_dtheta);
        // dW_i/dt = τ_i / Js_i − a_iᵀ dω/dt
        for i in 0..N {
            let (axis, js) = (c.axes.column(i), c.wheel_inertias[i]);
            for c in 0..3 {
                a[(3 + i, c)] = -axis.dot(&dw_dw.column(c).into_owned());
            }
            for k in 0..N {
                let own = if i == k { d_speed[i] / js } else { 0.0 };
                a[(3 + i, 3 + k)] = own - axis.dot(&dw_dspeed[k]);
            }
            // the other wheels' ∂τ/∂θ are exactly zero (0 / Js = 0), and
            // without a hypothesis wheel the column is zero (0 − 0 = +0)
            if target.is_some() {
                let own = if target == Some(i) {
                    d_theta[i] / js
                } else {
                    0.0
                };
                a[(3 + i, N + 3)] = own - axis.dot(&dw_dtheta);
            }
        }
        a
    }

    /// State after one sample `dt` (`u` held) and the discrete transition
    /// Jacobian for the covariance. `substeps = 0`: one step of the
    /// linearized model where every wheel's torque is linear in its speed
    /// over the sample, else one RK4 step; `1` to `100`: RK4 in that many
    /// steps; a stiff sample is linearly implicit either way. The wheel
    /// torques at `x` are evaluated once, for the Jacobian, the linearized
    /// step and the first RK4 stage.
    pub fn propagate<const SS: usize>(
        &self,
        x: &SVector<Real, SS>,
        u: &SVector<Real, N>,
        dt: Real,
        substeps: u32,
    ) -> (SVector<Real, SS>, SMatrix<Real, SS, SS>) {
        self.propagation(x, u, dt, substeps).finish(x)
    }

    /// [`Self::propagate`] without the arithmetic every filter of a bank
    /// shares, which a bank may run for several filters at once
    /// ([`super::lanes`]): for a sample the linearized model steps over,
    /// only what that step starts from (`Ac = A dt` and `f(x) dt`); for an
    /// RK4 sample, the state and `Ac` (the transition left to form).
    pub(crate) fn propagation<const SS: usize>(
        &self,
        x: &SVector<Real, SS>,
        u: &SVector<Real, N>,
        dt: Real,
        substeps: u32,
    ) -> Propagation<SS> {
        let speed = SVector::<Real, N>::from_fn(|i, _| x[3 + i]);
        let (tau, d_speed, d_theta) = self.torques(&speed, x[N + 3], u);
        // friction near rest is stiff: with a large Coulomb level the
        // wheel's own pole |∂τ/∂W| / Js reaches hundreds per second, beyond
        // what one RK4 step (and the second-order F) of a 0.1 s sample can
        // follow; such a sample is integrated linearly implicitly
        let mut pole: Real = 0.0;
        let js = self.constants().wheel_inertias;
        for i in 0..N {
            pole = pole.max(real::abs(d_speed[i]) / js[i]);
        }
        if pole * dt > STIFF_STEP {
            let (y, f) = self.propagate_stiff(x, u, dt);
            return Propagation::Done(y, f);
        }
        self.propagate_explicit(x, u, dt, substeps, (&speed, &tau, &d_speed, &d_theta))
    }

    /// [`Self::propagation`] of a sample that is not stiff: the linearized
    /// step's start, or RK4 in `substeps` steps and the second-order
    /// transition, from the torques already evaluated at `x`. Its own frame
    /// (on a small processor the stack of a step is the deepest of the two
    /// paths, not their sum).
    #[inline(never)]
    fn propagate_explicit<const SS: usize>(
        &self,
        x: &SVector<Real, SS>,
        u: &SVector<Real, N>,
        dt: Real,
        substeps: u32,
        (speed, tau, d_speed, d_theta): Torques<'_, N>,
    ) -> Propagation<SS> {
        let n = substeps.max(1);
        let momentum = self.momentum(x, speed);
        let mut ac = self.jacobian_at(x, d_speed, d_theta, &momentum);
        // the last row (the constant parameter's) is zero and stays so
        for col in ac.data.0.iter_mut() {
            for v in col.iter_mut().take(SS - 1) {
                *v *= dt;
            }
        }
        let k1 = self.derivative_at(x, tau, &momentum);
        if substeps == 0 && self.linear_over(speed, &k1, dt) {
            // the wheels' torques are linear in their speeds over the whole
            // sample, so the linearized model's step is the solution to the
            // order of F (see `linear`)
            return Propagation::Linear { ac, g: k1 * dt };
        }
        let h = dt / n as Real;
        let mut y = *x;
        for step in 0..n {
            let k1 = if step == 0 {
                k1
            } else {
                self.derivative(&y, u)
            };
            let k2 = self.derivative(&(y + k1 * (h / 2.0)), u);
            let k3 = self.derivative(&(y + k2 * (h / 2.0)), u);
            let k4 = self.derivative(&(y + k3 * h), u);
            y += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        }
        Propagation::Explicit { y, ac }
    }
}

/// What [`FilterModel::propagation`] leaves to do.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Propagation<const SS: usize> {
    /// The linearized model's step from `Ac = A dt` and `g = f(x) dt`
    /// ([`linear`]).
    Linear {
        /// `A dt`, the last row zero.
        ac: SMatrix<Real, SS, SS>,
        /// `f(x) dt`, the last entry zero.
        g: SVector<Real, SS>,
    },
    /// The propagated state (RK4) and `Ac`; the transition is
    /// `F = I + Ac + Ac²/2`.
    Explicit {
        /// The state after the sample.
        y: SVector<Real, SS>,
        /// `A dt`, the last row zero.
        ac: SMatrix<Real, SS, SS>,
    },
    /// The propagated state and the transition (a stiff sample's).
    Done(SVector<Real, SS>, SMatrix<Real, SS, SS>),
}

impl<const SS: usize> Propagation<SS> {
    /// The state after the sample from `x` and the transition `F`.
    pub(crate) fn finish(
        &self,
        x: &SVector<Real, SS>,
    ) -> (SVector<Real, SS>, SMatrix<Real, SS, SS>) {
        match self {
            Propagation::Linear { ac, g } => linear(x, ac, g),
            // F = I + Ac + Ac²/2; the parameter is constant, so Ac's last
            // row is zero and the product skips it
            Propagation::Explicit { y, ac } => (
                *y,
                SMatrix::from_data(nalgebra::ArrayStorage(lanes::transition(&ac.data.0))),
            ),
            Propagation::Done(y, f) => (*y, *f),
        }
    }
}

/// The linearized model's step over a sample and its transition:
/// `x + φ₁(Ac) g` with `φ₁(Z) = I + Z/2 + Z²/6`, and `F = I + Ac + Ac²/2`
/// (`Ac`'s last row and `g`'s last entry are zero).
pub(crate) fn linear<const SS: usize>(
    x: &SVector<Real, SS>,
    ac: &SMatrix<Real, SS, SS>,
    g: &SVector<Real, SS>,
) -> (SVector<Real, SS>, SMatrix<Real, SS, SS>) {
    let y = lanes::linear_step(&x.data.0[0], &ac.data.0, &g.data.0[0]);
    let f = lanes::transition(&ac.data.0);
    (
        SVector::from_data(nalgebra::ArrayStorage([y])),
        SMatrix::from_data(nalgebra::ArrayStorage(f)),
    )
}

impl<const N: usize> FilterModel<'_, N> {
    /// Whether every wheel's torque is linear in its speed (to 1e-7 of the
    /// Stribeck excess, the smooth sign saturated to 4e-18) over all the
    /// speeds this sample can reach, `W ± 1.5 |dW/dt| dt`, below the speed
    /// limit: outside `max(3 ws, 20 W_eps)` of rest the friction is
    /// viscous plus a constant, and the motor torque is the held command.
    pub(crate) fn linear_over<const SS: usize>(
        &self,
        speed: &SVector<Real, N>,
        rate: &SVector<Real, SS>,
        dt: Real,
    ) -> bool {
        #[cfg(not(feature = "f32-filters"))]
        let eps = self.sc.sign_eps();
        (0..N).all(|i| {
            let reach = 1.5 * real::abs(rate[3 + i]) * dt;
            let w = real::abs(speed[i]);
            #[cfg(not(feature = "f32-filters"))]
            let (region, max_speed) = {
                let p = &self.sc.wheels()[i];
                (linear_region(p, eps), p.max_speed)
            };
            #[cfg(feature = "f32-filters")]
            let (region, max_speed) = {
                let c = self.sc.filter_constants();
                (c.linear_region[i], c.wheels[i][4])
            };
            w - reach > region && w + reach < max_speed
        })
    }
}

/// Stribeck speeds beyond which the Stribeck term's curvature no longer
/// matters over a sample (`exp(-9)`: its second-order effect below 1e-6 N m
/// for a speed change of 3 rad/s on the reference wheel).
const LINEAR_STRIBECK: f64 = 3.0;
/// Sign widths beyond which the smooth sign is saturated (`tanh(20)`).
const LINEAR_SIGN: f64 = 20.0;

/// The speed beyond which wheel `p`'s torque is linear in its speed,
/// `max(3 ws, 20 W_eps)`, rad/s.
pub(crate) fn linear_region(p: &crate::models::WheelParams, sign_eps: f64) -> f64 {
    (LINEAR_STRIBECK * p.stribeck_speed).max(LINEAR_SIGN * sign_eps)
}

/// See [`FilterModel::constants`].
struct Constants<'a, const N: usize> {
    inertia: &'a Matrix3<Real>,
    body_inertia_inv: &'a Matrix3<Real>,
    /// `J_b⁻¹ a_i`, one column per wheel.
    body_inertia_inv_axes: &'a SMatrix<Real, 3, N>,
    axes: &'a SMatrix<Real, 3, N>,
    wheel_inertias: SVector<Real, N>,
}

impl<const N: usize> Constants<'_, N> {
    /// `H = J ω + A (Js ∘ W)` ([`Spacecraft::momentum`]'s operations, in Real).
    fn momentum(&self, w: &Vector3<Real>, speed: &SVector<Real, N>) -> Vector3<Real> {
        self.inertia * w + self.axes * self.wheel_inertias.component_mul(speed)
    }
}

/// A state's wheel speeds, the wheel torques there and their derivatives
/// by speed and by the augmented parameter.
type Torques<'a, const N: usize> = (
    &'a SVector<Real, N>,
    &'a SVector<Real, N>,
    &'a SVector<Real, N>,
    &'a SVector<Real, N>,
);

/// Largest `|pole| dt` a sample is propagated explicitly with (see
/// [`FilterModel::propagate`]): the second-order transition `1 + z + z²/2`
/// decays like `exp(z)` only to about 1 (at 2 it no longer decays at all).
pub(crate) const STIFF_STEP: Real = 1.0;
/// Linearly implicit steps of a stiff sample (see `propagate_stiff`).
const STIFF_IMPLICIT_STEPS: u32 = 4;

impl<const N: usize> FilterModel<'_, N> {
    /// [`Self::propagate`] over a stiff sample: `STIFF_IMPLICIT_STEPS`
    /// linearly implicit Euler steps, `y ← y + (I − hA)⁻¹ h f(y)` with the
    /// Jacobian `A` at each step's start, and `F` the product of backward
    /// Euler's transitions `(I − hA)⁻¹` with `A` at each step's end, each
    /// applied by solving with the LU factors of `I − hA` ([`Implicit`]).
    /// The stiff mode (a resting wheel held by a large Coulomb level,
    /// poles of hundreds per second) settles in one step
    /// whatever its pole, where an explicit step would need `|pole| h ≤ 1`
    /// (tens of RK4 steps); the slow modes lose an order of accuracy over
    /// the sample, far below the sensors' noise. `F` follows the trajectory,
    /// so a wheel that settles across zero speed reverses friction's
    /// sensitivities as it should.
    #[inline(never)]
    fn propagate_stiff<const SS: usize>(
        &self,
        x: &SVector<Real, SS>,
        u: &SVector<Real, N>,
        dt: Real,
    ) -> (SVector<Real, SS>, SMatrix<Real, SS, SS>) {
        let h = dt / STIFF_IMPLICIT_STEPS as Real;
        let mut y = *x;
        let mut f = SMatrix::<Real, SS, SS>::identity();
        // (I − hA) is regular for friction's poles (eigenvalues 1 − hλ,
        // λ ≤ 0); should it not be, that step is explicit Euler's (I + hA).
        // The operator at a step's end is the next step's start: `at(y, m)`
        // factorizes it into `m` in place, once per step, and returns the
        // step `h f(y)`; the steps solve with the factors instead of forming
        // the inverse (for seven states a solve with F's seven columns costs
        // what the inverse alone would; the product with F is saved)
        let at = |y: &SVector<Real, SS>, m: &mut Implicit<SS>| {
            let speed = SVector::<Real, N>::from_fn(|i, _| y[3 + i]);
            let (tau, d_speed, d_theta) = self.torques(&speed, y[N + 3], u);
            let momentum = self.momentum(y, &speed);
            let mut a = self.jacobian_at(y, &d_speed, &d_theta, &momentum);
            a *= h;
            m.factorize(&a);
            self.derivative_at(y, &tau, &momentum) * h
        };
        let mut m = Implicit::empty();
        let mut dy = at(&y, &mut m);
        for _ in 0..STIFF_IMPLICIT_STEPS {
            m.apply(&mut dy);
            y += dy;
            // the step's transition is that of backward Euler,
            // (I − hA(y_next))⁻¹: a settled stiff mode's sensitivities are
            // those at its equilibrium, not where the step began
            dy = at(&y, &mut m);
            m.apply(&mut f);
        }
        (y, f)
    }
}

/// One linearly implicit step's operator `(I − hA)⁻¹`, kept as the LU
/// factors of `I − hA` (partial pivoting), or explicit Euler's `I + hA`
/// where `I − hA` is singular. Factorized in place: on a small processor
/// the stiff path's frame is the deepest of a step, so no second matrix
/// of this size is made for it.
struct Implicit<const SS: usize> {
    /// `L` below the diagonal (unit diagonal implied) and `U` above it,
    /// or `I + hA` when `explicit`.
    lu: SMatrix<Real, SS, SS>,
    /// The reciprocals of `U`'s diagonal.
    inv_diag: SVector<Real, SS>,
    /// The row swapped with each row in turn.
    perm: [u8; SS],
    explicit: bool,
}

impl<const SS: usize> Implicit<SS> {
    /// Storage to factorize into.
    fn empty() -> Self {
        Self {
            lu: SMatrix::zeros(),
            inv_diag: SVector::zeros(),
            perm: [0; SS],
            explicit: false,
        }
    }

    /// The operator of `a = hA` (for the tests, which are `f64`'s).
    #[cfg(all(test, not(feature = "f32-filters")))]
    fn new(a: &SMatrix<Real, SS, SS>) -> Self {
        let mut m = Self::empty();
        m.factorize(a);
        m
    }

    /// Factorizes `I − a` (`a = hA`). Zero multipliers are skipped: the
    /// parameter's row of `I − hA` is a unit row, so its elimination
    /// costs nothing. Its own frame, as [`Self::apply`]'s: their
    /// temporaries are not on the stiff path's frame.
    #[inline(never)]
    fn factorize(&mut self, a: &SMatrix<Real, SS, SS>) {
        let unit = |i: usize, j: usize| if i == j { 1.0 } else { 0.0 };
        let m = &mut self.lu;
        *m = SMatrix::from_fn(|i, j| unit(i, j) - a[(i, j)]);
        self.explicit = false;
        for k in 0..SS {
            let mut piv = k;
            for i in k + 1..SS {
                if real::abs(m[(i, k)]) > real::abs(m[(piv, k)]) {
                    piv = i;
                }
            }
            if m[(piv, k)] == 0.0 {
                *m = SMatrix::from_fn(|i, j| unit(i, j) + a[(i, j)]);
                self.explicit = true;
                return;
            }
            m.swap_rows(k, piv);
            self.perm[k] = piv as u8;
            let inv = 1.0 / m[(k, k)];
            self.inv_diag[k] = inv;
            for i in k + 1..SS {
                let l = m[(i, k)] * inv;
                m[(i, k)] = l;
                if l == 0.0 {
                    continue;
                }
                for j in k + 1..SS {
                    m[(i, j)] -= l * m[(k, j)];
                }
            }
        }
    }

    /// `b ← (I − hA)⁻¹ b` (or `(I + hA) b`), for a vector or a matrix.
    #[inline(never)]
    fn apply<const C: usize>(&self, b: &mut SMatrix<Real, SS, C>) {
        let lu = &self.lu;
        if self.explicit {
            *b = lu * *b;
            return;
        }
        for (k, &p) in self.perm.iter().enumerate() {
            b.swap_rows(k, usize::from(p));
        }
        for c in 0..C {
            for k in 0..SS {
                let v = b[(k, c)];
                if v == 0.0 {
                    continue;
                }
                for i in k + 1..SS {
                    b[(i, c)] -= lu[(i, k)] * v;
                }
            }
            for k in (0..SS).rev() {
                let mut v = b[(k, c)];
                for j in k + 1..SS {
                    v -= lu[(k, j)] * b[(j, c)];
                }
                b[(k, c)] = v * self.inv_diag[k];
            }
        }
    }
}

/// The size convention `SS = N + 4` (compile-time checked where used).
pub(crate) const fn assert_sizes<const N: usize, const SS: usize>() {
    const { assert!(SS == N + 4, "state size must be N + 4") }
}

/// Observation size `OS = N + 3` check.
pub(crate) const fn assert_obs<const N: usize, const OS: usize>() {
    const { assert!(OS == N + 3, "observation size must be N + 3") }
}

// double-precision checks of the model (finite differences to 1e-6, a fine
// integration to 1e-9): the `f32-filters` build is checked by its campaign
#[cfg(all(test, not(feature = "f32-filters")))]
mod tests {
    use super::*;

    fn check_jacobian<const N: usize, const SS: usize>(
        sc: &Spacecraft<N>,
        hyp: Hypothesis,
        x: SVector<f64, SS>,
        u: SVector<f64, N>,
    ) {
        let base = core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
        let m = FilterModel {
            sc,
            base: &base,
            hypothesis: hyp,
        };
        let a = m.jacobian(&x, &u);
        for c in 0..SS {
            let h = 1e-6 * (1.0 + x[c].abs());
            let mut xp = x;
            let mut xm = x;
            xp[c] += h;
            xm[c] -= h;
            let fd = (m.derivative(&xp, &u) - m.derivative(&xm, &u)) / (2.0 * h);
            for r in 0..SS {
                let err = (fd[r] - a[(r, c)]).abs();
                assert!(
                    err < 1e-6 * (1.0 + a[(r, c)].abs()),
                    "{hyp:?} d f[{r}]/d x[{c}]: fd {} vs analytic {}",
                    fd[r],
                    a[(r, c)]
                );
            }
        }
    }

    #[test]
    fn jacobians_match_finite_differences_for_every_hypothesis() {
        let sc = Spacecraft::reference();
        let u = SVector::from([0.05, -0.02, 0.1]);
        let hyps = [
            Hypothesis::NoFault,
            Hypothesis::Cause {
                wheel: 0,
                cause: Cause::MotorConstant,
            },
            Hypothesis::Cause {
                wheel: 1,
                cause: Cause::Viscous,
            },
            Hypothesis::Cause {
                wheel: 2,
                cause: Cause::Coulomb,
            },
            Hypothesis::Cause {
                wheel: 0,
                cause: Cause::Bias,
            },
            Hypothesis::DeliveredTorque { wheel: 1 },
        ];
        for hyp in hyps {
            // near zero speed (smooth sign and Stribeck active) and far from it
            for speeds in [[3.0, -0.02, 40.0], [-150.0, 0.01, 1.0]] {
                let mut x = SVector::<f64, 7>::zeros();
                x[0] = 0.02;
                x[1] = -0.03;
                x[2] = 0.01;
                for i in 0..3 {
                    x[3 + i] = speeds[i];
                }
                x[6] = match hyp {
                    Hypothesis::Cause {
                        cause: Cause::MotorConstant,
                        ..
                    } => 0.7,
                    Hypothesis::Cause {
                        cause: Cause::Viscous,
                        ..
                    } => 4e-4,
                    Hypothesis::Cause {
                        cause: Cause::Coulomb,
                        ..
                    } => 5e-3,
                    _ => 0.01,
                };
                check_jacobian(&sc, hyp, x, u);
            }
        }
        let sc4 = Spacecraft::pyramid4();
        let mut x = SVector::<f64, 8>::from([0.01, 0.02, -0.01, 20.0, -5.0, 0.5, 100.0, 1e-3]);
        check_jacobian(
            &sc4,
            Hypothesis::Cause {
                wheel: 3,
                cause: Cause::Viscous,
            },
            x,
            SVector::from([0.01, 0.02, -0.03, 0.04]),
        );
        x[7] = 0.5;
        check_jacobian(
            &sc4,
            Hypothesis::Cause {
                wheel: 2,
                cause: Cause::MotorConstant,
            },
            x,
            SVector::from([0.01, 0.02, -0.03, 0.04]),
        );
    }

    proptest::proptest! {
        #[test]
        fn the_implicit_steps_solve_equals_the_inverse(
            entries in proptest::collection::vec(-3.0f64..3.0, 42),
            rhs in proptest::collection::vec(-1.0f64..1.0, 49),
        ) {
            // a = hA with the augmented state's structure (a zero last
            // row) and entries large enough that the pivoting reorders
            // rows; against nalgebra's general inverse
            let mut a = SMatrix::<f64, 7, 7>::zeros();
            for (k, v) in entries.iter().enumerate() {
                a[(k / 7, k % 7)] = *v;
            }
            let b = SMatrix::<f64, 7, 7>::from_column_slice(&rhs);
            let eye = SMatrix::<f64, 7, 7>::identity();
            let Some(inv) = (eye - a).try_inverse() else {
                return Ok(());
            };
            let expected = inv * b;
            let mut got = b;
            Implicit::new(&a).apply(&mut got);
            let scale = 1.0 + inv.abs().max() * b.abs().max();
            for (g, e) in got.iter().zip(expected.iter()) {
                proptest::prop_assert!((g - e).abs() < 1e-9 * scale, "{g} vs {e}");
            }
            let mut v = b.column(0).into_owned();
            Implicit::new(&a).apply(&mut v);
            let ev = inv * b.column(0);
            for (g, e) in v.iter().zip(ev.iter()) {
                proptest::prop_assert!((g - e).abs() < 1e-9 * scale, "{g} vs {e}");
            }
        }
    }

    #[test]
    fn a_singular_implicit_step_is_explicit_eulers() {
        let a = SMatrix::<f64, 7, 7>::identity();
        let mut b = SMatrix::<f64, 7, 2>::from_fn(|i, j| (i + 2 * j) as f64);
        let expected = b * 2.0;
        Implicit::new(&a).apply(&mut b);
        assert_eq!(b, expected);
    }

    #[test]
    fn stiff_friction_at_rest_is_propagated_like_a_fine_integration() {
        // a Coulomb level of 0.03 N m on a wheel at rest: its pole
        // |dtau/dW| / Js = 0.03 / 0.05 / 0.01 = 60/s, six times the sample
        // rate. The sample's state must match 1000 plain RK4 steps, and F
        // the finite differences of that fine integration; one RK4 step
        // and a second-order F over 0.1 s are unstable there
        let sc = Spacecraft::reference();
        let base = core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
        let m = FilterModel {
            sc: &sc,
            base: &base,
            hypothesis: Hypothesis::Cause {
                wheel: 0,
                cause: Cause::Coulomb,
            },
        };
        let u = SVector::from([-0.005, 0.01, 0.0]);
        let x = SVector::<f64, 7>::from([1e-4, -2e-4, 1e-4, 0.02, 30.0, -60.0, 0.03]);
        let dt = 0.1;
        let fine = |x0: &SVector<f64, 7>| {
            let (n, mut y) = (1000, *x0);
            let h = dt / n as f64;
            for _ in 0..n {
                let k1 = m.derivative(&y, &u);
                let k2 = m.derivative(&(y + k1 * (h / 2.0)), &u);
                let k3 = m.derivative(&(y + k2 * (h / 2.0)), &u);
                let k4 = m.derivative(&(y + k3 * h), &u);
                y += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
            }
            y
        };
        let (y, f) = m.propagate(&x, &u, dt, 1);
        let reference = fine(&x);
        // the wheel settles at W_eps atanh(u / (c + d)) in both, to within
        // a fiftieth of the tachometer noise
        for i in 0..7 {
            let err = (y[i] - reference[i]).abs();
            assert!(
                err < 1e-3 * (1.0 + reference[i].abs()),
                "state {i}: {} vs {}",
                y[i],
                reference[i]
            );
        }
        for c in 0..7 {
            let h = 1e-6 * (1.0 + x[c].abs());
            let (mut xp, mut xm) = (x, x);
            xp[c] += h;
            xm[c] -= h;
            let fd = (fine(&xp) - fine(&xm)) / (2.0 * h);
            for r in 0..7 {
                assert!(
                    (fd[r] - f[(r, c)]).abs() < 0.05 * (1.0 + fd[r].abs()),
                    "F[{r},{c}]: {} vs fine {}",
                    f[(r, c)],
                    fd[r]
                );
            }
        }
        // the wheel's own entry of F is a decay, not the blow-up of one step
        assert!(f[(3, 3)].abs() < 0.05, "{}", f[(3, 3)]);
    }

    #[test]
    fn no_fault_model_matches_the_plant() {
        // The filter model's wheel equations equal the simulator's plant.
        let sc = Spacecraft::reference();
        let base = core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
        let m = FilterModel {
            sc: &sc,
            base: &base,
            hypothesis: Hypothesis::NoFault,
        };
        let x = SVector::<f64, 7>::from([0.01, -0.02, 0.03, 50.0, -20.0, 3.0, 0.0]);
        let u = SVector::from([0.05, -0.02, 0.1]);
        let f = m.derivative(&x, &u);
        let ps = crate::models::PlantState::new(
            crate::math::quat_identity(),
            Vector3::new(0.01, -0.02, 0.03),
            SVector::from([50.0, -20.0, 3.0]),
        );
        let d = crate::models::dynamics::derivative(&sc, &ps, &u, &base, &Vector3::zeros());
        for i in 0..3 {
            assert_eq!(f[i], d.dw[i]);
            assert_eq!(f[3 + i], d.dwheel[i]);
        }
        assert_eq!(f[6], 0.0);
    }
}

#[cfg(all(test, not(feature = "f32-filters")))]
mod linearized {
    use super::*;

    /// 1000 plain RK4 steps over `dt`, independent of `propagate`.
    fn fine<const N: usize, const SS: usize>(
        m: &FilterModel<'_, N>,
        x: &SVector<f64, SS>,
        u: &SVector<f64, N>,
        dt: f64,
    ) -> SVector<f64, SS> {
        let (n, mut y) = (1000, *x);
        let h = dt / n as f64;
        for _ in 0..n {
            let k1 = m.derivative(&y, u);
            let k2 = m.derivative(&(y + k1 * (h / 2.0)), u);
            let k3 = m.derivative(&(y + k2 * (h / 2.0)), u);
            let k4 = m.derivative(&(y + k3 * h), u);
            y += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        }
        y
    }

    /// The state `[ω, W]` = `w` with the hypothesis' nominal parameter.
    fn state(sc: &Spacecraft<3>, hypothesis: Hypothesis, w: [f64; 6]) -> SVector<f64, 7> {
        let mut x = SVector::<f64, 7>::zeros();
        x.fixed_rows_mut::<6>(0).copy_from_slice(&w);
        x[6] = hypothesis.nominal_parameter(sc);
        x
    }

    fn hypotheses() -> [Hypothesis; 4] {
        [
            Hypothesis::NoFault,
            Hypothesis::Cause {
                wheel: 1,
                cause: Cause::Viscous,
            },
            Hypothesis::Cause {
                wheel: 0,
                cause: Cause::MotorConstant,
            },
            Hypothesis::DeliveredTorque { wheel: 2 },
        ]
    }

    #[test]
    fn away_from_rest_the_linearized_step_matches_a_fine_integration() {
        // wheels spinning beyond the friction's curved region, a fast slew
        // (0.03 rad/s) and large commands: the step must agree with 1000
        // RK4 steps to far below the sensors' noise (gyro 1e-5 rad/s,
        // tachometer 1e-2 rad/s; the largest errors, 1.3e-8 and 1e-7, come
        // from the gyroscopic coupling at 400 rad/s)
        let sc = Spacecraft::reference();
        let base = core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
        for hypothesis in hypotheses() {
            let m = FilterModel {
                sc: &sc,
                base: &base,
                hypothesis,
            };
            for (w, u) in [
                ([0.01, -0.02, 0.03, 50.0, -60.0, 45.0], [0.05, -0.02, 0.1]),
                (
                    [1e-3, -2e-3, 3e-3, 100.0, 200.0, -150.0],
                    [0.01, 0.02, -0.03],
                ),
                ([0.0, 0.0, 0.0, -300.0, 400.0, 35.0], [-0.2, 0.2, 0.2]),
            ] {
                let x = state(&sc, hypothesis, w);
                let u = SVector::from(u);
                let speed = SVector::<f64, 3>::from_fn(|i, _| x[3 + i]);
                let (tau, _, _) = m.torques(&speed, x[6], &u);
                assert!(
                    m.linear_over(&speed, &m.derivative_with(&x, &speed, &tau), 0.1),
                    "{w:?} should take the linearized step"
                );
                let (y, _) = m.propagate(&x, &u, 0.1, 0);
                let reference = fine(&m, &x, &u, 0.1);
                let err = y - reference;
                let body = err.fixed_rows::<3>(0).abs().max();
                let wheels = err.fixed_rows::<3>(3).abs().max();
                assert!(
                    body < 5e-8,
                    "{hypothesis:?} {w:?}: body rate off by {body:e}"
                );
                assert!(
                    wheels < 1e-6,
                    "{hypothesis:?} {w:?}: wheel speed off by {wheels:e}"
                );
                assert_eq!(y[6], x[6], "the parameter is constant");
                // and F is the same as RK4's path computes
                assert_eq!(m.propagate(&x, &u, 0.1, 0).1, m.propagate(&x, &u, 0.1, 1).1);
            }
        }
    }

    #[test]
    fn near_rest_or_the_speed_limit_the_sample_is_rk4s() {
        // a wheel in the Stribeck region, one about to cross zero speed, and
        // one at the speed limit: the sample is RK4's, bit for bit
        let sc = Spacecraft::reference();
        let base = core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
        let top = sc.wheels()[1].max_speed;
        for hypothesis in hypotheses() {
            let m = FilterModel {
                sc: &sc,
                base: &base,
                hypothesis,
            };
            for (w, u) in [
                ([0.0, 0.0, 0.0, 10.0, 100.0, 100.0], [0.0, 0.0, 0.0]),
                ([0.0, 0.0, 0.0, 100.0, 17.0, 100.0], [0.0, -0.2, 0.0]),
                ([0.0, 0.0, 0.0, 100.0, top - 1.0, 100.0], [0.0, 0.2, 0.0]),
            ] {
                let x = state(&sc, hypothesis, w);
                let u = SVector::from(u);
                assert_eq!(
                    m.propagate(&x, &u, 0.1, 0),
                    m.propagate(&x, &u, 0.1, 1),
                    "{hypothesis:?} {w:?}"
                );
            }
        }
    }
}
