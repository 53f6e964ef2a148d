//! The EMMAE baseline (the paper's reference \[32\], the method docs: EMMAE).
//!
//! One bank runs all the time over `N + 1` hypotheses: no fault, and for each
//! wheel `i` "wheel `i` delivers an unknown torque `δ_i`", with `δ_i` an
//! augmented random-walk state entering through column `i` of the input
//! matrix while the commands enter through the input matrix with column `i`
//! zeroed (eqs. 13-14, 17). The *full-diagnostic* variant runs `N × 4 + 1`
//! filters, one per (wheel, cause) pair plus no fault.
//!
//! Decision: the most probable hypothesis, when its probability reaches
//! `detection_probability`, names the faulty wheel (and, for the full
//! variant, the cause). By construction a single-fault hypothesis set names
//! at most one wheel, which is the method's limitation with simultaneous
//! faults; nothing here hides or patches it.

use nalgebra::{SVector, Vector3};

use super::bank::{Bank, BankConfig};
use super::memmae::{measurement_noise, observation, validate_sensors};
use super::model::{assert_obs, assert_sizes, Hypothesis};
use super::report::{
    typed_inputs, CauseSet, Decision, Diagnoser, Diagnosis, EventKind, Report, WheelState,
    BANK_SIZE, MAX_WHEELS,
};
use super::screen::{Screen, ScreenConfig, ScreenCounts};
use crate::error::{ensure, Error, Result};
use crate::models::{Cause, Spacecraft, WheelHealth, CAUSE_COUNT};

/// EMMAE tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmmaeConfig {
    /// The filters.
    pub bank: BankConfig,
    /// Probability at which the most probable hypothesis is declared.
    pub detection_probability: f64,
    /// Gyro noise σ, rad/s.
    pub gyro_noise: f64,
    /// Tachometer noise σ, rad/s.
    pub wheel_speed_noise: f64,
    /// Nominal sample time, s.
    pub dt: f64,
    /// Screening of the measurements (range, jump, stuck, gaps).
    pub screen: ScreenConfig,
}

impl Default for EmmaeConfig {
    fn default() -> Self {
        Self {
            bank: BankConfig::default(),
            detection_probability: 0.9,
            gyro_noise: 1e-5,
            wheel_speed_noise: 0.05,
            dt: 0.1,
            screen: ScreenConfig::default(),
        }
    }
}

/// EMMAE for `N` wheels with `H` hypotheses (`N + 1`, or `4 N + 1` for the
/// full-diagnostic variant).
#[derive(Debug, Clone)]
pub struct Emmae<const N: usize, const SS: usize, const OS: usize, const H: usize> {
    sc: Spacecraft<N>,
    cfg: EmmaeConfig,
    /// Measurement noise variances, `diag R`.
    r: SVector<f64, OS>,
    hypotheses: [Hypothesis; H],
    bank: Option<Bank<SS, OS, H>>,
    base: [WheelHealth; N],
    screen: Screen<OS>,
    last_t: Option<f64>,
    last_cmd: SVector<f64, N>,
    skipped: u64,
    declared: Option<usize>,
    report: Report,
}

