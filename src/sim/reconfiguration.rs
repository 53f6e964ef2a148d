//! Recovery after isolation (the "R" of FDIR): what the attitude controller
//! should do with each wheel, given the diagnoser's report.
//!
//! Each sample [`Reconfiguration::update`] reads the [`Report`] and sets one
//! [`WheelAction`] per wheel; [`Reconfiguration::command`] turns the body
//! torque the controller wants into wheel commands under those actions.
//! `no_std`, no allocation, no panic on any report.
//!
//! | wheel's report | action |
//! |---|---|
//! | healthy (never flagged, or cleared) | nominal (restored on clear) |
//! | flagged, cause not decided yet | unchanged (the last decided action of the episode, else nominal) |
//! | decided "no fault" | nominal |
//! | `K`, ratio below [`DEAD_RATIO`] | excluded from the allocation |
//! | `K`, ratio `ρ` at or above it | allocated as a wheel of authority `min(1, ρ + 2σ)` (σ: the ratio's standard deviation; its command is scaled by the inverse where it alone can act, the lost authority moves to the others where redundancy allows) |
//! | `b` or `c` | the estimated extra friction fed forward at the measured speed |
//! | bias | the estimated bias fed forward (subtracted) |
//! | a set holding `K` (`K\|b`, `K\|bias`, ...) | excluded on a redundant set (safe whether the motor or the friction or a bias is at fault); nominal on a set that needs every wheel |
//! | a set of friction and bias causes (`b\|c`, `c\|bias`, `b\|c\|bias`) | nominal: each member's compensation is wrong under the others; the controller's integral absorbs a small constant torque |
//!
//! An exclusion that would leave some body axis without authority is
//! refused on a redundant set (the wheel stays allocated, counted in
//! [`Reconfiguration::refused`]); on a set with no redundancy (three
//! wheels) a dead wheel is excluded all the same (it produces nothing), and
//! the axis it served is reported uncontrollable
//! ([`Reconfiguration::uncontrollable`]). The allocation is the
//! minimum-norm one over the wheels in use, weighted by their authority,
//! recomputed only when an action changes.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::controller::saturation_scale;
use crate::estimators::{Decision, Report, WheelState};
use crate::models::{Cause, Spacecraft};

/// A `K` ratio below this is a dead motor: the wheel is taken out.
pub const DEAD_RATIO: f64 = 0.1;
/// Singular values of the allocation below this fraction of the largest
/// mean an axis without authority.
const RANK_TOLERANCE: f64 = 1e-6;

/// What the controller does with one wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WheelAction {
    /// As designed.
    Nominal,
    /// Not used: no command, no share of the allocation.
    Excluded,
    /// Allocated with this authority (the estimated `K` ratio).
    Weak(f64),
    /// Extra friction fed forward: the estimated viscous coefficient
    /// (N m s/rad) or Coulomb friction (N m) replacing the nominal one.
    Friction {
        /// Which parameter.
        cause: Cause,
        /// Its estimate, in the physical unit.
        value: f64,
    },
    /// The estimated bias torque, N m, subtracted from the command.
    Bias(f64),
}

/// The recovery state of an `N`-wheel spacecraft.
#[derive(Debug, Clone, PartialEq)]
pub struct Reconfiguration<const N: usize> {
    actions: [WheelAction; N],
    allocation: SMatrix<f64, N, 3>,
    uncontrollable: Option<Vector3<f64>>,
    refused: u64,
    changes: u64,
    /// Wheels whose action was forced ([`Self::force`]): reports leave them.
    pinned: [bool; N],
}

impl<const N: usize> Reconfiguration<N> {
    /// Every wheel nominal: the spacecraft's minimum-norm allocation.
    pub fn new(sc: &Spacecraft<N>) -> Self {
        Self {
            actions: [WheelAction::Nominal; N],
            allocation: *sc.distribution(),
            uncontrollable: None,
            refused: 0,
            changes: 0,
            pinned: [false; N],
        }
    }

