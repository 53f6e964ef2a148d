//! MEMMAE: step 1 (RLS detection per wheel) + step 2 (EKF cause bank for
//! each flagged wheel only), paper §3 and the method docs: Steps 1 and 2.
//!
//! One [`Memmae::step`] per sample takes the time, the measured body rate and
//! wheel speeds, and the wheel torque commands issued at that time (held over
//! the next sample, the telemetry-format docs). A NaN in a measurement means "missing": that
//! sample's updates are skipped and counted; the prediction still runs. A
//! measurement the plant cannot produce (infinite, out of range, a jump, a
//! stuck sensor) is rejected by the screen (`super::screen`) and then
//! treated as missing; after a gap the estimators restart from the data.
//!
//! A cause bank (no-fault, `K`, `b`, `c`, bias) is created when a wheel is
//! flagged, keeps running while it is held, and is dropped when it clears:
//! only flagged wheels cost EKF steps.
//! In a bank, the other flagged wheels are modelled with their own bank's
//! most probable cause and parameter from the previous sample, so banks of
//! simultaneously faulty wheels do not blame each other's torque.
//!
//! Decision of a bank: the cause probabilities are first weighed by each
//! cause's size prior (`exp(−½ (Δθ / s)²)` of the parameter change its
//! filter needs, an Occam factor) and renormalized. The plausible causes
//! are those whose probability is at least `ambiguity_ratio` times the
//! largest cause probability, or `separated_ratio` times it for a cause the
//! excitation seen since the flag separates from the best one; the bank
//! decides that set (for example `c|bias`) once the set's total probability
//! reaches `decision_probability`, and decides "no fault" once the no-fault
//! hypothesis alone reaches it. While the data cannot separate two causes
//! (no zero crossing for `c` vs bias, nearly constant speed for `b`), both
//! stay in the set. When step 1 clears the wheel a `final` event repeats
//! the episode's last confident cause ("no fault" only if it decided none).

use nalgebra::{SVector, Vector3};

use super::bank::{Bank, BankConfig};
use super::detector::{DetectorConfig, Transition, WheelDetector};
use super::model::{assert_obs, assert_sizes, Hypothesis};
use super::real;
use super::report::{
    typed_inputs, CauseSet, Decision, Diagnoser, Diagnosis, EventKind, Report, WheelState,
    BANK_SIZE, MAX_WHEELS,
};
use super::screen::{Screen, ScreenConfig, ScreenCounts};
use crate::error::{ensure, Error, Result};
use crate::math;
use crate::models::{Cause, Spacecraft, WheelHealth, CAUSE_COUNT};

/// MEMMAE tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemmaeConfig {
    /// Step 1.
    pub detector: DetectorConfig,
    /// Step 2 filters.
    pub bank: BankConfig,
    /// Causes with probability at least this fraction of the best one stay plausible.
    pub ambiguity_ratio: f64,
    /// The same fraction for a cause the episode's data separate from the
    /// best one (command range, zero crossing, speed range; see
    /// `Excitation::separable`).
    pub separated_ratio: f64,
    /// Probability at which a bank decides.
    pub decision_probability: f64,
    /// Memory of the episode evidence the decision weighs, s: each filter's
    /// measurement log-likelihoods since the flag, older ones discounted by
    /// `exp(-age / evidence_memory)`.
    pub evidence_memory: f64,
    /// Plausible size of each cause's parameter change (in `Cause::ALL`
    /// order: `K` ratio, `b` N m s/rad, `c` N m, bias N m): a cause's
    /// probability is weighed by `exp(−½ (Δθ / s)²)` of the change its
    /// filter needs, so a cause that needs an implausible size loses to one
    /// that does not (an Occam factor; see `diagnose`).
    pub size_prior: [f64; CAUSE_COUNT],
    /// Gyro noise σ, rad/s (measurement noise of the filters and detector).
    pub gyro_noise: f64,
    /// Tachometer noise σ, rad/s.
    pub wheel_speed_noise: f64,
    /// Nominal sample time, s (used for the first sample's noise model).
    pub dt: f64,
    /// Screening of the measurements (range, jump, stuck, gaps).
    pub screen: ScreenConfig,
    /// Step 1 only: flags, holds and clears exactly as the full method
    /// with `clear_on_decision` off, but no cause bank is started (no
    /// diagnosis, no EKF cost). The campaign's ROC sweep uses it; so can a
    /// processor that only detects.
    pub detect_only: bool,
    /// A held wheel clears once step 1 has ruled out the causes the
    /// standing diagnosis names (those of them step 1 still finds
    /// plausible), not every cause step 1 finds plausible. Couples step 1's
    /// flags to step 2, so `detect_only` no longer gives the same flags.
    pub clear_on_decision: bool,
}

impl Default for MemmaeConfig {
    fn default() -> Self {
        Self {
            detector: DetectorConfig::default(),
            bank: BankConfig::default(),
            ambiguity_ratio: 0.01,
            separated_ratio: 0.5,
            decision_probability: 0.9,
            evidence_memory: EVIDENCE_MEMORY_S,
            size_prior: SIZE_PRIOR,
            gyro_noise: 1e-5,
            wheel_speed_noise: 0.05,
            dt: 0.1,
            screen: ScreenConfig::default(),
            detect_only: false,
            clear_on_decision: true,
        }
    }
}

