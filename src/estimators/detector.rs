//! Step 1 of MEMMAE: one sequential test per wheel (the method docs: Step 1; the metrics docs).
//!
//! # The residual
//!
//! Per wheel and sample, the rotor's angular impulse measured from the
//! tachometer and gyro differences, minus what the nominal wheel would have
//! received over the sample:
//!
//! ```text
//! e_k = Js [(W_k − W_{k−1}) + aᵀ(ω_k − ω_{k−1})] + [τ_f,nom(W̄) − u_{k−1}] dt,   W̄ = (W_k + W_{k−1}) / 2
//! ```
//!
//! with `u` the nominal delivered motor torque for the command held over
//! the sample (current and speed limits applied). For a healthy wheel the
//! physics is exact (`Js dW/dt = τ − Js aᵀ dω/dt`), so `e_k` is the
//! difference of two measurement errors `Js (n_k − n_{k−1})` plus the
//! friction-model error. The sum of `e` over any window telescopes: its
//! noise is `Js (n_b − n_a)`, of standard deviation the *noise floor*
//! `σ_D = √2 Js √(σ_W² + σ_ω²)` whatever the window's length. A persistent
//! fault torque `f` adds `∫f`, which grows with the window; so evidence
//! accumulates for small faults instead of being forgotten.
//!
//! # The test
//!
//! A two-sided CUSUM of the residual less an allowance `m_k` per sample:
//!
//! ```text
//! g⁺_k = max(0, g⁺_{k−1} + e_k − m_k − ν dt),   g⁻_k = max(0, g⁻_{k−1} − e_k − m_k − ν dt)
//! T_k  = max(g⁺_k, g⁻_k) / σ_D   (the reported statistic, in noise floors)
//! ```
//!
//! `g⁺` is the largest, over windows ending now, of the residual's excess
//! over the allowance, so a large fault trips within a sample or two and a
//! small one as soon as its integral clears the threshold. The allowance is
//! the friction-model error the configuration states,
//! `m_k = [ε |τ_f,nom(W̄)| + τ_a + (1 + ε)(c + d) r_k] dt`, where `ε` is
//! `friction_allowance`, `τ_a` `torque_allowance`, and `r_k` covers the
//! smooth sign near zero speed, where the tachometer noise is comparable to
//! `W_eps`: the residual evaluates the sign with a sharpened width that
//! undoes the noise's blur on average ([`WheelDetector::sign_width`]),
//! `r_k = SIGN_BIAS + SIGN_SPREAD (1 − tanh²(W̄ / w_rest))` near rest, plus 1
//! on a sample whose speed clearly changes sign. `ν` (`drift`, in noise
//! floors per second) discounts old evidence, which makes the false-alarm
//! bound finite.
//!
//! # The threshold from a false-alarm rate
//!
//! With the friction error inside its allowance, `T_k > h` needs some
//! `j ≥ 1` with `Js (n_k − n_{k−j}) > (h + κ j) σ_D`, `κ = ν dt`, on either
//! side, so by the union bound the per-sample false-alarm probability is at
//! most `p(h) = 2 Σ_j Q(h + κ j) ≤ (2 / κ) (φ(h) − h Q(h))` (`Q` the
//! Gaussian tail, `φ` its density). The user sets a rate per wheel-hour `R`
//! (`false_alarm_rate`); the detector solves `p(h) = R dt / 3600` for `h`.
//! Both bounds are conservative (samples are correlated), so the realized
//! rate is below the setting (measured in the campaign).
//!
//! # Friction calibration
//!
//! The stated allowance `ε` is what the friction may be, not what it is.
//! While the wheel looks healthy the detector learns its friction-model
//! error (see [`CALIBRATION_WINDOW_S`] and the `Calibration` type), and each
//! sample's increment is the larger of the nominal one above and the
//! calibrated one, `±(e + δτ̂ dt) − m_cal`, `m_cal` the allowance
//! `calibrated_allowance |τ_f|` plus [`CALIBRATION_SIGMAS`] standard
//! deviations of the calibration (near-rest terms kept). Both bound the
//! healthy residual, so their maximum does and the threshold below holds
//! unchanged; the calibrated one counts only while `|δτ̂| ≤ ε |τ_f|`.
//!
//! # Holding and clearing on positive evidence of health
//!
//! While flagged, the detector fits each cause's fault signature (`K`: the
//! command `u`; `b`: the speed; `c`: its sign; bias: 1) to the residual on
//! the samples that show the fault (`T ≥ h`), by exponentially weighted
//! least squares, one parameter each (its size taken three standard errors
//! toward zero, so a poorly known fit cannot rule anything out). A cause is
//! *plausible* when its fit
//! explains at least `plausible_ratio` of what the best fit explains
//! (a fit whose size, shrunk also by the most the friction-model error can
//! have moved it, is outside the cause's domain, [`cause_domain`], explains
//! nothing). Once
//! the fault stops showing, each plausible cause's fitted fault runs
//! through its own CUSUM (with twice the allowance, since the real
//! friction error may work against it): the cause is *ruled out* when its
//! predicted excess clears `h + clear_margin` noise floors while the
//! measured `T` stayed below `h`, i.e. the wheel was excited enough that
//! this fault would have shown, and the data agree with the nominal wheel.
//! With `rule_out_on_residual` (the default) a second CUSUM per cause,
//! `|φθ_s| − sgn(φθ_s) e − m − ν` with `θ_s` the size the fit surely has
//! whatever the friction error (`theta_surely`), also rules it out on
//! crossing the same bound: the residual fell short of the smallest fault
//! the data allow by more than the threshold. While the fault lasts (and
//! the friction error is within its allowance) its increments are at most
//! `−sgn(φθ_s) Js (n_k − n_{k−1}) − ν`, the healthy test's, so the same
//! false-alarm bound holds for a wrong rule-out. It runs over consecutive
//! quiet samples of one sign of `φθ_s` only and restarts otherwise, since
//! only there does the residual's differenced noise telescope. It needs one
//! allowance where the predicted-fault CUSUM needs two, so it rules out
//! sooner whenever the real friction error is smaller than its bound.
//! The wheel clears when every plausible cause is ruled out; until then a
//! wheel whose fault has not shown for a second is *held* (still flagged).
//! Any new evidence restarts the ruling-out.

use nalgebra::{Matrix3, Vector2, Vector3};

use crate::error::{ensure, Result};
use crate::math;
use crate::models::{Cause, Spacecraft, WheelHealth, WheelParams, CAUSE_COUNT};

use super::report::CauseSet;

/// Detector tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorConfig {
    /// False alarms per wheel-hour the threshold is set for (an upper
    /// bound of the realized rate while the model error stays within the
    /// allowances).
    pub false_alarm_rate: f64,
    /// Relative friction-model error allowed, `ε` (0.5: the true friction
    /// is within ±50 % of the configured one).
    pub friction_allowance: f64,
    /// Absolute torque-model error allowed, N m.
    pub torque_allowance: f64,
    /// Evidence discount `ν`, noise floors per second.
    pub drift: f64,
    /// Consecutive samples above the threshold to flag.
    pub confirm_samples: u32,
    /// How far, in noise floors, a cause's predicted fault must clear the
    /// threshold on nominal data to be ruled out.
    pub clear_margin: f64,
    /// A cause stays plausible while its fit explains this fraction of the
    /// best fit's.
    pub plausible_ratio: f64,
    /// Forgetting factor of the reported `κ`, `β` estimate.
    pub forgetting_factor: f64,
    /// Whether a cause is also ruled out by the residual's shortfall from
    /// the smallest fault its fit allows, `φθ_s` (a CUSUM of
    /// `|φθ_s| − sgn(φθ_s) e − m − ν` over a run of samples of one sign),
    /// besides by the predicted fault alone.
    pub rule_out_on_residual: bool,
    /// Whether the reported `κ`, `β` estimate is computed (the test does
    /// not use it; off, reports carry NaN).
    pub report_estimate: bool,
    /// Memory of the on-board friction calibration, s (0: off).
    pub calibration_memory: f64,
    /// Friction-model error the calibrated test still allows, as a fraction
    /// of the nominal friction (what the calibration's three parameters
    /// cannot describe).
    pub calibrated_allowance: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            false_alarm_rate: 1e-4,
            friction_allowance: 0.5,
            torque_allowance: 0.0,
            drift: 0.1,
            confirm_samples: 1,
            clear_margin: 2.0,
            plausible_ratio: 0.5,
            forgetting_factor: 0.9,
            rule_out_on_residual: true,
            report_estimate: true,
            calibration_memory: 120.0,
            calibrated_allowance: 0.1,
        }
    }
}