impl<const N: usize, const SS: usize, const OS: usize, const H: usize> Emmae<N, SS, OS, H> {
    /// The estimator; `H` decides the variant (`N + 1` or `4 N + 1`).
    pub fn new(sc: Spacecraft<N>, cfg: EmmaeConfig) -> Result<Self> {
        assert_sizes::<N, SS>();
        assert_obs::<N, OS>();
        const { assert!(N <= MAX_WHEELS, "at most MAX_WHEELS wheels") }
        let hypotheses: [Hypothesis; H] = if H == N + 1 {
            core::array::from_fn(|k| {
                if k == 0 {
                    Hypothesis::NoFault
                } else {
                    Hypothesis::DeliveredTorque { wheel: k - 1 }
                }
            })
        } else if H == CAUSE_COUNT * N + 1 {
            core::array::from_fn(|k| {
                if k == 0 {
                    Hypothesis::NoFault
                } else {
                    Hypothesis::Cause {
                        wheel: (k - 1) / CAUSE_COUNT,
                        cause: Cause::ALL[(k - 1) % CAUSE_COUNT],
                    }
                }
            })
        } else {
            return Err(Error::InvalidParameter {
                name: "hypotheses",
                wheel: 0,
                reason: "EMMAE runs N + 1 (standard) or 4 N + 1 (full diagnostic) filters",
            });
        };
        cfg.bank.validate(H)?;
        ensure(
            cfg.detection_probability.is_finite()
                && cfg.detection_probability > 0.0
                && cfg.detection_probability < 1.0,
            "detection_probability",
            0,
            "must be in (0, 1)",
        )?;
        validate_sensors(cfg.gyro_noise, cfg.wheel_speed_noise, cfg.dt)?;
        let base = core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
        let screen = Screen::new(
            &sc,
            cfg.screen,
            cfg.dt,
            cfg.gyro_noise,
            cfg.wheel_speed_noise,
        )?;
        Ok(Self {
            screen,
            r: measurement_noise(cfg.gyro_noise, cfg.wheel_speed_noise),
            sc,
            cfg,
            hypotheses,
            bank: None,
            base,
            last_t: None,
            last_cmd: SVector::zeros(),
            skipped: 0,
            declared: None,
            report: Report::new(N),
        })
    }

    /// The hypotheses, in probability order of the outputs.
    pub fn hypotheses(&self) -> &[Hypothesis; H] {
        &self.hypotheses
    }
    /// The bank (after the first sample).
    pub fn bank(&self) -> Option<&Bank<SS, OS, H>> {
        self.bank.as_ref()
    }
    /// Samples skipped because a measurement was missing or rejected.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }
    /// What the measurement screen has rejected so far.
    pub fn screen_counts(&self) -> ScreenCounts {
        self.screen.counts()
    }

    /// The last report.
    pub fn report(&self) -> &Report {
        &self.report
    }

    /// One sample (same arguments as [`super::Memmae::step`]).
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
        self.report.begin(t);
        match (&mut self.bank, self.last_t) {
            // after a gap: nothing is integrated across it
            (Some(bank), Some(_)) if screened.restart => bank.restart_at(&z, &self.r),
            (Some(bank), Some(prev)) => {
                bank.step(
                    &self.sc,
                    &self.base,
                    &self.last_cmd,
                    t - prev,
                    valid.then_some(&z),
                    &self.r,
                )?;
                self.report.ekf_steps = H as u32;
            }
            _ => {
                if valid {
                    self.bank = Some(Bank::new(
                        &self.sc,
                        &self.cfg.bank,
                        self.hypotheses,
                        &z,
                        &self.r,
                        self.cfg.dt,
                    ));
                }
            }
        }
        if !valid {
            self.skipped += 1;
        }
        self.last_t = Some(t);
        self.last_cmd = *wheel_cmds;
        self.report.skipped = !valid;
        self.report.rejected = screened.rejected;
        self.report.restarted = screened.restart;
        match self.bank.as_ref() {
            Some(bank) => {
                let declared = report_bank(
                    &self.sc,
                    &self.hypotheses,
                    self.cfg.detection_probability,
                    bank,
                    &mut self.report,
                );
                self.report.set_fused(bank.fused_state().iter().copied());
                self.report.finish();
                self.push_events(declared);
            }
            None => {
                let mut p = [0.0; H];
                p[0] = 1.0;
                self.report.set_hypothesis_probabilities(&p);
                self.report.set_fused(z.iter().copied());
                self.report.finish();
            }
        }
        Ok(&self.report)
    }

    /// Events when the declared wheel changes: the old one is cleared, the
    /// new one flagged, and (full variant) its cause decided.
    fn push_events(&mut self, declared: Option<(usize, Option<Cause>)>) {
        let now = declared.map(|d| d.0);
        if now == self.declared {
            return;
        }
        if let Some(prev) = self.declared {
            self.report.wheels_mut()[prev].cleared_now = true;
            self.report
                .push_event(prev, EventKind::Cleared(CauseSet::default()));
        }
        if let Some((w, cause)) = declared {
            self.report.wheels_mut()[w].flagged_now = true;
            self.report.push_event(w, EventKind::Flagged);
            if let (Some(c), Some(d)) = (cause, self.report.wheels()[w].diagnosis) {
                self.report.wheels_mut()[w].decided_now = true;
                let decision = Decision::Causes(CauseSet::single(c));
                self.report.push_decision(
                    w,
                    EventKind::Diagnosed(decision),
                    d.probability,
                    d.estimate,
                    d.estimate_std,
                );
            }
        }
        self.declared = now;
    }
}