impl MemmaeConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<()> {
        self.detector.validate()?;
        self.bank.validate(BANK_SIZE)?;
        ensure(
            self.ambiguity_ratio.is_finite()
                && self.ambiguity_ratio > 0.0
                && self.ambiguity_ratio <= 1.0,
            "ambiguity_ratio",
            0,
            "must be in (0, 1]",
        )?;
        ensure(
            self.separated_ratio.is_finite()
                && self.separated_ratio > 0.0
                && self.separated_ratio <= 1.0,
            "separated_ratio",
            0,
            "must be in (0, 1]",
        )?;
        ensure(
            self.decision_probability.is_finite()
                && self.decision_probability > 0.5
                && self.decision_probability < 1.0,
            "decision_probability",
            0,
            "must be in (0.5, 1)",
        )?;
        ensure(
            self.evidence_memory.is_finite() && self.evidence_memory > 0.0,
            "evidence_memory",
            0,
            "must be a positive time, s",
        )?;
        for (k, s) in self.size_prior.iter().enumerate() {
            ensure(
                s.is_finite() && *s > 0.0,
                SIZE_PRIOR_KEYS[k],
                0,
                "must be positive",
            )?;
        }
        self.screen.validate()?;
        validate_sensors(self.gyro_noise, self.wheel_speed_noise, self.dt)
    }
}

/// Default [`MemmaeConfig::size_prior`]: a dead motor is a `K`-ratio change
/// of 1; the campaign's largest faults are a viscous rise of 8e-4 N m s/rad,
/// a Coulomb rise of 0.04 N m and a 0.05 N m bias.
pub const SIZE_PRIOR: [f64; CAUSE_COUNT] = [1.0, 1e-3, 0.05, 0.05];

/// The excitation a flagged wheel has seen since its flag: the range of
/// the delivered command, the range and mean magnitude of the speed.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Excitation {
    u_min: f64,
    u_max: f64,
    w_min: f64,
    w_max: f64,
    w_abs: f64,
    count: f64,
}

impl Default for Excitation {
    fn default() -> Self {
        Self {
            u_min: f64::INFINITY,
            u_max: f64::NEG_INFINITY,
            w_min: f64::INFINITY,
            w_max: f64::NEG_INFINITY,
            w_abs: 0.0,
            count: 0.0,
        }
    }
}

impl Excitation {
    fn add(&mut self, u: f64, w: f64) {
        self.u_min = math::min(self.u_min, u);
        self.u_max = math::max(self.u_max, u);
        self.w_min = math::min(self.w_min, w);
        self.w_max = math::max(self.w_max, w);
        self.w_abs += libm::fabs(w);
        self.count += 1.0;
    }

    /// Which cause pairs (in `Cause::ALL` order) the data separate, by the
    /// criteria of the campaign's scoring measured on the data: `K` from
    /// bias when the command's range exceeds 10 % of the torque limit, `c`
    /// from bias when the speed clearly changes sign, `b` from `c` and bias
    /// when the speed's range exceeds 20 % of its mean magnitude (and six
    /// tachometer sigmas); `K` from `c` as from bias, `K` from `b` when
    /// either the command or the speed varies.
    fn separable(&self, torque_limit: f64, speed_noise: f64) -> [[bool; CAUSE_COUNT]; CAUSE_COUNT] {
        if self.count < 1.0 {
            return [[false; CAUSE_COUNT]; CAUSE_COUNT];
        }
        let k_bias = self.u_max - self.u_min > 0.1 * torque_limit;
        let clear = 3.0 * speed_noise;
        let c_bias = self.w_min < -clear && self.w_max > clear;
        let range = self.w_max - self.w_min;
        let b_other = range > math::max(0.2 * self.w_abs / self.count, 2.0 * clear);
        let (k, b, c, bias) = (0, 1, 2, 3);
        let mut m = [[false; CAUSE_COUNT]; CAUSE_COUNT];
        let mut set = |x: usize, y: usize, v: bool| {
            m[x][y] = v;
            m[y][x] = v;
        };
        set(k, bias, k_bias);
        set(k, c, k_bias);
        set(k, b, k_bias || b_other);
        set(c, bias, c_bias);
        set(b, c, b_other);
        set(b, bias, b_other);
        m
    }
}

/// Noise floors above the threshold at which a flagged wheel's fault
/// *clearly* shows, for the size the episode ends with: while flagged the
/// statistic is capped at the threshold, so the first nominal samples after
/// a fault still read about `h ± 1` floors (and their estimate already moves
/// toward the healthy wheel); three floors above it is a fault torque, not
/// noise, on all but one sample in a thousand.
pub const SHOWS_CLEARLY: f64 = 3.0;

/// How long a cause decision must hold to replace a standing one that it
/// neither narrows nor widens (it is adopted on a sample showing the
/// fault), s.
pub const CHANGE_CONFIRM_S: f64 = 1.0;