/// Seconds without evidence after which a flagged wheel is reported held.
pub const HOLD_AFTER_S: f64 = 1.0;

impl DetectorConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<()> {
        let finite_pos = |v: f64| v.is_finite() && v > 0.0;
        let finite_nonneg = |v: f64| v.is_finite() && v >= 0.0;
        ensure(
            finite_pos(self.false_alarm_rate) && self.false_alarm_rate < 3.6e6,
            "false_alarm_rate",
            0,
            "must be a positive rate per wheel-hour (below 3.6e6)",
        )?;
        ensure(
            finite_nonneg(self.friction_allowance),
            "friction_allowance",
            0,
            "must be non-negative (a fraction of the nominal friction)",
        )?;
        ensure(
            finite_nonneg(self.torque_allowance),
            "torque_allowance",
            0,
            "must be non-negative",
        )?;
        ensure(finite_pos(self.drift), "drift", 0, "must be positive")?;
        ensure(
            self.confirm_samples >= 1,
            "confirm_samples",
            0,
            "must be at least 1",
        )?;
        ensure(
            finite_nonneg(self.clear_margin),
            "clear_margin",
            0,
            "must be non-negative",
        )?;
        ensure(
            self.plausible_ratio.is_finite()
                && self.plausible_ratio > 0.0
                && self.plausible_ratio <= 1.0,
            "plausible_ratio",
            0,
            "must be in (0, 1]",
        )?;
        ensure(
            self.forgetting_factor.is_finite()
                && self.forgetting_factor > 0.0
                && self.forgetting_factor < 1.0,
            "forgetting_factor",
            0,
            "must be in (0, 1)",
        )?;
        ensure(
            self.calibration_memory == 0.0
                || (self.calibration_memory.is_finite()
                    && self.calibration_memory >= 10.0 * CALIBRATION_WINDOW_S),
            "calibration_memory",
            0,
            "must be 0 (off) or at least 50 s",
        )?;
        ensure(
            finite_nonneg(self.calibrated_allowance),
            "calibrated_allowance",
            0,
            "must be non-negative (a fraction of the nominal friction)",
        )
    }

    /// Whether the friction calibration is on.
    pub fn calibrates(&self) -> bool {
        self.calibration_memory > 0.0
    }

    /// Per-sample false-alarm probability the rate implies at sample time `dt`.
    pub fn sample_probability(&self, dt: f64) -> f64 {
        (self.false_alarm_rate * dt / 3600.0).min(0.5)
    }

    /// The threshold `h`, in noise floors, at sample time `dt`.
    pub fn threshold(&self, dt: f64) -> f64 {
        threshold_for(self.sample_probability(dt), self.drift * dt)
    }
}

/// Gaussian upper tail `Q(x)`.
pub fn gaussian_tail(x: f64) -> f64 {
    0.5 * libm::erfc(x / core::f64::consts::SQRT_2)
}

/// The union bound `(2 / κ) (φ(h) − h Q(h))` on the per-sample false-alarm
/// probability of the two-sided test at threshold `h` and drift `κ` (both
/// in noise floors, `κ` per sample).
pub fn false_alarm_bound(h: f64, kappa: f64) -> f64 {
    let phi = libm::exp(-0.5 * h * h) / libm::sqrt(2.0 * core::f64::consts::PI);
    2.0 / kappa * math::positive_part(phi - h * gaussian_tail(h))
}

/// The smallest `h ≥ 0` with [`false_alarm_bound`]`(h, κ) ≤ p` (bisection).
pub fn threshold_for(p: f64, kappa: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 40.0);
    if false_alarm_bound(lo, kappa) <= p {
        return 0.0;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if false_alarm_bound(mid, kappa) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// A sample's residual against the nominal wheel and what the model's
/// error may add to it ([`WheelDetector::residual`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Residual {
    /// The previous and this sample's speed, rad/s, and their mean.
    speed0: f64,
    speed: f64,
    mid: f64,
    /// Nominal friction at `mid`, N m, its smooth sign and Stribeck excess.
    tau_f: f64,
    sign: f64,
    stribeck: f64,
    /// Nominal motor torque of the held command, N m.
    u: f64,
    /// The residual over the sample and its allowance, N m s.
    e: f64,
    allowance: f64,
}

/// What a detector did on one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    /// Nothing changed.
    None,
    /// The wheel became flagged.
    Flagged,
    /// The flagged wheel's fault stopped showing: held, with the causes not
    /// yet ruled out.
    Held(CauseSet),
    /// The fault shows again on a held wheel.
    Resumed,
    /// The wheel was cleared, with the causes that were ruled out.
    Cleared(CauseSet),
}

/// Per-cause state while flagged: the one-parameter fit and the CUSUM of
/// its predicted fault on nominal-looking data.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct CauseFit {
    /// `Σ w φ²`, `Σ w φ e` of the fit.
    phi2: f64,
    phi_e: f64,
    /// `Σ w |φ| m`, `m` the most the friction-model error can add to the
    /// sample's residual: bounds its part of `Σ w φ e`.
    phi_m: f64,
    /// Predicted-fault CUSUMs, N m s.
    up: f64,
    down: f64,
    /// Residual CUSUM of the predicted fault's absence, N m s, over the
    /// current run of quiet samples on which the predicted fault keeps one
    /// sign (where the residual's noise telescopes), signed with it: a
    /// sample of the other sign, or a skipped one (0), starts a new run.
    shortfall: f64,
    /// The variance of `Σ w φ e` in noise floors squared: `Σ c² / 2` over
    /// the tachometer noises in it, `c` each noise's weight there. A
    /// sample's residual is the difference of two noises, so consecutive
    /// fitted samples share one and their terms cancel. The fit's standard
    /// error is `σ_D √var / Σ w φ²`.
    var: f64,
    /// The `φ` of the last sample if it was fitted and the data did not
    /// break since (its end noise is the next residual's start), else 0.
    last_phi: f64,
}

impl CauseFit {
    /// The fitted size shrunk toward zero by three standard errors (of the
    /// tachometer noise as it enters the fit, `var`), so a cause is ruled
    /// out only by a fault at least as large as the data say it surely was.
    fn theta_low(&self, floor: f64) -> f64 {
        if self.phi2 <= 0.0 {
            return 0.0;
        }
        let theta = self.phi_e / self.phi2;
        let margin = 3.0 * floor * libm::sqrt(self.var) / self.phi2;
        libm::copysign(math::positive_part(libm::fabs(theta) - margin), theta)
    }
    /// [`Self::theta_low`] shrunk further by the most the friction-model
    /// error can have moved the fit: the smallest size the data allow
    /// whatever that error, the one tested against the cause's domain.
    fn theta_surely(&self, floor: f64) -> f64 {
        if self.phi2 <= 0.0 {
            return 0.0;
        }
        let low = self.theta_low(floor);
        libm::copysign(
            math::positive_part(libm::fabs(low) - self.phi_m / self.phi2),
            low,
        )
    }
    /// Share of the residual this fit explains (`(Σφe)² / Σφ²`).
    fn explained(&self) -> f64 {
        if self.phi2 > 0.0 {
            self.phi_e * self.phi_e / self.phi2
        } else {
            0.0
        }
    }
}

