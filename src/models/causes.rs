//! The table of diagnosis causes (paper §3, the method docs: Faults and Step 2): which
//! physical parameter of a wheel changed.
//!
//! Everything that depends on the set of causes derives from [`CAUSE_TABLE`]
//! and the few `match`es on [`Cause`] in this file: the banks (one filter
//! per cause), the parameter tuning defaults, the report's probability
//! layout, the Python constants (`memmae._core.CAUSES`) and the stubs.
//! Adding a cause means a row in the table, a variant, and its physics in
//! [`Cause::apply`] and [`Cause::torque_derivative`].
//!
//! | cause | θ (internal) | reported | nominal θ | domain of θ | `∂τ/∂θ` |
//! |---|---|---|---|---|---|
//! | `K` | gain ratio `K / K_nominal` | N m/A | 1 | `[0, 1.5]` | `K_nom sat(i_cmd)` |
//! | `b` | viscous coefficient | N m s/rad | wheel's `b` | `[0, ∞)` | `−W` |
//! | `c` | Coulomb level | N m | wheel's `c` | `[0, ∞)` | `−s(W)` |
//! | bias | added motor torque | N m | 0 | ℝ | `1` |

use super::faults::WheelHealth;
use super::spacecraft::WheelParams;
use super::wheel::WheelLaw;

/// A diagnosis cause: the parameter that changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Cause {
    /// Motor constant `K` (dead wheel or decreased reaction torque).
    MotorConstant,
    /// Viscous friction `b`.
    Viscous,
    /// Coulomb friction `c`.
    Coulomb,
    /// Bias torque.
    Bias,
}

/// Number of causes (a cause bank runs this many filters plus no-fault).
pub const CAUSE_COUNT: usize = 4;

/// One row of the cause table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CauseInfo {
    /// The cause.
    pub cause: Cause,
    /// Letter used in reports and files (`K`, `b`, `c`, `bias`).
    pub letter: &'static str,
    /// Unit of the reported (physical) estimate.
    pub unit: &'static str,
    /// What the cause means physically.
    pub meaning: &'static str,
    /// Lower end of the estimated parameter's domain (internal units).
    pub min: f64,
    /// Upper end of the domain (internal units).
    pub max: f64,
    /// Default random-walk density of the augmented parameter, unit/√s.
    pub process_noise: f64,
    /// Default prior standard deviation when a filter starts.
    pub prior_std: f64,
}

/// The causes in bank order (after the no-fault filter).
pub const CAUSE_TABLE: [CauseInfo; CAUSE_COUNT] = [
    CauseInfo {
        cause: Cause::MotorConstant,
        letter: "K",
        unit: "N m/A",
        meaning: "motor constant (dead wheel or decreased reaction torque)",
        min: 0.0,
        max: 1.5,
        process_noise: 1e-2,
        prior_std: 0.5,
    },
    CauseInfo {
        cause: Cause::Viscous,
        letter: "b",
        unit: "N m s/rad",
        meaning: "viscous bearing friction",
        min: 0.0,
        max: f64::INFINITY,
        process_noise: 1e-6,
        prior_std: 1e-3,
    },
    CauseInfo {
        cause: Cause::Coulomb,
        letter: "c",
        unit: "N m",
        meaning: "Coulomb (dry) friction",
        min: 0.0,
        max: f64::INFINITY,
        process_noise: 1e-4,
        prior_std: 1e-2,
    },
    CauseInfo {
        cause: Cause::Bias,
        letter: "bias",
        unit: "N m",
        meaning: "continuous unwanted motor torque",
        min: f64::NEG_INFINITY,
        max: f64::INFINITY,
        process_noise: 1e-4,
        prior_std: 1e-2,
    },
];

impl Cause {
    /// Every cause, in table order.
    pub const ALL: [Cause; CAUSE_COUNT] = [
        Cause::MotorConstant,
        Cause::Viscous,
        Cause::Coulomb,
        Cause::Bias,
    ];

    /// Position in [`CAUSE_TABLE`].
    pub const fn index(self) -> usize {
        self as usize
    }
    /// The cause's row of the table.
    pub const fn info(self) -> &'static CauseInfo {
        &CAUSE_TABLE[self as usize]
    }
    /// The letter used in reports: `K`, `b`, `c`, `bias`.
    pub const fn letter(self) -> &'static str {
        self.info().letter
    }
    /// The cause with this letter.
    pub fn from_letter(letter: &str) -> Option<Cause> {
        Cause::ALL.into_iter().find(|c| c.letter() == letter)
    }

    /// The fault-free value of the parameter `θ` on wheel `p`.
    pub fn nominal(self, p: &WheelParams) -> f64 {
        match self {
            Cause::MotorConstant => 1.0,
            Cause::Viscous => p.viscous,
            Cause::Coulomb => p.coulomb,
            Cause::Bias => 0.0,
        }
    }

    /// `θ` in the unit users see (the `K` ratio times the nominal `K`).
    pub fn physical(self, p: &WheelParams, theta: f64) -> f64 {
        match self {
            Cause::MotorConstant => theta * p.motor_constant,
            _ => theta,
        }
    }

    /// Projects `θ` onto the domain of the table.
    pub fn clamp(self, theta: f64) -> f64 {
        let i = self.info();
        match self {
            Cause::Bias => theta,
            Cause::MotorConstant => theta.clamp(i.min, i.max),
            _ => theta.max(i.min),
        }
    }

    /// Sets the parameter of a wheel's health to `θ`.
    pub fn apply(self, h: &mut WheelHealth, theta: f64) {
        match self {
            Cause::MotorConstant => h.motor_scale = theta,
            Cause::Viscous => h.viscous = theta,
            Cause::Coulomb => h.coulomb = theta,
            Cause::Bias => h.bias = theta,
        }
    }

    /// `∂τ/∂θ` of the wheel's net torque for command `u`, speed `w` and the
    /// smooth sign `sign = s(w)` of the friction law.
    pub fn torque_derivative(self, law: &WheelLaw<'_>, u: f64, w: f64, sign: f64) -> f64 {
        match self {
            Cause::MotorConstant => law.params().motor_constant * law.commanded_current(u),
            Cause::Viscous => -w,
            Cause::Coulomb => -sign,
            Cause::Bias => 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_order_matches_the_enum() {
        for (k, row) in CAUSE_TABLE.iter().enumerate() {
            assert_eq!(row.cause.index(), k);
            assert_eq!(Cause::ALL[k], row.cause);
            assert_eq!(Cause::from_letter(row.letter), Some(row.cause));
            assert!(row.min < row.max && row.process_noise > 0.0 && row.prior_std > 0.0);
        }
    }

    #[test]
    fn torque_derivative_matches_finite_differences_of_the_net_torque() {
        let p = WheelParams::reference(nalgebra::Vector3::x());
        let (u, w, eps) = (0.03, 7.0, 0.05);
        for c in Cause::ALL {
            let theta = c.nominal(&p) + 0.1 * c.info().prior_std;
            let tau = |th: f64| {
                let mut h = WheelHealth::nominal(&p);
                c.apply(&mut h, th);
                super::super::wheel::net_torque(&p, &h, u, w, eps)
            };
            let d = 1e-7;
            let fd = (tau(theta + d) - tau(theta - d)) / (2.0 * d);
            let sign = crate::math::smooth_sign(w, eps);
            let law = WheelLaw::of(&p, eps);
            let an = c.torque_derivative(&law, u, w, sign);
            assert!((fd - an).abs() < 1e-6, "{c:?}: {fd} vs {an}");
        }
    }
}