    /// The action per wheel (0-based).
    pub fn actions(&self) -> &[WheelAction; N] {
        &self.actions
    }
    /// The allocation in use: body torque to wheel torques, before the sign
    /// of the reaction (`N × 3`).
    pub fn allocation(&self) -> &SMatrix<f64, N, 3> {
        &self.allocation
    }
    /// The unit body axis no wheel in use can act on, if any.
    pub fn uncontrollable(&self) -> Option<Vector3<f64>> {
        self.uncontrollable
    }
    /// Exclusions refused so far because they would leave an axis without
    /// authority on a redundant set.
    pub fn refused(&self) -> u64 {
        self.refused
    }
    /// Changes of the allocation so far.
    pub fn changes(&self) -> u64 {
        self.changes
    }

    /// Reads one report; returns whether an action changed (the allocation
    /// was then recomputed).
    pub fn update(&mut self, sc: &Spacecraft<N>, report: &Report) -> bool {
        let mut wanted = self.actions;
        for (i, w) in report.wheels().iter().enumerate().take(N) {
            if self.pinned[i] {
                continue;
            }
            wanted[i] = match w.state {
                WheelState::Healthy => WheelAction::Nominal,
                _ => match w
                    .diagnosis
                    .map(|d| (d.decision, d.estimate, d.estimate_std))
                {
                    Some((Decision::NoFault, ..)) => WheelAction::Nominal,
                    Some((Decision::Causes(set), est, std)) => {
                        self.action_for(sc, i, set.0, est, std)
                    }
                    _ => self.actions[i],
                },
            };
        }
        if wanted == self.actions {
            return false;
        }
        self.apply(sc, wanted)
    }

    /// Forces the actions (a command from the ground, or a test of a false
    /// isolation) and pins every wheel not forced to nominal, so later
    /// reports leave it until [`Self::release`]. The same checks as
    /// [`Self::apply`]; returns whether an action changed.
    pub fn force(&mut self, sc: &Spacecraft<N>, actions: [WheelAction; N]) -> bool {
        let changed = self.apply(sc, actions);
        for i in 0..N {
            self.pinned[i] = self.actions[i] != WheelAction::Nominal;
        }
        changed
    }

    /// Unpins every wheel: the next report decides their actions again.
    pub fn release(&mut self) {
        self.pinned = [false; N];
    }

    /// Sets the actions (checked: an exclusion that loses an axis on a
    /// redundant set is refused). Returns whether an action changed.
    pub fn apply(&mut self, sc: &Spacecraft<N>, wanted: [WheelAction; N]) -> bool {
        let mut wanted = wanted;
        let mut allocation = Self::allocate(sc, &wanted);
        // an exclusion that leaves an axis without authority: refused on a
        // redundant set (one at a time, the later wheels first)
        if N > 3 {
            while allocation.1.is_some() {
                let Some(i) = (0..N).rev().find(|&i| {
                    wanted[i] == WheelAction::Excluded && self.actions[i] != WheelAction::Excluded
                }) else {
                    break;
                };
                wanted[i] = self.actions[i];
                self.refused += 1;
                allocation = Self::allocate(sc, &wanted);
            }
        }
        if wanted == self.actions {
            return false;
        }
        self.actions = wanted;
        self.allocation = allocation.0;
        self.uncontrollable = allocation.1;
        self.changes += 1;
        true
    }

    /// Wheel torque commands, N m, for the body torque `tau` the controller
    /// wants (the body feels `−A τ_wheel`), at the measured wheel speeds.
    /// If a wheel would exceed its limit the whole command is scaled down,
    /// keeping the torque's direction, as the controller does.
    pub fn command(
        &self,
        sc: &Spacecraft<N>,
        tau: &Vector3<f64>,
        wheel_speed: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let mut cmd = -(self.allocation * tau);
        let limits = SVector::<f64, N>::from_fn(|i, _| sc.wheels()[i].max_torque());
        let scale = saturation_scale(&cmd, &limits);
        if scale > 1.0 {
            cmd /= scale;
        }
        self.compensate(sc, &mut cmd, wheel_speed, tau);
        cmd
    }