/// Bias of the sharpened smooth sign under tachometer noise, a fraction of
/// `c + d` (at most 0.026 for the default noise and `W_eps`).
pub const SIGN_BIAS: f64 = 0.03;
/// Allowance for the sign's sample-to-sample spread near zero speed, a
/// fraction of `c + d` scaled by `1 − tanh²(W̄ / (W_eps + 3 σ_W/√2))`. The
/// spread is white but not telescoping: at rest the sharpened sign of a
/// noisy speed has a standard deviation of about 0.74 of `c + d` per sample;
/// a CUSUM step of that spread against a drift `μ` exceeds `h` with
/// probability about `exp(−2 μ h / s²)`, which at 0.5 is below 1e-14 for
/// the default sensors and `h`.
pub const SIGN_SPREAD: f64 = 0.5;

/// Memory of the cause fits (per evidence sample).
const FIT_FORGETTING: f64 = 0.99;

/// Length of one window of the friction calibration, s.
pub const CALIBRATION_WINDOW_S: f64 = 5.0;
/// Standard deviations of the calibrated friction the calibrated test
/// allows on top of `calibrated_allowance`.
pub const CALIBRATION_SIGMAS: f64 = 5.0;
/// The calibrated test counts only while every learned parameter is
/// within the stated friction error of its nominal value (`ε` times it)
/// to this many of its standard deviations: the calibration stands for
/// friction error the configuration allows, and a parameter beyond that is
/// something else it learned. A small fault that the nominal test's
/// allowance hides, learned as friction error while it lasted, would
/// otherwise be read against after it ends as a fault of the opposite
/// sign (the nominal test stands meanwhile; learning goes on, so a
/// calibration that recovers counts again).
pub const CALIBRATION_DOMAIN_SIGMAS: f64 = 3.0;
/// The calibration learns only where the wheel is this many rest widths
/// from zero speed (the smooth sign saturated, no sign blur).
const CALIBRATION_REST: f64 = 10.0;

/// The on-board friction calibration of one wheel: least squares of the
/// friction-model error `δτ = δb W + δc s(W) + δd s(W) exp(-(W/ws)²)` on
/// the residual summed over windows of [`CALIBRATION_WINDOW_S`] (a window's
/// sum telescopes, so its noise is one noise floor however long it is),
/// forgetting old windows with the configured memory and pulled toward no
/// error by a prior of `ε` times each nominal parameter. It learns only on
/// healthy-looking samples (not flagged, the statistic below half the
/// threshold, away from rest) and is frozen while the wheel is flagged.
/// Symmetric matrices are kept as their upper triangles (`00 01 02 11 12
/// 22`): a small processor holds one of these per wheel.
#[derive(Debug, Clone, PartialEq)]
struct Calibration {
    /// `Σ λ^age φ_w φ_wᵀ / σ_D²` over closed windows.
    info: [f64; 6],
    /// `Σ λ^age φ_w y_w / σ_D²`.
    moment: Vector3<f64>,
    /// Covariance and estimate of `[δb, δc, δd]` after the last window.
    cov: [f64; 6],
    theta: Vector3<f64>,
    /// Whether every learned parameter is friction error the configuration
    /// allows (see [`CALIBRATION_DOMAIN_SIGMAS`]).
    within: bool,
    /// The open window: `Σ y`, `Σ φ`, samples, and its length.
    window_y: f64,
    window_phi: Vector3<f64>,
    window_samples: u32,
    window_len: u32,
}

fn unpack(m: &[f64; 6]) -> Matrix3<f64> {
    Matrix3::new(m[0], m[1], m[2], m[1], m[3], m[4], m[2], m[4], m[5])
}

fn pack(m: &Matrix3<f64>) -> [f64; 6] {
    [
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 1)],
        m[(1, 2)],
        m[(2, 2)],
    ]
}

impl Calibration {
    /// Prior information `1 / (ε θ_nom)²` per parameter.
    fn prior(cfg: &DetectorConfig, p: &WheelParams) -> Vector3<f64> {
        let spread = |nominal: f64| (cfg.friction_allowance * nominal).max(1e-15);
        Vector3::new(spread(p.viscous), spread(p.coulomb), spread(p.stribeck))
            .map(|s| 1.0 / (s * s))
    }

    fn new(cfg: &DetectorConfig, p: &WheelParams, dt: f64) -> Self {
        let prior = Self::prior(cfg, p);
        Self {
            info: [0.0; 6],
            moment: Vector3::zeros(),
            cov: [
                1.0 / prior[0],
                0.0,
                0.0,
                1.0 / prior[1],
                0.0,
                1.0 / prior[2],
            ],
            theta: Vector3::zeros(),
            within: true,
            window_y: 0.0,
            window_phi: Vector3::zeros(),
            window_samples: 0,
            window_len: libm::round(CALIBRATION_WINDOW_S / dt).max(1.0) as u32,
        }
    }

    /// Drops the open window (a sample that does not qualify, a gap).
    fn discard_window(&mut self) {
        self.window_y = 0.0;
        self.window_phi = Vector3::zeros();
        self.window_samples = 0;
    }

    /// Adds one qualifying sample: `y` the friction excess over the sample
    /// (N m s, `−e`), `phi` the parameter directions over it. Its own frame:
    /// the window's solve is off the per-sample path.
    #[inline(never)]
    fn learn(
        &mut self,
        cfg: &DetectorConfig,
        p: &WheelParams,
        y: f64,
        phi: &Vector3<f64>,
        floor: f64,
        dt: f64,
    ) {
        self.window_y += y;
        self.window_phi += phi;
        self.window_samples += 1;
        if self.window_samples < self.window_len {
            return;
        }
        let lambda = 1.0 - f64::from(self.window_len) * dt / cfg.calibration_memory;
        let w = 1.0 / (floor * floor);
        let phi = self.window_phi;
        let info = unpack(&self.info) * lambda + phi * phi.transpose() * w;
        self.info = pack(&info);
        self.moment = self.moment * lambda + phi * (self.window_y * w);
        self.discard_window();
        let total = info + Matrix3::from_diagonal(&Self::prior(cfg, p));
        if let Some(cov) = total
            .try_inverse()
            .filter(|c| c.iter().all(|v| v.is_finite()))
        {
            let cov = (cov + cov.transpose()) * 0.5;
            self.theta = cov * self.moment;
            self.cov = pack(&cov);
            let nominal = [p.viscous, p.coulomb, p.stribeck];
            self.within = (0..3).all(|i| {
                libm::fabs(self.theta[i])
                    <= cfg.friction_allowance * nominal[i]
                        + CALIBRATION_DOMAIN_SIGMAS * libm::sqrt(math::positive_part(cov[(i, i)]))
            });
        }
    }

    /// The learned friction excess over a sample with directions `phi`,
    /// N m s, and its variance.
    fn correction(&self, phi: &Vector3<f64>) -> (f64, f64) {
        let c = &self.cov;
        let (a, b, d) = (phi[0], phi[1], phi[2]);
        if d == 0.0 {
            // beyond the Stribeck cut-off: the same sums without their
            // zero terms (adding a zero product leaves a sum as it is, but
            // for the sign of an exact zero), a third fewer operations on
            // the common path
            let var = c[0] * a * a + c[3] * b * b + 2.0 * (c[1] * a * b);
            return (
                a * self.theta[0] + b * self.theta[1],
                math::positive_part(var),
            );
        }
        let var = c[0] * a * a
            + c[3] * b * b
            + c[5] * d * d
            + 2.0 * (c[1] * a * b + c[2] * a * d + c[4] * b * d);
        (phi.dot(&self.theta), math::positive_part(var))
    }
}