/// Probabilities from log-weights, normalized by the largest (not by a
/// part of them, such as the evidence alone), so the best weighs 1 and the
/// sum cannot underflow even when every log-weight is far below zero (every
/// cause needing an implausible size). The exponentials are in the filters'
/// scalar: a weight needs no more digits than the likelihoods it weighs.
fn normalized_weights<const H: usize>(lp: &[f64; H]) -> [f64; H] {
    let max = lp.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut p = [0.0; H];
    let mut sum = 0.0;
    for k in 0..H {
        p[k] = real::wide(real::exp(real::real(lp[k] - max)));
        sum += p[k];
    }
    for v in &mut p {
        *v /= sum;
    }
    p
}

/// `√3` (what `libm::sqrt(3.0)` returns, correctly rounded).
const SQRT_3: f64 = 1.732_050_807_568_877_2;

/// Default [`MemmaeConfig::evidence_memory`], s.
pub const EVIDENCE_MEMORY_S: f64 = 30.0;

/// Memory of the command and speed averages behind a size's model error, s.
const EXCITATION_MEMORY_S: f64 = 2.0;

/// Option keys of [`MemmaeConfig::size_prior`], in `Cause::ALL` order.
pub const SIZE_PRIOR_KEYS: [&str; CAUSE_COUNT] = [
    "size_prior_K",
    "size_prior_b",
    "size_prior_c",
    "size_prior_bias",
];

/// Checks the sensor noise and sample time shared by MEMMAE and EMMAE.
pub(crate) fn validate_sensors(gyro_noise: f64, wheel_speed_noise: f64, dt: f64) -> Result<()> {
    let pos = |v: f64, hi: f64| v.is_finite() && v > 0.0 && v <= hi;
    ensure(
        pos(gyro_noise, 1.0),
        "sensors.gyro_noise",
        0,
        "must be positive for the estimators (their noise model), at most 1 rad/s",
    )?;
    ensure(
        pos(wheel_speed_noise, 100.0),
        "sensors.wheel_speed_noise",
        0,
        "must be positive for the estimators (their noise model), at most 100 rad/s",
    )?;
    ensure(pos(dt, 100.0), "sensors.dt", 0, "must be in (0, 100] s")
}

/// The diagonal of the measurement noise covariance `R = diag(σ_ω², σ_W²)`
/// (the measurements' noises are independent: a small processor keeps the
/// diagonal, not the `OS x OS` matrix).
pub(crate) fn measurement_noise<const OS: usize>(gyro: f64, wheel: f64) -> SVector<f64, OS> {
    SVector::from_fn(|r, _| if r < 3 { gyro * gyro } else { wheel * wheel })
}

/// Checks the arguments of a `step` and stacks the observation.
pub(crate) fn observation<const N: usize, const OS: usize>(
    last_t: Option<f64>,
    t: f64,
    gyro: &Vector3<f64>,
    wheel_speed: &SVector<f64, N>,
    cmd: &SVector<f64, N>,
) -> Result<(SVector<f64, OS>, bool)> {
    if !t.is_finite() {
        return Err(Error::NonFinite { what: "t" });
    }
    if let Some(prev) = last_t {
        if t <= prev {
            return Err(Error::NonIncreasingTime {
                previous: prev,
                current: t,
            });
        }
    }
    if cmd.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what: "wheel_cmds" });
    }
    let z = SVector::<f64, OS>::from_fn(|i, _| if i < 3 { gyro[i] } else { wheel_speed[i - 3] });
    let valid = z.iter().all(|v| v.is_finite());
    Ok((z, valid))
}

/// A time step longer than this many sample times has a missing row.
pub(crate) const MISSING_ROW: f64 = 1.5;

/// MEMMAE for `N` wheels, state size `SS = N + 4`, observation size `OS = N + 3`.
#[derive(Debug, Clone)]
pub struct Memmae<const N: usize, const SS: usize, const OS: usize> {
    sc: Spacecraft<N>,
    cfg: MemmaeConfig,
    /// Measurement noise variances, `diag R`.
    r: SVector<f64, OS>,
    detectors: [WheelDetector; N],
    /// One cause bank per wheel, restarted in place when the wheel is
    /// flagged (`running`); a dormant bank is never stepped or read.
    banks: [Bank<SS, OS, BANK_SIZE>; N],
    running: [bool; N],
    decisions: [Decision; N],
    /// Per wheel, the episode's last confident cause decision with its
    /// probability, estimate and standard deviation.
    finals: [Option<(Decision, f64, f64, f64)>; N],
    /// Per wheel, the excitation seen since its flag.
    episode: [Excitation; N],
    /// Per wheel, a cause decision that would replace the standing one and
    /// the samples it has held for (see `decide_and_fuse`).
    challenger: [Option<(Decision, u32)>; N],
    /// Per wheel and hypothesis, the episode's log-evidence: the sum of
    /// the filter's measurement log-likelihoods since the flag, discounted
    /// with memory `evidence_memory` (see [`Self::weighed`]).
    evidence: [[f64; BANK_SIZE]; N],
    /// The evidence discount `exp(-dt / evidence_memory)` for the last `dt`
    /// (`[dt, discount]`; an `exp` per step saved at a steady rate).
    discount: [f64; 2],
    screen: Screen<OS>,
    last_t: Option<f64>,
    last_cmd: SVector<f64, N>,
    /// Per wheel, 2 s averages of `|u|` and `|W|` (for [`Self::model_std`]).
    excitation: [[f64; 2]; N],
    /// Their weight per sample, `min(dt / EXCITATION_MEMORY_S, 1)`.
    excitation_rate: f64,
    skipped: u64,
    steps: u64,
    report: Report,
}