    /// Adds the feed-forward of friction and bias actions to allocated
    /// commands, sets the command of excluded wheels, and keeps every
    /// command within its wheel's torque limit. `tau` is the body torque
    /// the controller asked for.
    ///
    /// An excluded wheel gets no torque on a redundant set (the others
    /// carry its share). Where its exclusion lost an axis (no redundancy),
    /// it keeps the command its axis would get from the nominal allocation,
    /// outside the others' saturation scaling: a dead motor ignores it, and
    /// a motor that comes back is seen to respond, so the wheel clears and
    /// the axis returns. (Commanded nothing, a wheel whose fault ended could
    /// never be proven healthy, and its axis stayed lost for the rest of the
    /// flight: campaign seed 11 run 126, pointing error 1.3 deg without
    /// recovery and 83 deg with it.)
    pub fn compensate(
        &self,
        sc: &Spacecraft<N>,
        cmd: &mut SVector<f64, N>,
        wheel_speed: &SVector<f64, N>,
        tau: &Vector3<f64>,
    ) {
        let probe = self.uncontrollable.map(|_| -(sc.distribution() * tau));
        for (i, a) in self.actions.iter().enumerate() {
            let p = &sc.wheels()[i];
            let w = wheel_speed[i];
            let ff = match *a {
                WheelAction::Friction { cause, value } => {
                    let (b, c) = match cause {
                        Cause::Viscous => (value, p.coulomb),
                        _ => (p.viscous, value),
                    };
                    let law = sc.law(i);
                    law.friction_terms(b, c, w).0 - law.friction_terms(p.viscous, p.coulomb, w).0
                }
                WheelAction::Bias(b) => -b,
                WheelAction::Excluded => probe.map_or(0.0, |p| p[i]) - cmd[i],
                _ => 0.0,
            };
            cmd[i] = (cmd[i] + ff).clamp(-p.max_torque(), p.max_torque());
        }
    }

    /// The action for a decided set with the estimate of its cause and the
    /// estimate's standard deviation. A weak wheel is compensated for the
    /// ratio two standard deviations above the estimate (never above 1): a
    /// poorly known ratio is under-compensated rather than over-driven.
    fn action_for(
        &self,
        sc: &Spacecraft<N>,
        i: usize,
        set: u8,
        estimate: f64,
        std: f64,
    ) -> WheelAction {
        let k = Cause::MotorConstant.index();
        let has_k = set & (1 << k) != 0;
        let single = set.count_ones() == 1;
        if single {
            let p = &sc.wheels()[i];
            let finite = estimate.is_finite();
            if has_k {
                let ratio = if finite {
                    estimate / p.motor_constant
                } else {
                    0.0
                };
                let sigma = if std.is_finite() {
                    std / p.motor_constant
                } else {
                    f64::INFINITY
                };
                return if ratio < DEAD_RATIO {
                    WheelAction::Excluded
                } else {
                    WheelAction::Weak((ratio + 2.0 * sigma).min(1.0))
                };
            }
            if !finite {
                return self.actions[i];
            }
            if set & (1 << Cause::Bias.index()) != 0 {
                return WheelAction::Bias(estimate);
            }
            let cause = if set & (1 << Cause::Viscous.index()) != 0 {
                Cause::Viscous
            } else {
                Cause::Coulomb
            };
            return WheelAction::Friction {
                cause,
                value: estimate.max(0.0),
            };
        }
        if has_k && N > 3 {
            WheelAction::Excluded
        } else {
            WheelAction::Nominal
        }
    }