/// The range of cause `c`'s fitted size (the residual per unit of its
/// signature, [`WheelDetector`]'s basis) that is a parameter in the
/// cause's domain (the cause table): the residual is `(k − 1) u` for a
/// motor-constant ratio `k` in `[0, 1.5]`, `−Δb W` and `−Δc s(W)` for
/// friction that stays non-negative whatever the stated friction error
/// `ε` of the nominal friction, and the bias itself. A motor fit under a
/// steady command can thus not stand for a bias or friction fault that
/// would need the delivered torque reversed, and a friction fit not for
/// friction below zero.
pub fn cause_domain(c: Cause, p: &WheelParams, eps: f64) -> (f64, f64) {
    let info = c.info();
    match c {
        Cause::MotorConstant => (info.min - 1.0, info.max - 1.0),
        Cause::Viscous => (f64::NEG_INFINITY, (1.0 + eps) * p.viscous - info.min),
        Cause::Coulomb => (f64::NEG_INFINITY, (1.0 + eps) * p.coulomb - info.min),
        Cause::Bias => (info.min, info.max),
    }
}

/// The detector of one wheel.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelDetector {
    /// Noise floor `σ_D`, N m s.
    floor: f64,
    /// `1 / σ_D` (a multiplication per sample instead of a division).
    inv_floor: f64,
    /// Threshold `h`, noise floors.
    threshold: f64,
    speed_noise: f64,
    /// `1 / W_eps` of the smooth sign the residual uses (sharpened:
    /// [`Self::sign_width`]), s/rad.
    inv_sign_width: f64,
    /// Twice the speed below which the wheel counts as near rest (the
    /// bound on a sample's `W₀ + W₁`), rad/s.
    rest_span: f64,
    /// Speed beyond which the calibration learns, `CALIBRATION_REST` rest
    /// widths, rad/s.
    rest_away: f64,
    /// Half the threshold in N m s, `h σ_D / 2`: the calibration learns
    /// while both CUSUM sides stay below it.
    quiet_level: f64,
    /// `0.5 / rest_width`: the near-rest sign of a sample's mean speed.
    half_inv_rest_width: f64,
    /// The static friction with its error, `(1 + ε)(c + d)`, N m: what
    /// friction may hold a wheel at rest with.
    static_hold: f64,
    up: f64,
    down: f64,
    statistic: f64,
    above: u32,
    flagged: bool,
    held: bool,
    /// Samples since the fault last showed.
    quiet: u32,
    hold_after: u32,
    fits: [CauseFit; CAUSE_COUNT],
    /// The causes ruled out since the fault last showed.
    ruled_out: CauseSet,
    /// The reported `[κ, β]`'s exponentially weighted moments, in single
    /// precision ([`Self::estimate`]): the weight, the means of `u` and
    /// `y`, the centred `Σ w (u − ū)²` and `Σ w (u − ū)(y − ȳ)`.
    moments: [f32; 5],
    /// The forgetting factor of those moments.
    estimate_forgetting: f32,
    prev: Option<(f64, f64)>,
    /// The friction calibration.
    calibration: Calibration,
}

impl WheelDetector {
    /// A detector for wheel `p`, the spacecraft's smooth-sign width
    /// `sign_eps` (rad/s), the sample time and the sensor noise.
    pub fn new(
        cfg: &DetectorConfig,
        p: &WheelParams,
        sign_eps: f64,
        dt: f64,
        speed_noise: f64,
        gyro_noise: f64,
    ) -> Result<Self> {
        cfg.validate()?;
        let floor = Self::noise_floor(p, speed_noise, gyro_noise);
        ensure(
            floor.is_finite() && floor > 0.0,
            "sensors.wheel_speed_noise",
            0,
            "must give a positive noise floor",
        )?;
        let rest_width = sign_eps + 3.0 * speed_noise * core::f64::consts::FRAC_1_SQRT_2;
        let sign_width = Self::sign_width(sign_eps, speed_noise);
        let threshold = cfg.threshold(dt);
        Ok(Self {
            floor,
            inv_floor: 1.0 / floor,
            threshold,
            speed_noise,
            inv_sign_width: 1.0 / sign_width,
            rest_span: 2.0 * rest_width,
            rest_away: CALIBRATION_REST * rest_width,
            quiet_level: 0.5 * threshold * floor,
            half_inv_rest_width: 0.5 / rest_width,
            static_hold: (1.0 + cfg.friction_allowance) * (p.coulomb + p.stribeck),
            up: 0.0,
            down: 0.0,
            statistic: 0.0,
            above: 0,
            flagged: false,
            held: false,
            quiet: 0,
            hold_after: libm::ceil(HOLD_AFTER_S / dt) as u32,
            fits: [CauseFit::default(); CAUSE_COUNT],
            ruled_out: CauseSet::default(),
            moments: [0.0; 5],
            estimate_forgetting: cfg.forgetting_factor as f32,
            prev: None,
            calibration: Calibration::new(cfg, p, dt),
        })
    }

    /// The smooth-sign width the residual evaluates the friction with:
    /// the mid-sample speed carries noise of σ_W/√2, which blurs
    /// `tanh(W / W_eps)` to about `tanh(W / √(W_eps² + π σ²/2))` on average
    /// (the logistic-probit approximation), so the sign is sharpened to
    /// `√(W_eps² − π σ²/2)` to undo it (at least `W_eps / 10`).
    pub fn sign_width(sign_eps: f64, speed_noise: f64) -> f64 {
        let s2 = 0.5 * speed_noise * speed_noise;
        let w2 = sign_eps * sign_eps - 0.5 * core::f64::consts::PI * s2;
        libm::sqrt(math::max(w2, 0.01 * sign_eps * sign_eps))
    }

    /// The noise floor `√2 Js √(σ_W² + σ_ω²)` of the integrated residual, N m s.
    pub fn noise_floor(p: &WheelParams, speed_noise: f64, gyro_noise: f64) -> f64 {
        core::f64::consts::SQRT_2
            * p.inertia
            * libm::sqrt(speed_noise * speed_noise + gyro_noise * gyro_noise)
    }

    /// Whether the wheel is flagged (active or held).
    pub fn flagged(&self) -> bool {
        self.flagged
    }
    /// Whether the flagged wheel is held (its fault has not shown for
    /// [`HOLD_AFTER_S`] and it is not yet proven healthy).
    pub fn held(&self) -> bool {
        self.held
    }
    /// Last test statistic `T`, noise floors.
    pub fn statistic(&self) -> f64 {
        self.statistic
    }
    /// The threshold `h`, noise floors.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }
    /// The noise floor, N m s.
    pub fn floor(&self) -> f64 {
        self.floor
    }
    /// Causes plausible for the current episode of wheel `p` and not yet
    /// ruled out.
    pub fn unresolved(&self, cfg: &DetectorConfig, p: &WheelParams) -> CauseSet {
        self.unresolved_of(self.plausible(cfg, p))
    }

    fn unresolved_of(&self, p: CauseSet) -> CauseSet {
        CauseSet(p.0 & !self.ruled_out.0)
    }

    /// The reported `[κ, β]`: exponentially weighted least squares of the
    /// measured net torque plus nominal friction `y` on `[u, 1]` (`u` the
    /// command), pulled toward `[1, 0]` by a small prior `p` added to the
    /// information matrix and to `Σ u y` (stabilized forgetting). From the
    /// centred moments (weight `W`, means `ū`, `ȳ`, `S_uu`, `S_uy`) the
    /// normal equations' solution is, exactly,
    ///
    /// ```text
    /// D = (W + p)(S_uu + p) + p W ū²
    /// κ = ((W + p)(S_uy + p) + p W ū ȳ) / D
    /// β = W (ȳ (S_uu + p) − ū (S_uy + p)) / D
    /// ```
    ///
    /// It is a report, read by plots and nothing else, so it is kept in
    /// single precision: on a processor whose FPU is single precision (the
    /// Cortex-M4F) it costs hardware operations instead of software `f64`
    /// ones (about 6,000 instructions a triad step). The centred moments
    /// keep `f32`'s seven digits where the raw sums `Σ u²`, `Σ u` of the
    /// information form would cancel.
    pub fn estimate(&self) -> Vector2<f64> {
        const PRIOR: f32 = 1e-6;
        let [w, mu, my, suu, suy] = self.moments;
        let (wp, uu, uy, pw) = (w + PRIOR, suu + PRIOR, suy + PRIOR, PRIOR * w);
        let d = wp * uu + pw * mu * mu;
        let kappa = (wp * uy + pw * mu * my) / d;
        let beta = w * (my * uu - mu * uy) / d;
        Vector2::new(f64::from(kappa), f64::from(beta))
    }