impl<const N: usize, const SS: usize, const OS: usize> Memmae<N, SS, OS> {
    /// A MEMMAE estimator for the spacecraft.
    pub fn new(sc: Spacecraft<N>, cfg: MemmaeConfig) -> Result<Self> {
        assert_sizes::<N, SS>();
        assert_obs::<N, OS>();
        const { assert!(N <= MAX_WHEELS, "at most MAX_WHEELS wheels") }
        cfg.validate()?;
        let detectors = try_from_fn(|i| {
            WheelDetector::new(
                &cfg.detector,
                &sc.wheels()[i],
                sc.sign_eps(),
                cfg.dt,
                cfg.wheel_speed_noise,
                cfg.gyro_noise,
            )
        })?;
        let screen = Screen::new(
            &sc,
            cfg.screen,
            cfg.dt,
            cfg.gyro_noise,
            cfg.wheel_speed_noise,
        )?;
        Ok(Self {
            r: measurement_noise(cfg.gyro_noise, cfg.wheel_speed_noise),
            sc,
            cfg,
            detectors,
            screen,
            banks: core::array::from_fn(|_| Bank::dormant()),
            running: [false; N],
            decisions: [Decision::Pending; N],
            finals: [None; N],
            episode: [Excitation::default(); N],
            challenger: [None; N],
            evidence: [[0.0; BANK_SIZE]; N],
            discount: [f64::NAN; 2],
            last_t: None,
            last_cmd: SVector::zeros(),
            excitation: [[0.0; 2]; N],
            excitation_rate: math::min(cfg.dt / EXCITATION_MEMORY_S, 1.0),
            skipped: 0,
            steps: 0,
            report: Report::new(N),
        })
    }

    /// The spacecraft model.
    pub fn spacecraft(&self) -> &Spacecraft<N> {
        &self.sc
    }
    /// The tuning.
    pub fn config(&self) -> &MemmaeConfig {
        &self.cfg
    }
    /// Samples skipped because a measurement was missing or rejected.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// What the measurement screen has rejected so far.
    pub fn screen_counts(&self) -> ScreenCounts {
        self.screen.counts()
    }
    /// Samples processed.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The detector of wheel `i` (0-based).
    pub fn detector(&self, i: usize) -> &WheelDetector {
        &self.detectors[i]
    }
    /// The cause bank of wheel `i`, while it runs.
    pub fn bank(&self, i: usize) -> Option<&Bank<SS, OS, BANK_SIZE>> {
        self.running[i].then_some(&self.banks[i])
    }