impl<const N: usize, const SS: usize, const OS: usize, const H: usize> Diagnoser
    for Emmae<N, SS, OS, H>
{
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
    fn screen_counts(&self) -> ScreenCounts {
        self.screen.counts()
    }
    fn skipped(&self) -> u64 {
        self.skipped
    }
    fn hypotheses(&self) -> &[Hypothesis] {
        &self.hypotheses
    }
}

/// Per-wheel view of the bank: the probability of the hypotheses that
/// blame each wheel, its most probable filter's estimate, and the
/// declaration. Returns the declared wheel and cause.
fn report_bank<const N: usize, const SS: usize, const OS: usize, const H: usize>(
    sc: &Spacecraft<N>,
    hypotheses: &[Hypothesis; H],
    detection_probability: f64,
    bank: &Bank<SS, OS, H>,
    report: &mut Report,
) -> Option<(usize, Option<Cause>)> {
    let p = bank.probabilities();
    report.set_hypothesis_probabilities(&p);
    let (best, p_best) = bank.best();
    let hyp = hypotheses[best];
    let declared = p_best >= detection_probability;
    let flagged_wheel = if declared { hyp.wheel() } else { None };
    let cause = match (declared, hyp) {
        (true, Hypothesis::Cause { cause, .. }) => Some(cause),
        _ => None,
    };
    for (i, rep) in report.wheels_mut().iter_mut().enumerate() {
        let mut probabilities = [f64::NAN; BANK_SIZE];
        let mut sum = 0.0;
        let mut top: Option<usize> = None;
        for (k, h) in hypotheses.iter().enumerate() {
            if h.wheel() != Some(i) {
                continue;
            }
            sum += p[k];
            if let Hypothesis::Cause { cause, .. } = h {
                probabilities[1 + cause.index()] = p[k];
            }
            if top.is_none_or(|j| p[k] > p[j]) {
                top = Some(k);
            }
        }
        rep.statistic = sum;
        rep.threshold = detection_probability;
        probabilities[0] = 1.0 - sum;
        let is_declared = flagged_wheel == Some(i);
        rep.state = if is_declared {
            WheelState::Flagged
        } else {
            WheelState::Healthy
        };
        let k = if hyp.wheel() == Some(i) {
            Some(best)
        } else {
            top
        };
        let (estimate, estimate_std) = k.map_or((f64::NAN, f64::NAN), |k| {
            let h = hypotheses[k];
            let scale = h.physical_parameter(sc, 1.0).abs();
            (
                h.physical_parameter(sc, bank.parameter(k)),
                bank.parameter_std(k) * scale,
            )
        });
        let decided = if is_declared { cause } else { None };
        rep.diagnosis = Some(Diagnosis {
            probabilities,
            best: decided,
            plausible: decided.map_or(CauseSet::default(), CauseSet::single),
            probability: if is_declared { p_best } else { sum },
            estimate,
            estimate_std,
            decision: decided.map_or(Decision::Pending, |c| Decision::Causes(CauseSet::single(c))),
        });
    }
    flagged_wheel.map(|w| (w, cause))
}