    /// Forgets the previous sample (after a missing measurement).
    pub fn break_sequence(&mut self) {
        self.prev = None;
        self.end_fit_run();
        self.calibration.discard_window();
    }

    /// `seconds` passed without a residual (a missing or rejected sample, a
    /// gap, the sample after one): the evidence is discounted by the drift
    /// over that time, as if the samples had been nominal, so a gap neither
    /// keeps old evidence fresh nor removes the relief later samples give.
    pub fn idle(&mut self, cfg: &DetectorConfig, seconds: f64) {
        let nu = cfg.drift * self.floor * math::positive_part(seconds);
        self.up = math::positive_part(self.up - nu);
        self.down = math::positive_part(self.down - nu);
        self.statistic = math::max(self.up, self.down) * self.inv_floor;
    }

    /// The calibration's estimate of the friction-model error `[δb, δc,
    /// δd]` (N m s/rad, N m, N m) and its standard deviations.
    pub fn calibration(&self) -> ([f64; 3], [f64; 3]) {
        let c = &self.calibration;
        let sd = |i: usize| libm::sqrt(math::positive_part(c.cov[[0, 3, 5][i]]));
        ([c.theta[0], c.theta[1], c.theta[2]], [sd(0), sd(1), sd(2)])
    }

    fn plausible(&self, cfg: &DetectorConfig, p: &WheelParams) -> CauseSet {
        // what each cause explains, zero for one whose fit, even shrunk
        // toward no fault, needs a parameter outside the cause's domain
        let explained: [f64; CAUSE_COUNT] = core::array::from_fn(|k| {
            let f = &self.fits[k];
            let (lo, hi) = cause_domain(Cause::ALL[k], p, cfg.friction_allowance);
            let theta = f.theta_surely(self.floor);
            if theta < lo || theta > hi {
                0.0
            } else {
                f.explained()
            }
        });
        let best = explained.iter().copied().fold(0.0, f64::max);
        let mut set = CauseSet::default();
        if best <= 0.0 {
            return set;
        }
        for (k, &x) in explained.iter().enumerate() {
            if x >= cfg.plausible_ratio * best {
                set.0 |= 1 << k;
            }
        }
        set
    }

    /// One sample of wheel `i`: measured speed, projection `aᵀω` of the
    /// measured body rate, and the command held over the last `dt`.
    /// `focus`: the causes a diagnosis has narrowed the episode to (empty:
    /// none); while the wheel is quiet only those of them step 1 still
    /// finds plausible must be ruled out to clear (all plausible ones if
    /// none of them is).
    ///
    /// A frame of its own: inlined into the MEMMAE step, this frame sat
    /// under the cause bank's and the step's stack on the Cortex-M4F grew
    /// by 2.9 KB.
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    pub fn update<const N: usize>(
        &mut self,
        cfg: &DetectorConfig,
        sc: &Spacecraft<N>,
        i: usize,
        speed: f64,
        axis_rate: f64,
        cmd_prev: f64,
        dt: f64,
        focus: CauseSet,
    ) -> Result<Transition> {
        let Some(prev) = self.advance(cfg, speed, axis_rate, dt) else {
            return Ok(Transition::None);
        };
        let s = self.residual(cfg, sc, i, prev, speed, axis_rate, cmd_prev, dt);
        self.apply(cfg, &sc.wheels()[i], &s, dt, focus)
    }

    /// Takes the sample's speed and axis rate as the next one's previous:
    /// the previous sample's, or `None` (and the evidence discounted over
    /// `dt`) after a break in the sequence.
    #[inline(always)]
    pub(crate) fn advance(
        &mut self,
        cfg: &DetectorConfig,
        speed: f64,
        axis_rate: f64,
        dt: f64,
    ) -> Option<(f64, f64)> {
        let prev = self.prev.replace((speed, axis_rate));
        if prev.is_none() {
            self.idle(cfg, dt);
        }
        prev
    }