    /// The banks that run.
    fn running_banks(&self) -> impl Iterator<Item = &Bank<SS, OS, BANK_SIZE>> + '_ {
        self.banks
            .iter()
            .zip(self.running)
            .filter_map(|(b, on)| on.then_some(b))
    }
    /// The last report.
    pub fn report(&self) -> &Report {
        &self.report
    }

    /// No fault, then one filter per cause of the cause table.
    fn hypotheses(wheel: usize) -> [Hypothesis; BANK_SIZE] {
        core::array::from_fn(|k| {
            if k == 0 {
                Hypothesis::NoFault
            } else {
                Hypothesis::Cause {
                    wheel,
                    cause: Cause::ALL[k - 1],
                }
            }
        })
    }

    /// The health of every wheel as the running banks currently believe.
    fn believed_health(&self) -> [WheelHealth; N] {
        let mut h: [WheelHealth; N] =
            core::array::from_fn(|i| WheelHealth::nominal(&self.sc.wheels()[i]));
        for bank in self.running_banks() {
            let (k, _) = bank.best();
            if let Some((w, hw)) = bank.hypotheses()[k].health(&self.sc, bank.parameter(k)) {
                h[w] = hw;
            }
        }
        h
    }

    /// The hypotheses' probabilities from wheel `wheel`'s episode evidence,
    /// weighed by each cause's size prior and normalized. The bank's own
    /// recursion is left as it is (it drives the fused state and the
    /// restarts); the weight is applied once, to what is reported and
    /// decided, not compounded per sample: with the probability floor and
    /// restarts a filter that needs an implausible parameter could
    /// otherwise catch up with the plausible explanation whenever both fit
    /// the data alike (a dead motor and a bias of minus the command under a
    /// constant command).
    fn weighed(&self, bank: &Bank<SS, OS, BANK_SIZE>, wheel: usize) -> [f64; BANK_SIZE] {
        // the episode's evidence, not the bank's floored recursion: with
        // the floor a hypothesis is never more than ln(1 / floor) behind, so
        // two causes that fit alternate phases of a maneuver (a weak motor
        // and more Coulomb friction while command and speed share a sign)
        // take turns; their evidence summed over the episode tells them apart
        let ev = &self.evidence[wheel];
        // log-weights: the evidence plus the size prior
        let mut lp = *ev;
        for (k, l) in lp.iter_mut().enumerate() {
            if let Hypothesis::Cause { wheel, cause } = bank.hypotheses()[k] {
                let d = (bank.parameter(k) - cause.nominal(&self.sc.wheels()[wheel]))
                    / self.cfg.size_prior[cause.index()];
                *l -= 0.5 * d * d;
            }
        }
        normalized_weights(&lp)
    }

    /// The part of a parameter's uncertainty the filter does not know: the
    /// friction-model error the detector allows (`friction_allowance` of
    /// the nominal friction), taken as uniform and projected on the
    /// parameter through `∂τ/∂θ`, both at the wheel's recent command and
    /// speed magnitudes (2 s averages), in `θ` units; infinite while the
    /// parameter has not moved the torque (`K` with no command).
    fn model_std(&self, hyp: Hypothesis) -> f64 {
        let Hypothesis::Cause { wheel, cause } = hyp else {
            return 0.0;
        };
        let law = self.sc.law(wheel);
        let p = law.params();
        let [u, w] = self.excitation[wheel];
        let (tau_f, _, sign) = law.friction_parts(p.viscous, p.coulomb, w);
        let slope = libm::fabs(cause.torque_derivative(&law, u, w, sign));
        let err = self.cfg.detector.friction_allowance * libm::fabs(tau_f);
        if err == 0.0 {
            0.0
        } else if slope > 0.0 {
            err / slope / SQRT_3
        } else {
            f64::INFINITY
        }
    }

    #[inline(never)]
    fn diagnose(&self, bank: &Bank<SS, OS, BANK_SIZE>, wheel: usize) -> Diagnosis {
        let p = self.weighed(bank, wheel);
        let mut best_cause = 1;
        for k in 2..BANK_SIZE {
            if p[k] > p[best_cause] {
                best_cause = k;
            }
        }
        let separable = match bank.hypotheses()[best_cause] {
            Hypothesis::Cause { wheel, .. } => {
                let w = &self.sc.wheels()[wheel];
                self.episode[wheel]
                    .separable(w.motor_constant * w.max_current, self.cfg.wheel_speed_noise)
            }
            _ => [[false; CAUSE_COUNT]; CAUSE_COUNT],
        };
        let mut plausible = CauseSet::default();
        let mut p_set = 0.0;
        for k in 1..BANK_SIZE {
            // a cause the data separate from the best one stays in the set
            // only with strong evidence of its own
            let ratio = if separable[best_cause - 1][k - 1] {
                self.cfg.separated_ratio.max(self.cfg.ambiguity_ratio)
            } else {
                self.cfg.ambiguity_ratio
            };
            if k == best_cause || p[k] >= ratio * p[best_cause] {
                plausible.0 |= 1 << (k - 1);
                p_set += p[k];
            }
        }
        let none_best = p[0] >= p[best_cause];
        let decision = if p[0] >= self.cfg.decision_probability {
            Decision::NoFault
        } else if !none_best && p_set >= self.cfg.decision_probability {
            Decision::Causes(plausible)
        } else {
            Decision::Pending
        };
        let hyp = bank.hypotheses()[best_cause];
        let scale = hyp.physical_parameter(&self.sc, 1.0);
        Diagnosis {
            probabilities: p,
            best: if none_best {
                None
            } else {
                Some(Cause::ALL[best_cause - 1])
            },
            plausible: if none_best {
                CauseSet::default()
            } else {
                plausible
            },
            probability: if none_best { p[0] } else { p_set },
            estimate: if none_best {
                f64::NAN
            } else {
                hyp.physical_parameter(&self.sc, bank.parameter(best_cause))
            },
            estimate_std: if none_best {
                f64::NAN
            } else {
                let filter = bank.parameter_std(best_cause) * scale.abs();
                let model = self.model_std(hyp) * scale.abs();
                libm::sqrt(filter * filter + model * model)
            },
            decision,
        }
    }

    /// One sample. `wheel_cmds` are the torques issued at `t` (used from the
    /// next sample on). The phases follow the paper's algorithm: predict and
    /// update the running cause banks, test every wheel (step 1), start or
    /// drop banks, decide and fuse (step 2), report.
    pub fn step(
        &mut self,
        t: f64,
        gyro: &Vector3<f64>,
        wheel_speed: &SVector<f64, N>,
        wheel_cmds: &SVector<f64, N>,
    ) -> Result<&Report> {
        let (mut z, _) = observation::<N, OS>(self.last_t, t, gyro, wheel_speed, wheel_cmds)?;
        let screened = self.screen.screen(t, &mut z);
        let valid = screened.valid;
        let gyro = &z.fixed_rows::<3>(0).into_owned();
        let wheel_speed = &z.fixed_rows::<N>(3).into_owned();
        let dt = self.last_t.map(|p| t - p);
        self.report.begin(t);
        // the commands over a missing row are unknown: the detector never
        // integrates its residual across one (the banks, which carry process
        // noise, predict across short gaps and restart after long ones)
        let missing_row = dt.is_some_and(|d| d > MISSING_ROW * self.cfg.dt);
        if screened.restart || missing_row {
            for det in &mut self.detectors {
                det.break_sequence();
            }
        }
        if screened.restart {
            // after a gap: nothing is integrated across it
            for (bank, on) in self.banks.iter_mut().zip(self.running) {
                if on {
                    bank.restart_at(&z, &self.r);
                }
            }
        } else if let Some(dt) = dt {
            self.report.ekf_steps = self.step_banks(dt, valid.then_some(&z))?;
        }
        for i in 0..N {
            let transition = self.test_wheel(i, dt, gyro, wheel_speed, valid)?;
            self.bank_life_cycle(i, transition, &z);
        }
        if valid {
            let a = self.excitation_rate;
            for i in 0..N {
                let (u, w) = (self.last_cmd[i], wheel_speed[i]);
                let e = &mut self.excitation[i];
                e[0] += a * (libm::fabs(u) - e[0]);
                e[1] += a * (libm::fabs(w) - e[1]);
                if self.running[i] {
                    let law = self.sc.law(i);
                    let torque = law.params().motor_constant * law.commanded_current(u);
                    self.episode[i].add(torque, w);
                }
            }
        }
        self.decide_and_fuse(&z);
        self.report.skipped = !valid;
        self.report.rejected = screened.rejected;
        self.report.restarted = screened.restart;
        self.report.finish();
        self.push_events();
        if !valid {
            self.skipped += 1;
        }
        self.last_t = Some(t);
        self.last_cmd = *wheel_cmds;
        self.steps += 1;
        Ok(&self.report)
    }

    /// Step 2 for the banks already running: they predict over the last
    /// sample with the command held, then update with this measurement.
    /// With no wheel flagged (the nominal case) nothing of this runs.
    fn step_banks(&mut self, dt: f64, z: Option<&SVector<f64, OS>>) -> Result<u32> {
        if !self.running.iter().any(|&on| on) {
            return Ok(0);
        }
        let believed = self.believed_health();
        let u = self.last_cmd;
        let mut ekf_steps = 0;
        if self.discount[0] != dt {
            self.discount = [dt, libm::exp(-dt / self.cfg.evidence_memory)];
        }
        let keep = self.discount[1];
        for (i, (bank, &on)) in self.banks.iter_mut().zip(&self.running).enumerate() {
            if !on {
                continue;
            }
            let mut base = believed;
            base[i] = WheelHealth::nominal(&self.sc.wheels()[i]);
            bank.step(&self.sc, &base, &u, dt, z, &self.r)?;
            ekf_steps += BANK_SIZE as u32;
            if z.is_some() {
                for (e, ll) in self.evidence[i].iter_mut().zip(bank.log_likelihoods()) {
                    *e = keep * *e + ll;
                }
            }
        }
        Ok(ekf_steps)
    }

    /// Step 1 for wheel `i`: the RLS update and the test.
    fn test_wheel(
        &mut self,
        i: usize,
        dt: Option<f64>,
        gyro: &Vector3<f64>,
        wheel_speed: &SVector<f64, N>,
        valid: bool,
    ) -> Result<Transition> {
        let det = &mut self.detectors[i];
        let mut transition = Transition::None;
        if valid {
            let axis_rate = self.sc.wheels()[i].axis.dot(gyro);
            let u = self.last_cmd[i];
            let cfg = &self.cfg.detector;
            let focus = match self.decisions[i] {
                Decision::Causes(set) if self.cfg.clear_on_decision => set,
                _ => CauseSet::default(),
            };
            // the first sample only primes the detector's previous sample
            let tr = det.update(
                cfg,
                &self.sc,
                i,
                wheel_speed[i],
                axis_rate,
                u,
                dt.unwrap_or(1.0),
                focus,
            )?;
            if dt.is_some() {
                transition = tr;
            }
        } else {
            det.break_sequence();
            if let Some(dt) = dt {
                det.idle(&self.cfg.detector, dt);
            }
        }
        let rep = &mut self.report.wheels_mut()[i];
        rep.state = match (det.flagged(), det.held()) {
            (false, _) => WheelState::Healthy,
            (true, false) => WheelState::Flagged,
            (true, true) => WheelState::Held,
        };
        rep.statistic = det.statistic();
        rep.threshold = det.threshold();
        let [kappa, beta] = if self.cfg.detector.report_estimate {
            det.estimate().into()
        } else {
            [f64::NAN; 2]
        };
        rep.kappa = kappa;
        rep.beta = beta;
        Ok(transition)
    }

    /// A bank starts when its wheel is flagged, keeps running while the
    /// wheel is held, and is dropped when it clears.
    fn bank_life_cycle(&mut self, i: usize, transition: Transition, z: &SVector<f64, OS>) {
        match transition {
            Transition::Held(set) => {
                self.report.push_event(i, EventKind::Held(set));
            }
            Transition::Resumed => {
                self.report.push_event(i, EventKind::Resumed);
            }
            Transition::Cleared(set) => {
                self.report.push_event(i, EventKind::Cleared(set));
                if let Some((d, p, est, std)) = self.finals[i].take() {
                    self.report
                        .push_decision(i, EventKind::Final(d), p, est, std);
                }
            }
            _ => {}
        }
        let rep = &mut self.report.wheels_mut()[i];
        match transition {
            Transition::Flagged => {
                rep.flagged_now = true;
                if !self.cfg.detect_only {
                    self.banks[i].start(
                        &self.sc,
                        &self.cfg.bank,
                        Self::hypotheses(i),
                        z,
                        &self.r,
                        self.cfg.dt,
                    );
                    self.running[i] = true;
                }
                self.decisions[i] = Decision::Pending;
                self.finals[i] = None;
                self.episode[i] = Excitation::default();
                self.evidence[i] = [0.0; BANK_SIZE];
                self.challenger[i] = None;
            }
            Transition::Cleared(_) => {
                rep.cleared_now = true;
                self.running[i] = false;
                self.decisions[i] = Decision::Pending;
            }
            Transition::None | Transition::Held(_) | Transition::Resumed => {}
        }
    }

    /// Whether wheel `i`'s fault shows in the data now, and whether it
    /// clearly shows: its step-1 statistic at or above the threshold, and
    /// [`SHOWS_CLEARLY`] noise floors above it.
    fn showing(&self, i: usize) -> (bool, bool) {
        let det = &self.detectors[i];
        let (t, h) = (det.statistic(), det.threshold());
        (t >= h, t >= h + SHOWS_CLEARLY)
    }

    /// Each running bank's diagnosis and decision; the fused state (eq. 18)
    /// averaged over the banks, the measurement itself when none runs.
    /// A frame of its own: inlined into the step it cost the Cortex-M4F
    /// about 400 more instructions per flagged step (`make embedded`).
    #[inline(never)]
    fn decide_and_fuse(&mut self, z: &SVector<f64, OS>) {
        let mut fused = SVector::<f64, OS>::zeros();
        let mut n_banks = 0;
        for i in 0..N {
            if !self.running[i] {
                continue;
            }
            let bank = &self.banks[i];
            if !self.report.wheels()[i].flagged_now {
                let d = self.diagnose(bank, i);
                let (showing, clearly) = self.showing(i);
                let rep = &mut self.report.wheels_mut()[i];
                // a cause is decided (or replaced by another) only on data
                // that show the fault: once it stops showing, the cause
                // filters relax toward the nominal wheel and whichever
                // relaxes fastest would otherwise take the episode over.
                // Narrowing the standing set is always allowed: a small
                // fault that shows only now and then keeps separating its
                // causes in between
                // causes the new decision adds to the standing one, and drops
                let (added, dropped) = match (d.decision, self.decisions[i]) {
                    (Decision::Causes(new), Decision::Causes(old)) => {
                        (Some(new.0 & !old.0), old.0 & !new.0)
                    }
                    _ => (None, 0),
                };
                let narrows = added == Some(0);
                let cause_on_quiet =
                    matches!(d.decision, Decision::Causes(_)) && !showing && !narrows;
                // a standing cause is replaced by another (neither a subset
                // nor a superset of it) only when the new one has held for
                // CHANGE_CONFIRM_S and the fault shows: the samples right
                // after a fault ends still read at the threshold (where the
                // statistic is capped) while the filters jump at the change.
                // So is a widening (an honest retreat) unless the fault
                // clearly shows: a widening on those samples, then a
                // narrowing on quiet data, replaced the cause with no hold
                let replaces = added.is_some_and(|a| a != 0) && (dropped != 0 || !clearly);
                let held_for = match self.challenger[i] {
                    Some((c, n)) if c == d.decision => n + 1,
                    _ => 1,
                };
                self.challenger[i] =
                    (replaces && d.decision != self.decisions[i]).then_some((d.decision, held_for));
                let confirmed = !replaces || f64::from(held_for) * self.cfg.dt >= CHANGE_CONFIRM_S;
                if d.decision != Decision::Pending
                    && d.decision != self.decisions[i]
                    && !cause_on_quiet
                    && confirmed
                {
                    rep.decided_now = true;
                    self.decisions[i] = d.decision;
                }
                // the episode's final diagnosis is its last confident cause:
                // a later "no fault" (the fault went away before the wheel
                // could be cleared) does not replace a cause
                let keeps_cause = d.decision == Decision::NoFault
                    && matches!(self.finals[i], Some((Decision::Causes(_), ..)));
                if rep.decided_now && !keeps_cause {
                    let (est, std) = match d.decision {
                        Decision::Causes(_) => (d.estimate, d.estimate_std),
                        _ => (f64::NAN, f64::NAN),
                    };
                    self.finals[i] = Some((d.decision, d.probability, est, std));
                } else if matches!(d.decision, Decision::Causes(_)) && clearly {
                    // the same cause still decided while the fault clearly
                    // shows: the final size is the filter's latest, not the
                    // one it had when it first decided
                    if let Some((fd, fp, fe, fs)) = self.finals[i].as_mut() {
                        if *fd == d.decision {
                            (*fp, *fe, *fs) = (d.probability, d.estimate, d.estimate_std);
                        }
                    }
                }
                rep.diagnosis = Some(d);
            }
            fused += bank.fused_state();
            n_banks += 1;
        }
        if n_banks > 0 {
            // one bank (the common case): dividing by 1 is the identity
            let f = if n_banks == 1 {
                fused
            } else {
                fused / n_banks as f64
            };
            self.report.set_fused(f.iter().copied());
        } else {
            self.report.set_fused(z.iter().copied());
        }
    }

    /// Flag, clear and decision events, wheel by wheel.
    fn push_events(&mut self) {
        for i in 0..N {
            let w = self.report.wheels()[i];
            if w.flagged_now {
                self.report.push_event(i, EventKind::Flagged);
            }
            if let (true, Some(d)) = (w.decided_now, w.diagnosis) {
                let (est, std) = match d.decision {
                    Decision::Causes(_) => (d.estimate, d.estimate_std),
                    _ => (f64::NAN, f64::NAN),
                };
                self.report.push_decision(
                    i,
                    EventKind::Diagnosed(d.decision),
                    d.probability,
                    est,
                    std,
                );
            }
        }
    }
}