    /// The weighted minimum-norm allocation for the actions, and the axis
    /// left without authority, if any.
    fn allocate(
        sc: &Spacecraft<N>,
        actions: &[WheelAction; N],
    ) -> (SMatrix<f64, N, 3>, Option<Vector3<f64>>) {
        // effective axes: a wheel of authority ρ delivers ρ times its command
        let mut a = *sc.axes();
        for (i, act) in actions.iter().enumerate() {
            let g = match *act {
                WheelAction::Excluded => 0.0,
                WheelAction::Weak(r) => r,
                _ => 1.0,
            };
            a.column_mut(i).scale_mut(g);
        }
        // A⁺ = Aᵀ (A Aᵀ)⁺, the 3 × 3 Gram matrix by its eigen-decomposition
        // (its eigenvalues are A's singular values squared)
        let gram = a * a.transpose();
        let eig = gram.symmetric_eigen();
        let lmax = eig.eigenvalues.max();
        let mut inv = Matrix3::zeros();
        let mut lost = None;
        for j in 0..3 {
            let v = eig.eigenvectors.column(j).into_owned();
            let l = eig.eigenvalues[j];
            if l > RANK_TOLERANCE * RANK_TOLERANCE * lmax && l > 0.0 {
                inv += v * v.transpose() / l;
            } else {
                lost = Some(v.normalize());
            }
        }
        let pinv = a.transpose() * inv;
        (pinv, lost)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::spacecraft::{pyramid_axes, WheelParams};

    fn pyramid() -> Spacecraft<4> {
        Spacecraft::new(
            Matrix3::from_diagonal(&Vector3::new(10.0, 12.0, 8.0)),
            pyramid_axes().map(WheelParams::reference),
            0.05,
        )
        .unwrap()
    }

    #[test]
    fn a_dead_wheel_is_taken_out_and_the_pyramid_keeps_three_axes() {
        let sc = pyramid();
        let mut r = Reconfiguration::new(&sc);
        let mut want = [WheelAction::Nominal; 4];
        want[0] = WheelAction::Excluded;
        assert!(r.apply(&sc, want));
        let d = r.allocation();
        assert!(d.row(0).norm() == 0.0, "no command to the excluded wheel");
        // the remaining wheels deliver any body torque exactly
        assert!((sc.axes() * d - Matrix3::identity()).abs().max() < 1e-12);
        assert_eq!(r.uncontrollable(), None);
        // minimum norm: the same as the pseudo-inverse of the three axes
        let a3 = SMatrix::<f64, 3, 3>::from_columns(&[
            sc.axes().column(1).into_owned(),
            sc.axes().column(2).into_owned(),
            sc.axes().column(3).into_owned(),
        ]);
        let inv = a3.try_inverse().unwrap();
        for k in 0..3 {
            assert!((d.row(k + 1) - inv.row(k)).abs().max() < 1e-12);
        }
    }

    #[test]
    fn a_second_exclusion_that_loses_an_axis_is_refused_on_the_pyramid() {
        let sc = pyramid();
        let mut r = Reconfiguration::new(&sc);
        let mut want = [WheelAction::Nominal; 4];
        want[0] = WheelAction::Excluded;
        want[2] = WheelAction::Excluded;
        // two out of a pyramid leaves two axes in a plane: one refused
        assert!(r.apply(&sc, want));
        assert_eq!(r.refused(), 1);
        assert_eq!(r.actions()[0], WheelAction::Excluded);
        assert_eq!(r.actions()[2], WheelAction::Nominal);
        assert!(
            (sc.axes() * r.allocation() - Matrix3::identity())
                .abs()
                .max()
                < 1e-12
        );
    }

    #[test]
    fn on_three_wheels_a_dead_wheel_loses_its_axis_and_keeps_the_others() {
        let sc = Spacecraft::reference();
        let mut r = Reconfiguration::new(&sc);
        let mut want = [WheelAction::Nominal; 3];
        want[1] = WheelAction::Excluded;
        assert!(r.apply(&sc, want));
        let lost = r.uncontrollable().unwrap();
        assert!((lost.abs() - Vector3::y()).norm() < 1e-12);
        let tau = Vector3::new(1e-3, 2e-3, -3e-3);
        let cmd = r.command(&sc, &tau, &SVector::from([10.0, 20.0, 30.0]));
        // the excluded wheel is still commanded what its axis needs (a dead
        // motor ignores it; one that comes back is seen to respond) ...
        assert!((cmd[1] + 2e-3).abs() < 1e-15);
        // ... and, dead, delivers nothing: x and z delivered, y lost
        let mut delivered = cmd;
        delivered[1] = 0.0;
        let body = -(sc.axes() * delivered);
        assert!((body - Vector3::new(1e-3, 0.0, -3e-3)).norm() < 1e-15);
        // its command does not scale the others down when it saturates
        let big = Vector3::new(1e-3, 5.0, -3e-3);
        let cmd = r.command(&sc, &big, &SVector::zeros());
        assert!((cmd[0] + 1e-3).abs() < 1e-15 && (cmd[2] - 3e-3).abs() < 1e-15);
        assert_eq!(cmd[1], -sc.wheels()[1].max_torque());
        // on a redundant set an excluded wheel gets nothing
        let sc4 = Spacecraft::pyramid4();
        let mut r4 = Reconfiguration::new(&sc4);
        let mut want4 = [WheelAction::Nominal; 4];
        want4[0] = WheelAction::Excluded;
        assert!(r4.apply(&sc4, want4) && r4.uncontrollable().is_none());
        assert_eq!(r4.command(&sc4, &tau, &SVector::zeros())[0], 0.0);
    }

    #[test]
    fn a_weak_wheel_delivers_the_wanted_torque() {
        for ratio in [0.3, 0.7] {
            let sc = pyramid();
            let mut r = Reconfiguration::new(&sc);
            let mut want = [WheelAction::Nominal; 4];
            want[1] = WheelAction::Weak(ratio);
            r.apply(&sc, want);
            let tau = Vector3::new(2e-3, -1e-3, 5e-4);
            let cmd = r.command(&sc, &tau, &SVector::zeros());
            let mut delivered = cmd;
            delivered[1] *= ratio;
            assert!((-(sc.axes() * delivered) - tau).norm() < 1e-15);
            // on three wheels the weak wheel's command is scaled by 1 / ratio
            let sc3 = Spacecraft::reference();
            let mut r3 = Reconfiguration::new(&sc3);
            r3.apply(
                &sc3,
                [
                    WheelAction::Nominal,
                    WheelAction::Weak(ratio),
                    WheelAction::Nominal,
                ],
            );
            let plain = -(sc3.distribution() * tau);
            let c3 = r3.command(&sc3, &tau, &SVector::zeros());
            assert!((c3[1] - plain[1] / ratio).abs() < 1e-15 && c3[0] == plain[0]);
        }
    }

    #[test]
    fn friction_and_bias_are_fed_forward() {
        let sc = Spacecraft::reference();
        let p = sc.wheels()[0];
        let mut r = Reconfiguration::new(&sc);
        let speeds = SVector::from([100.0, -50.0, 0.0]);
        r.apply(
            &sc,
            [
                WheelAction::Friction {
                    cause: Cause::Viscous,
                    value: 4e-4,
                },
                WheelAction::Bias(0.01),
                WheelAction::Nominal,
            ],
        );
        let tau = Vector3::zeros();
        let cmd = r.command(&sc, &tau, &speeds);
        let eps = sc.sign_eps();
        let extra = crate::models::wheel::friction_torque(&p, 4e-4, p.coulomb, 100.0, eps)
            - crate::models::wheel::friction_torque(&p, p.viscous, p.coulomb, 100.0, eps);
        assert!((cmd[0] - extra).abs() < 1e-15 && (extra - (4e-4 - 4e-6) * 100.0).abs() < 1e-12);
        assert_eq!(cmd[1], -0.01);
        assert_eq!(cmd[2], 0.0);
    }

    #[test]
    fn ambiguous_sets_get_the_safe_action() {
        let sc4 = pyramid();
        let r4 = Reconfiguration::new(&sc4);
        let k_bias = (1 << Cause::MotorConstant.index()) | (1 << Cause::Bias.index());
        let c_bias = (1 << Cause::Coulomb.index()) | (1 << Cause::Bias.index());
        assert_eq!(
            r4.action_for(&sc4, 0, k_bias, 0.0, 0.0),
            WheelAction::Excluded
        );
        assert_eq!(
            r4.action_for(&sc4, 0, c_bias, 0.01, 0.0),
            WheelAction::Nominal
        );
        let sc3 = Spacecraft::reference();
        let r3 = Reconfiguration::new(&sc3);
        assert_eq!(
            r3.action_for(&sc3, 0, k_bias, 0.0, 0.0),
            WheelAction::Nominal
        );
        // a single K: dead below the ratio, weak above
        let k = 1 << Cause::MotorConstant.index();
        assert_eq!(r3.action_for(&sc3, 0, k, 0.0, 0.0), WheelAction::Excluded);
        assert_eq!(r3.action_for(&sc3, 0, k, 0.02, 0.0), WheelAction::Weak(0.5));
        // compensated for the ratio two sigmas up; unsized: not compensated
        assert_eq!(
            r3.action_for(&sc3, 0, k, 0.02, 0.002),
            WheelAction::Weak(0.6)
        );
        assert_eq!(
            r3.action_for(&sc3, 0, k, 0.02, f64::INFINITY),
            WheelAction::Weak(1.0)
        );
        assert_eq!(
            r3.action_for(&sc3, 0, k, f64::NAN, 0.0),
            WheelAction::Excluded
        );
    }
}