    /// The sample's residual and allowance against the nominal wheel, from
    /// the data alone: the same for every detector of the wheel that shares
    /// this one's configuration, whatever its threshold or state (a sweep
    /// of false-alarm rates computes it once).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn residual<const N: usize>(
        &self,
        cfg: &DetectorConfig,
        sc: &Spacecraft<N>,
        i: usize,
        (speed0, rate0): (f64, f64),
        speed: f64,
        axis_rate: f64,
        cmd_prev: f64,
        dt: f64,
    ) -> Residual {
        let law = sc.law(i).with_inv_sign_eps(self.inv_sign_width);
        let p = law.params();
        let mid = 0.5 * (speed + speed0);
        let (tau_f, sign, stribeck) = law.friction_terms(p.viscous, p.coulomb, mid);
        let u = law.motor_torque(&WheelHealth::nominal(p), cmd_prev, speed0);
        let e = p.inertia * ((speed - speed0) + (axis_rate - rate0)) + (tau_f - u) * dt;
        let allowance = self.allowance(cfg, speed0, speed, tau_f, sign) * dt;
        Residual {
            speed0,
            speed,
            mid,
            tau_f,
            sign,
            stribeck,
            u,
            e,
            allowance,
        }
    }

    /// The test on the sample's [`Residual`] (wheel `p`): the CUSUM, the
    /// flag and, while flagged, the cause fits and the clearing.
    #[inline(always)]
    pub(crate) fn apply(
        &mut self,
        cfg: &DetectorConfig,
        p: &WheelParams,
        s: &Residual,
        dt: f64,
        focus: CauseSet,
    ) -> Result<Transition> {
        let Residual {
            speed0,
            speed,
            mid,
            tau_f,
            sign,
            stribeck,
            u,
            e,
            allowance,
        } = *s;
        let nu = cfg.drift * self.floor * dt;
        let (mut rise, mut fall) = (e - allowance, -e - allowance);
        let mut calibrated = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        if cfg.calibrates() {
            let terms = (tau_f, sign, stribeck);
            calibrated = self.calibrated(cfg, p, (speed0, speed, mid), e, terms, allowance, dt);
            (rise, fall) = (math::max(rise, calibrated.0), math::max(fall, calibrated.1));
        }
        // the residual and allowance the cause fits and their ruling-out
        // tests use (only while flagged: not evaluated on a nominal step):
        // the calibrated ones where the calibration holds and is the
        // tighter bound (it is frozen while the wheel is flagged, so a
        // fault does not leak into it)
        let ruling = move || {
            let (r, f) = calibrated;
            if r.is_finite() && -(r + f) < 2.0 * allowance {
                (0.5 * (r - f), -0.5 * (r + f))
            } else {
                (e, allowance)
            }
        };
        self.up = math::positive_part(self.up + rise - nu);
        self.down = math::positive_part(self.down + fall - nu);
        self.statistic = math::max(self.up, self.down) * self.inv_floor;
        if cfg.report_estimate {
            self.update_estimate(u, e, dt);
        }

        let evidence = self.statistic > self.threshold;
        if !self.flagged {
            self.above = if evidence { self.above + 1 } else { 0 };
            if self.above >= cfg.confirm_samples {
                self.flagged = true;
                self.held = false;
                self.quiet = 0;
                self.fits = [CauseFit::default(); CAUSE_COUNT];
                self.ruled_out = CauseSet::default();
                let (e, allowance) = ruling();
                let slack = self.fit_slack((speed0, speed), sign, allowance, dt);
                self.fit(mid, u, e, dt, sign, slack);
                self.cap();
                return Ok(Transition::Flagged);
            }
            return Ok(Transition::None);
        }
        let (e, allowance) = ruling();
        if evidence {
            let slack = self.fit_slack((speed0, speed), sign, allowance, dt);
            self.fit(mid, u, e, dt, sign, slack);
            self.cap();
            self.quiet = 0;
            for f in &mut self.fits {
                f.up = 0.0;
                f.down = 0.0;
                f.shortfall = 0.0;
            }
            self.ruled_out = CauseSet::default();
            if self.held {
                self.held = false;
                return Ok(Transition::Resumed);
            }
            return Ok(Transition::None);
        }
        self.quiet = self.quiet.saturating_add(1);
        // the first quiet sample is fitted too: an evidence sample is
        // evidence partly by its last noise, which the next sample's
        // residual carries with the opposite sign; fitting it closes the
        // telescope instead of leaving the fit inflated by that noise
        if self.quiet == 1 {
            let slack = self.fit_slack((speed0, speed), sign, allowance, dt);
            self.fit(mid, u, e, dt, sign, slack);
        } else if self.quiet == 2 {
            self.end_fit_run();
        }
        let plausible = self.plausible(cfg, p);
        let focused = CauseSet(plausible.0 & focus.0);
        let plausible = if focused.is_empty() {
            plausible
        } else {
            focused
        };
        let bound = (self.threshold + cfg.clear_margin) * self.floor;
        let basis = Self::basis(mid, u, dt, sign);
        // near rest no sample rules a cause out: friction may hold the wheel
        // whatever the cause (a Coulomb fault is a larger static hold, not
        // the torque `Δc s(W)` of a noisy speed's sign)
        let resting = self.near_rest(speed0, speed, sign);
        for (k, f) in self.fits.iter_mut().enumerate() {
            if resting || !plausible.contains_index(k) || self.ruled_out.contains_index(k) {
                // a skipped sample ends the shortfall's run (its residual
                // sum telescopes only over consecutive samples)
                f.shortfall = 0.0;
                continue;
            }
            let predicted = f.theta_low(self.floor) * basis[k];
            f.up = math::positive_part(f.up + predicted - 2.0 * allowance - nu);
            f.down = math::positive_part(f.down - predicted - 2.0 * allowance - nu);
            let mut out = math::max(f.up, f.down) >= bound;
            // the residual test's fault: the smallest the data allow
            // whatever the friction-model error (which may have inflated the
            // fit), so with that error within its allowance now the
            // shortfall has no positive drift while the fault lasts
            let surely = if cfg.rule_out_on_residual {
                f.theta_surely(self.floor) * basis[k]
            } else {
                0.0
            };
            if surely == 0.0 {
                f.shortfall = 0.0;
            } else {
                let s = libm::copysign(1.0, surely);
                // (a zero of either sign starts the run afresh)
                let run = if s * f.shortfall > 0.0 {
                    libm::fabs(f.shortfall)
                } else {
                    0.0
                };
                let step = libm::fabs(surely) - s * e - allowance - nu;
                let g = math::positive_part(run + step);
                f.shortfall = s * g;
                out |= g >= bound;
            }
            if out {
                self.ruled_out.0 |= 1 << k;
            }
        }
        let unresolved = self.unresolved_of(plausible);
        if unresolved.is_empty() && !plausible.is_empty() {
            self.flagged = false;
            self.held = false;
            self.above = 0;
            self.up = 0.0;
            self.down = 0.0;
            return Ok(Transition::Cleared(plausible));
        }
        if !self.held && self.quiet >= self.hold_after {
            self.held = true;
            return Ok(Transition::Held(unresolved));
        }
        Ok(Transition::None)
    }

    /// The calibrated increments of the CUSUM, `(e + δτ̂ dt) − m_cal` and
    /// `−(e + δτ̂ dt) − m_cal`, with `m_cal = calibrated_allowance |τ_f| +`
    /// [`CALIBRATION_SIGMAS`] standard deviations of the calibration (and
    /// the nominal allowance's near-rest and torque terms). Either bound on
    /// the healthy residual is a valid one, so the CUSUM takes the larger
    /// increment of the nominal and the calibrated test on each sample:
    /// one test, one threshold. The calibrated one counts only while the
    /// learned correction is within the friction error the configuration
    /// allows (else `-inf`, the nominal increment stands). Then the
    /// calibration learns from the sample if it looks healthy.
    #[allow(clippy::too_many_arguments)]
    fn calibrated(
        &mut self,
        cfg: &DetectorConfig,
        p: &WheelParams,
        (speed0, speed1, mid): (f64, f64, f64),
        e: f64,
        (tau_f, sign, stribeck): (f64, f64, f64),
        allowance: f64,
        dt: f64,
    ) -> (f64, f64) {
        // (beyond the Stribeck cut-off the excess is exactly zero: no division)
        let shape = if p.stribeck > 0.0 && stribeck != 0.0 {
            stribeck / p.stribeck
        } else {
            0.0
        };
        let phi = Vector3::new(mid, sign, sign * shape) * dt;
        let (correction, var) = self.calibration.correction(&phi);
        let stated = cfg.friction_allowance * libm::fabs(tau_f) * dt;
        // the calibrated increment beats the nominal one on one side only
        // where k σ < |correction| + (ε − ε_cal) |τ_f|: else no square root
        let gain =
            libm::fabs(correction) + stated - cfg.calibrated_allowance * libm::fabs(tau_f) * dt;
        let k2 = CALIBRATION_SIGMAS * CALIBRATION_SIGMAS;
        let out = if self.calibration.within
            && libm::fabs(correction) <= stated
            && gain > 0.0
            && k2 * var < gain * gain
        {
            let m = allowance - stated
                + cfg.calibrated_allowance * libm::fabs(tau_f) * dt
                + CALIBRATION_SIGMAS * libm::sqrt(var);
            let e_cal = e + correction;
            (e_cal - m, -e_cal - m)
        } else {
            (f64::NEG_INFINITY, f64::NEG_INFINITY)
        };
        let away = self.rest_away;
        let quiet = !self.flagged && math::max(self.up, self.down) < self.quiet_level;
        if quiet && libm::fabs(speed0) > away && libm::fabs(speed1) > away && speed0 * speed1 > 0.0
        {
            self.calibration.learn(cfg, p, -e, &phi, self.floor, dt);
        } else {
            self.calibration.discard_window();
        }
        out
    }

    /// The next fitted sample shares no noise with the last one.
    fn end_fit_run(&mut self) {
        for f in &mut self.fits {
            f.last_phi = 0.0;
        }
    }

    /// While flagged the statistic is kept at the threshold, so that it
    /// falls below it within a few samples of the fault going away.
    fn cap(&mut self) {
        let cap = self.threshold * self.floor;
        self.up = math::min(self.up, cap);
        self.down = math::min(self.down, cap);
    }

    /// Each cause's fault signature per unit parameter over one sample,
    /// N m s (in `Cause::ALL` order: `K`, `b`, `c`, bias); `sign` is the
    /// residual's smooth sign of the mid-sample speed (already evaluated).
    fn basis(mid: f64, u: f64, dt: f64, sign: f64) -> [f64; CAUSE_COUNT] {
        [u * dt, mid * dt, sign * dt, dt]
    }

    /// One evidence sample of the cause fits: residual `e` (calibrated
    /// where the calibration holds) and the most the friction-model error
    /// can add to it, `m` (both N m s).
    fn fit(&mut self, mid: f64, u: f64, e: f64, dt: f64, sign: f64, m: f64) {
        let basis = Self::basis(mid, u, dt, sign);
        let l = FIT_FORGETTING;
        for (f, phi) in self.fits.iter_mut().zip(basis) {
            // the last sample's end noise had weight `l φ₀` (`φ₀ = 0` if it
            // was not fitted) and now `l φ₀ − φ`; the new end noise `φ`:
            // var' = l² (var − φ₀²/2) + ((l φ₀ − φ)² + φ²)/2
            f.var = l * l * f.var + phi * (phi - l * f.last_phi);
            f.last_phi = phi;
            f.phi2 = l * f.phi2 + phi * phi;
            f.phi_e = l * f.phi_e + phi * e;
            f.phi_m = l * f.phi_m + libm::fabs(phi) * m;
        }
    }

    /// The allowed friction-model error over the sample, N m: `ε |τ_f|`,
    /// and near zero speed the smooth sign's uncertainty: a bias of
    /// [`SIGN_BIAS`] and a spread of [`SIGN_SPREAD`] `(1 − s²)` of `c + d`,
    /// and the whole of `c + d` on a sample whose speed clearly changes sign.
    fn allowance(
        &self,
        cfg: &DetectorConfig,
        speed0: f64,
        speed1: f64,
        tau_f: f64,
        sign: f64,
    ) -> f64 {
        let eps_f = cfg.friction_allowance;
        let mut m = eps_f * libm::fabs(tau_f) + cfg.torque_allowance;
        if self.near_rest(speed0, speed1, sign) {
            let wide = libm::tanh((speed0 + speed1) * self.half_inv_rest_width);
            let near_rest = SIGN_BIAS + SIGN_SPREAD * (1.0 - wide * wide);
            m += self.static_hold * near_rest;
        }
        let clear = 3.0 * self.speed_noise;
        if speed0 * speed1 < 0.0 && libm::fabs(speed0) > clear && libm::fabs(speed1) > clear {
            m += self.static_hold;
        }
        m
    }

    /// Whether the sample is near zero speed, where the smooth sign is
    /// uncertain and friction may hold the wheel.
    fn near_rest(&self, speed0: f64, speed1: f64, sign: f64) -> bool {
        sign * sign < 1.0 - 1e-9 || libm::fabs(speed0 + speed1) < self.rest_span
    }

    /// The most the friction-model error can add to a sample's residual,
    /// N m s: the allowance (the calibrated one with the calibrated
    /// residual), and near rest also the whole static hold
    /// `(1 + ε)(c + d)` (a wheel that friction holds has a residual of the
    /// command's size whatever its cause, which is no evidence of the
    /// cause's size).
    fn fit_slack(&self, (speed0, speed1): (f64, f64), sign: f64, allowance: f64, dt: f64) -> f64 {
        if self.near_rest(speed0, speed1, sign) {
            allowance + self.static_hold * dt
        } else {
            allowance
        }
    }

    /// Adds a sample to the reported `[κ, β]`'s moments: command `u`, N m,
    /// and the residual `e` over `dt`, N m s (so `y = e / dt + u`).
    fn update_estimate(&mut self, u: f64, e: f64, dt: f64) {
        let l = self.estimate_forgetting;
        let u = u as f32;
        let y = e as f32 / dt as f32 + u;
        if !y.is_finite() {
            // beyond f32's range (a sample time below 1e-38 s): the sample
            // is left out rather than the moments lost
            return;
        }
        let [w, mu, my, suu, suy] = self.moments;
        // West's weighted mean and co-moment updates, with forgetting
        let w = l * w + 1.0;
        let (du, dy) = (u - mu, y - my);
        let r = 1.0 / w;
        let (mu, my) = (mu + du * r, my + dy * r);
        self.moments = [w, mu, my, l * suu + du * (u - mu), l * suy + du * (y - my)];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_bound_dominates_the_sum_it_bounds() {
        // the per-sample probability 2 Σ_j Q(h + κ j), summed directly
        for &(h, kappa) in &[(4.0, 0.01), (6.0, 0.05), (7.5, 0.002)] {
            let mut sum = 0.0;
            for j in 1..200_000 {
                sum += 2.0 * gaussian_tail(h + kappa * j as f64);
            }
            let bound = false_alarm_bound(h, kappa);
            assert!(bound >= sum, "{h} {kappa}: {bound} < {sum}");
            // and tight: the integral exceeds the sum by about Q(h) per side
            assert!(
                bound <= sum + 2.0 * gaussian_tail(h) + 1e-300,
                "{h} {kappa}"
            );
        }
    }

    #[test]
    fn threshold_solves_the_bound() {
        let cfg = DetectorConfig::default();
        let h = cfg.threshold(0.1);
        let p = cfg.sample_probability(0.1);
        assert!((p - 1e-4 * 0.1 / 3600.0).abs() < 1e-20);
        assert!((false_alarm_bound(h, 0.01) - p).abs() < 1e-6 * p);
        // a higher rate gives a lower threshold
        let loose = DetectorConfig {
            false_alarm_rate: 1.0,
            ..cfg
        };
        assert!(loose.threshold(0.1) < h);
        assert!(h > 5.0 && h < 8.0, "{h}");
    }

    #[test]
    fn bad_values_name_their_key() {
        let bad = [
            DetectorConfig {
                false_alarm_rate: 0.0,
                ..Default::default()
            },
            DetectorConfig {
                friction_allowance: -0.1,
                ..Default::default()
            },
            DetectorConfig {
                drift: f64::NAN,
                ..Default::default()
            },
        ];
        let keys = ["false_alarm_rate", "friction_allowance", "drift"];
        for (c, key) in bad.iter().zip(keys) {
            let msg = format!("{}", c.validate().unwrap_err());
            assert!(msg.contains(key), "{msg}");
        }
    }

    /// RW1 of the reference spacecraft and a healthy run of it with its
    /// friction `scale` times the model's: noise-free speeds from a fine
    /// integration, a command varying its speed by about ±40 rad/s.
    fn healthy_run(scale: f64, seconds: f64) -> (Spacecraft<3>, Vec<(f64, f64)>) {
        let sc = Spacecraft::reference();
        let model = sc.wheels()[0];
        let mut plant = model;
        plant.viscous *= scale;
        plant.coulomb *= scale;
        plant.stribeck *= scale;
        let (dt, sub) = (0.1, 100);
        let mut w = 150.0;
        let mut out = vec![];
        for k in 0..(seconds / dt) as usize {
            let u = 0.02 * libm::sin(0.05 * k as f64 * dt) + 0.002;
            out.push((w, u));
            for _ in 0..sub {
                let tau = u - crate::models::wheel::friction_torque(
                    &plant,
                    plant.viscous,
                    plant.coulomb,
                    w,
                    sc.sign_eps(),
                );
                w += tau / plant.inertia * (dt / sub as f64);
            }
        }
        (sc, out)
    }

    #[test]
    fn the_calibration_learns_the_friction_error_of_a_healthy_wheel() {
        // the model's friction is 1/0.65 of the plant's: the calibration's
        // correction at the wheel's speed must approach the true error
        // (-0.35 of the model's friction) to 1 % of the friction (the data
        // are noise-free; the detector assumes the default sensors' noise)
        let cfg = DetectorConfig::default();
        let (sc, run) = healthy_run(0.65, 600.0);
        let p = sc.wheels()[0];
        let mut det = WheelDetector::new(&cfg, &p, 0.05, 0.1, 0.05, 1e-5).unwrap();
        let mut prev_u = 0.0;
        for &(w, u) in &run {
            let tr = det
                .update(&cfg, &sc, 0, w, 0.0, prev_u, 0.1, CauseSet::default())
                .unwrap();
            assert_eq!(tr, Transition::None, "a healthy wheel");
            prev_u = u;
        }
        let ([db, dc, _], [sb, sc_, _]) = det.calibration();
        let w = run.last().unwrap().0;
        let width = WheelDetector::sign_width(0.05, 0.05);
        let (f, s, _) = crate::models::wheel::friction_terms(&p, p.viscous, p.coulomb, w, width);
        let learned = db * w + dc * s;
        let truth = -0.35 * f;
        assert!(
            (learned - truth).abs() < 0.01 * f.abs(),
            "learned {learned:e} vs {truth:e} N m at {w:.1} rad/s"
        );
        assert!(sb > 0.0 && sc_ > 0.0);
        // off: nothing is learned
        let off = DetectorConfig {
            calibration_memory: 0.0,
            ..cfg
        };
        let mut det = WheelDetector::new(&off, &p, 0.05, 0.1, 0.05, 1e-5).unwrap();
        for &(w, u) in &run[..1000] {
            det.update(&off, &sc, 0, w, 0.0, u, 0.1, CauseSet::default())
                .unwrap();
        }
        assert_eq!(det.calibration().0, [0.0; 3]);
    }

    #[test]
    fn a_small_fault_learned_as_friction_error_is_not_read_against_once_it_ends() {
        // the wheel turns at -8 rad/s (the calibration pins the Coulomb
        // level), then at -3 rad/s with an extra viscous friction of
        // 3.3e-4 N m s/rad (1e-3 N m: within the nominal test's ±50 %
        // allowance, so never flagged), then healthy at +3 rad/s. Learned
        // as friction error, the fault is a Stribeck excess outside the
        // stated ±50 %, so the calibrated test stands aside and the healthy
        // wheel at +3 rad/s is not flagged against it (without that rule
        // it was, at 110.8 s). Noise-free data.
        let cfg = DetectorConfig::default();
        let sc = Spacecraft::reference();
        let p = sc.wheels()[0];
        let eps = sc.sign_eps();
        let (dt, sub) = (0.1, 100);
        let target = |t: f64| match t {
            t if t < 40.0 => -8.0,
            t if t < 50.0 => -8.0 + 0.5 * (t - 40.0),
            t if t < 90.0 => -3.0,
            t if t < 100.0 => -3.0 + 0.6 * (t - 90.0),
            _ => 3.0,
        } + 0.3 * libm::sin(0.3 * t);
        let fault = |t: f64| (50.0..90.0).contains(&t);
        let mut det = WheelDetector::new(&cfg, &p, 0.05, 0.1, 0.05, 1e-5).unwrap();
        let (mut w, mut prev_u) = (-8.0, 0.0);
        let (mut outside_after, mut learned) = (0, 0.0);
        for k in 0..1600 {
            let t = k as f64 * dt;
            let tr = det
                .update(&cfg, &sc, 0, w, 0.0, prev_u, dt, CauseSet::default())
                .unwrap();
            assert_eq!(tr, Transition::None, "{t:.1} s: {tr:?}");
            if t > 110.0 && !det.calibration.within {
                outside_after += 1;
            }
            if (t - 100.0).abs() < 1e-9 {
                learned = det.calibration().0[2];
            }
            // a command that tracks the target speed, friction compensated
            let u = crate::models::wheel::friction_torque(&p, p.viscous, p.coulomb, w, eps)
                + p.inertia * 0.5 * (target(t + dt) - w);
            for _ in 0..sub {
                let extra = if fault(t) { 3.3e-4 * w } else { 0.0 };
                let tau = u
                    - crate::models::wheel::friction_torque(&p, p.viscous, p.coulomb, w, eps)
                    - extra;
                w += tau / p.inertia * (dt / sub as f64);
            }
            prev_u = u;
        }
        // what the calibration learned from the fault: a Stribeck excess
        // beyond the stated error, which keeps the calibrated test aside
        assert!(
            learned > 2.0 * cfg.friction_allowance * p.stribeck,
            "learned δd {learned:e} N m"
        );
        assert!(outside_after > 50, "{outside_after} samples outside");
    }

    #[test]
    fn a_fit_outside_its_cause_domain_explains_nothing() {
        let cfg = DetectorConfig::default();
        let sc = Spacecraft::reference();
        let p = sc.wheels()[0];
        // the domains by hand: K / K_nom in [0, 1.5]; friction non-negative
        // however the true friction is off by the stated ±50 %
        assert_eq!(cause_domain(Cause::MotorConstant, &p, 0.5), (-1.0, 0.5));
        assert_eq!(
            cause_domain(Cause::Viscous, &p, 0.5),
            (f64::NEG_INFINITY, 1.5 * p.viscous)
        );
        assert_eq!(
            cause_domain(Cause::Coulomb, &p, 0.5),
            (f64::NEG_INFINITY, 1.5 * p.coulomb)
        );
        assert_eq!(
            cause_domain(Cause::Bias, &p, 0.5),
            (f64::NEG_INFINITY, f64::INFINITY)
        );
        // a 0.02 N m bias at a steady speed and command: the K fit
        // explains it exactly as well and needs K / K_nom - 1 = bias / u
        let (dt, bias, w) = (0.1, 0.02, 100.0);
        for (u, k_plausible) in [(0.013, false), (-0.013, false), (-0.04, true), (0.05, true)] {
            let mut det = WheelDetector::new(&cfg, &p, sc.sign_eps(), dt, 0.05, 1e-5).unwrap();
            for _ in 0..50 {
                det.fit(w, u, bias * dt, dt, 1.0, 0.0);
            }
            let set = det.plausible(&cfg, &p);
            assert!(set.contains_index(Cause::Bias.index()), "u {u}");
            assert_eq!(
                set.contains_index(Cause::MotorConstant.index()),
                k_plausible,
                "u {u}: K needs {}",
                bias / u
            );
            // Coulomb at positive speed: a fall of friction by 0.02 N m,
            // below zero for this wheel
            assert!(bias > 1.5 * p.coulomb);
            assert!(!set.contains_index(Cause::Coulomb.index()), "u {u}");
        }
        // the same data where the friction-model error could have added
        // 0.02 N m to every residual: no size is sure, K stays plausible
        let mut det = WheelDetector::new(&cfg, &p, sc.sign_eps(), dt, 0.05, 1e-5).unwrap();
        for _ in 0..50 {
            det.fit(w, 0.013, bias * dt, dt, 1.0, 0.02 * dt);
        }
        assert!(det
            .plausible(&cfg, &p)
            .contains_index(Cause::MotorConstant.index()));
    }

    #[test]
    fn the_reported_estimate_is_the_weighted_least_squares_line() {
        // against the information form of the same fit in f64 (the normal
        // equations with the prior added)
        let cfg = DetectorConfig::default();
        let p = WheelParams::reference(Vector3::x());
        let mut det = WheelDetector::new(&cfg, &p, 0.05, 0.1, 0.05, 1e-5).unwrap();
        let l = cfg.forgetting_factor;
        let (kappa, beta, dt) = (0.8, -2e-3, 0.1);
        let mut sums = [0.0f64; 5];
        let prior = 1e-6;
        for k in 0..300 {
            // excited, then a command that barely varies (the prior's regime)
            let u = if k < 200 {
                0.02 * (0.37 * k as f64).sin() + 0.01
            } else {
                0.15 + 1e-5 * (0.37 * k as f64).sin()
            };
            let y = kappa * u + beta + 1e-4 * (1.9 * k as f64).cos();
            det.update_estimate(u, (y - u) * dt, dt);
            for (s, v) in sums.iter_mut().zip([u * u, u, 1.0, u * y, y]) {
                *s = l * *s + v;
            }
            let [a, b, c, m0, m1] = sums;
            let (a, c, m0) = (a + prior, c + prior, m0 + prior);
            let d = a * c - b * b;
            let (k_ref, b_ref) = ((c * m0 - b * m1) / d, (a * m1 - b * m0) / d);
            let est = det.estimate();
            assert!(
                (est[0] - k_ref).abs() < 2e-5 * k_ref.abs(),
                "kappa at {k}: {est} {k_ref}"
            );
            assert!(
                (est[1] - b_ref).abs() < 2e-6 * (1.0 + b_ref.abs()),
                "beta at {k}: {est} {b_ref}"
            );
            if k == 199 {
                assert!((est[0] - kappa).abs() < 0.02, "{est}");
                assert!((est[1] - beta).abs() < 1e-3, "{est}");
            }
        }
        // a constant command does not tell κ from β: κ stays 1, β takes
        // the whole offset
        let mut det = WheelDetector::new(&cfg, &p, 0.05, 0.1, 0.05, 1e-5).unwrap();
        for _ in 0..100 {
            det.update_estimate(0.03, (0.8 * 0.03 - 0.03) * dt, dt);
        }
        let est = det.estimate();
        // a sample beyond f32's range is left out
        det.update_estimate(0.03, 1e-3, 1e-300);
        assert_eq!(det.estimate(), est);
        assert!((est[0] - 1.0).abs() < 1e-3, "{est}");
        assert!((est[1] - (0.8 * 0.03 - 0.03)).abs() < 2e-5, "{est}");
    }
}