impl<const N: usize, const SS: usize, const OS: usize> Diagnoser for Memmae<N, SS, OS> {
    fn wheel_count(&self) -> usize {
        N
    }
    fn step_slices(
        &mut self,
        t: f64,
        gyro: &[f64; 3],
        wheel_speed: &[f64],
        wheel_cmds: &[f64],
    ) -> Result<&Report> {
        let (g, w, c) = typed_inputs::<N>(gyro, wheel_speed, wheel_cmds)?;
        self.step(t, &g, &w, &c)
    }
    fn report(&self) -> &Report {
        &self.report
    }
    fn skipped(&self) -> u64 {
        self.skipped
    }
    fn screen_counts(&self) -> ScreenCounts {
        self.screen.counts()
    }
    fn hypotheses(&self) -> &[Hypothesis] {
        &[]
    }
}

/// `core::array::from_fn` for a fallible constructor, without allocation.
pub(crate) fn try_from_fn<T, const N: usize>(
    mut f: impl FnMut(usize) -> Result<T>,
) -> Result<[T; N]> {
    let mut out: [Option<T>; N] = core::array::from_fn(|_| None);
    for (i, slot) in out.iter_mut().enumerate() {
        *slot = Some(f(i)?);
    }
    Ok(out.map(|v| v.expect("every slot was filled above")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(samples: &[(f64, f64)]) -> Excitation {
        let mut e = Excitation::default();
        for &(u, w) in samples {
            e.add(u, w);
        }
        e
    }

    #[test]
    fn separability_follows_the_excitation_seen() {
        let (k, b, c, bias) = (0, 1, 2, 3);
        // constant command, one-signed constant speed: nothing separates
        let flat = episode(&[(0.05, 100.0), (0.05, 100.1), (0.05, 99.9)]).separable(0.2, 0.05);
        assert!(flat.iter().flatten().all(|v| !v));
        // the command sweeps 0.1 N m (half the limit): K leaves bias and c
        let sweep = episode(&[(-0.05, 100.0), (0.05, 100.0)]).separable(0.2, 0.05);
        assert!(sweep[k][bias] && sweep[bias][k] && sweep[k][c] && sweep[k][b]);
        assert!(!sweep[c][bias] && !sweep[b][c]);
        // a clear zero crossing separates c from bias; its speed range b too
        let cross = episode(&[(0.05, -5.0), (0.05, 5.0)]).separable(0.2, 0.05);
        assert!(cross[c][bias] && cross[b][c] && cross[b][bias] && !cross[k][bias]);
        // noise around zero is no crossing
        let rest = episode(&[(0.0, -0.1), (0.0, 0.1)]).separable(0.2, 0.05);
        assert!(!rest[c][bias] && !rest[b][bias]);
        // nothing seen yet: nothing separated
        assert!(Excitation::default()
            .separable(0.2, 0.05)
            .iter()
            .flatten()
            .all(|v| !v));
    }

    #[test]
    fn weights_stay_finite_when_every_hypothesis_is_implausible() {
        // log-weights all far below zero: normalizing by a part of them
        // (the evidence without the size prior) left exp(-1000) = 0 for
        // every one and 0 / 0 probabilities
        let lp = [-1000.0, -5000.0, -1002.0, -3000.0, -1000.5];
        let naive: f64 = lp.iter().map(|v| libm::exp(*v)).sum();
        assert_eq!(naive, 0.0);
        let p = normalized_weights(&lp);
        assert!(p.iter().all(|v| v.is_finite() && *v >= 0.0), "{p:?}");
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-6);
        // the same ratios as exp of the differences
        let tol = 1e-12_f64.max(8.0 * real::EPSILON);
        assert!((p[2] / p[0] - libm::exp(-2.0)).abs() < tol);
        assert!((p[4] / p[0] - libm::exp(-0.5)).abs() < tol);
        assert_eq!(p[1], 0.0);
    }

    #[test]
    fn a_bad_separated_ratio_names_its_key() {
        let cfg = MemmaeConfig {
            separated_ratio: 0.0,
            ..MemmaeConfig::default()
        };
        assert!(format!("{}", cfg.validate().unwrap_err()).contains("separated_ratio"));
    }
}
