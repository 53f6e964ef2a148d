//! The EMMAE baseline (the paper's reference [32], SPEC §5.5).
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

use nalgebra::{SMatrix, SVector, Vector3};

use super::bank::{Bank, BankConfig};
use super::memmae::{measurement_noise, observation, validate_sensors, CAUSES};
use super::model::{assert_obs, assert_sizes, Hypothesis};
use super::Cause;
use crate::error::{ensure, Error, Result};
use crate::models::{Spacecraft, WheelHealth};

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
}

impl Default for EmmaeConfig {
    fn default() -> Self {
        Self {
            bank: BankConfig::default(),
            detection_probability: 0.9,
            gyro_noise: 1e-5,
            wheel_speed_noise: 0.05,
            dt: 0.1,
        }
    }
}

/// One step's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmmaeOutput<const OS: usize, const H: usize> {
    /// Sample time, s.
    pub t: f64,
    /// Probability of each hypothesis, in [`Emmae::hypotheses`] order.
    pub probabilities: [f64; H],
    /// Index of the most probable hypothesis.
    pub best: usize,
    /// The declared faulty wheel (0-based), if any.
    pub flagged_wheel: Option<usize>,
    /// The declared cause (full-diagnostic variant only).
    pub cause: Option<Cause>,
    /// Augmented parameter of the most probable filter (physical units).
    pub estimate: f64,
    /// Fault mode: bit `i` for the declared wheel.
    pub mode: u32,
    /// Fused state `[ω, W]` (eq. 18).
    pub fused_state: SVector<f64, OS>,
    /// EKF steps done at this sample (`H`).
    pub ekf_steps: u32,
    /// Whether this sample's measurement was missing and skipped.
    pub skipped: bool,
}

/// EMMAE for `N` wheels with `H` hypotheses (`N + 1`, or `4 N + 1` for the
/// full-diagnostic variant).
#[derive(Debug, Clone)]
pub struct Emmae<const N: usize, const SS: usize, const OS: usize, const H: usize> {
    sc: Spacecraft<N>,
    cfg: EmmaeConfig,
    r: SMatrix<f64, OS, OS>,
    hypotheses: [Hypothesis; H],
    bank: Option<Bank<SS, OS, H>>,
    base: [WheelHealth; N],
    last_t: Option<f64>,
    last_cmd: SVector<f64, N>,
    skipped: u64,
}

impl<const N: usize, const SS: usize, const OS: usize, const H: usize> Emmae<N, SS, OS, H> {
    /// The estimator; `H` decides the variant (`N + 1` or `4 N + 1`).
    pub fn new(sc: Spacecraft<N>, cfg: EmmaeConfig) -> Result<Self> {
        assert_sizes::<N, SS>();
        assert_obs::<N, OS>();
        let hypotheses: [Hypothesis; H] = if H == N + 1 {
            core::array::from_fn(|k| {
                if k == 0 {
                    Hypothesis::NoFault
                } else {
                    Hypothesis::DeliveredTorque { wheel: k - 1 }
                }
            })
        } else if H == 4 * N + 1 {
            core::array::from_fn(|k| {
                if k == 0 {
                    Hypothesis::NoFault
                } else {
                    Hypothesis::Cause {
                        wheel: (k - 1) / 4,
                        cause: CAUSES[(k - 1) % 4],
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
        Ok(Self {
            r: measurement_noise(cfg.gyro_noise, cfg.wheel_speed_noise),
            sc,
            cfg,
            hypotheses,
            bank: None,
            base,
            last_t: None,
            last_cmd: SVector::zeros(),
            skipped: 0,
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
    /// Samples skipped because a measurement was missing.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// One sample (same arguments as [`super::Memmae::step`]).
    pub fn step(
        &mut self,
        t: f64,
        gyro: &Vector3<f64>,
        wheel_speed: &SVector<f64, N>,
        wheel_cmds: &SVector<f64, N>,
    ) -> Result<EmmaeOutput<OS, H>> {
        let (z, valid) = observation::<N, OS>(self.last_t, t, gyro, wheel_speed, wheel_cmds)?;
        let mut ekf_steps = 0;
        match (&mut self.bank, self.last_t) {
            (Some(bank), Some(prev)) => {
                bank.step(
                    &self.sc,
                    &self.base,
                    &self.last_cmd,
                    t - prev,
                    valid.then_some(&z),
                    &self.r,
                )?;
                ekf_steps = H as u32;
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
        let Some(bank) = &self.bank else {
            let mut probabilities = [0.0; H];
            probabilities[0] = 1.0;
            return Ok(EmmaeOutput {
                t,
                probabilities,
                best: 0,
                flagged_wheel: None,
                cause: None,
                estimate: f64::NAN,
                mode: 0,
                fused_state: z,
                ekf_steps,
                skipped: !valid,
            });
        };
        let (best, p) = bank.best();
        let hyp = self.hypotheses[best];
        let declared = p >= self.cfg.detection_probability;
        let flagged_wheel = if declared { hyp.wheel() } else { None };
        let cause = match (declared, hyp) {
            (true, Hypothesis::Cause { cause, .. }) => Some(cause),
            _ => None,
        };
        Ok(EmmaeOutput {
            t,
            probabilities: *bank.probabilities(),
            best,
            flagged_wheel,
            cause,
            estimate: hyp.physical_parameter(&self.sc, bank.parameter(best)),
            mode: flagged_wheel.map_or(0, |w| 1 << w),
            fused_state: bank.fused_state(),
            ekf_steps,
            skipped: !valid,
        })
    }
}
