//! Step 1 of MEMMAE: one RLS per wheel and a statistical test (SPEC §5.2).
//!
//! Regression (per wheel, independent of the others, so simultaneous faults
//! are found): the net rotor torque over the last sample measured from the
//! tachometer and gyro differences,
//!
//! ```text
//! y_k = Js [(W_k − W_{k−1}) + aᵀ(ω_k − ω_{k−1})] / dt + τ_f,nom(W̄),   W̄ = (W_k + W_{k−1}) / 2
//!     = κ u_{k−1} + β + e_k,        x_k = [u_{k−1}, 1],  θ = [κ, β]
//! ```
//!
//! with `u` the nominal delivered motor torque for the command held over the
//! sample (current and speed limits applied). A healthy wheel has
//! `θ0 = [1, 0]`; a dead wheel `κ = 0`, a gain fault `κ = α`, a bias or
//! friction rise a non-zero `β`.
//!
//! Test: the Wald statistic of the RLS estimate against `θ0`,
//! `T = (θ̂ − θ0)ᵀ C⁻¹ (θ̂ − θ0)` with `C = σ² P / (1 + λ)` the covariance of
//! the exponentially weighted estimate under white residuals of variance `σ²`
//! (stationary regressors). Under no fault `T ~ χ²(2)`, whose quantile is
//! closed-form: the threshold for a per-sample false-alarm probability `α`
//! is `γ = −2 ln α`. A wheel is flagged after `confirm` consecutive samples
//! with `T > γ` and cleared after `clear` consecutive samples with
//! `T < γ_clear = −2 ln α_clear`. The residual `e_k` is the difference of
//! tachometer noise, an MA(1) process whose long-run variance is smaller than
//! `σ²`, so the realized false-alarm rate is below `α` (measured, see
//! the docs).

use nalgebra::{SMatrix, SVector, Vector2};

use super::rls::Rls;
use crate::error::{ensure, Result};
use crate::models::wheel::{friction_torque, motor_torque};
use crate::models::{Spacecraft, WheelHealth, WheelParams};

/// Detector tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorConfig {
    /// RLS forgetting factor `λ`.
    pub forgetting_factor: f64,
    /// Per-sample false-alarm probability `α` of the test (sets `γ = −2 ln α`).
    pub false_alarm: f64,
    /// Probability level of the clearing threshold (`γ_clear = −2 ln α_clear`).
    pub clear_level: f64,
    /// Consecutive samples above `γ` to flag.
    pub confirm_samples: u32,
    /// Consecutive samples below `γ_clear` to clear.
    pub clear_samples: u32,
    /// Residual standard deviation `σ`, N m; `None`: derived from the sensor
    /// noise, `σ² = 2 (Js σ_W / dt)² + 2 (Js σ_ω / dt)² + σ_model²`.
    pub torque_noise: Option<f64>,
    /// Model-error floor `σ_model`, N m (friction-model and timing mismatch).
    pub model_noise: f64,
    /// `P(0) = I / delta`, also the prior information of stabilized forgetting.
    pub delta: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            forgetting_factor: 0.7,
            false_alarm: 1e-6,
            clear_level: 0.05,
            confirm_samples: 2,
            clear_samples: 3,
            torque_noise: None,
            model_noise: 1e-3,
            delta: 1e-4,
        }
    }
}

impl DetectorConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<()> {
        ensure(
            self.forgetting_factor.is_finite()
                && self.forgetting_factor > 0.0
                && self.forgetting_factor < 1.0,
            "forgetting_factor",
            0,
            "must be in (0, 1)",
        )?;
        ensure(
            self.false_alarm.is_finite() && self.false_alarm > 0.0 && self.false_alarm < 1.0,
            "false_alarm",
            0,
            "must be in (0, 1)",
        )?;
        ensure(
            self.clear_level.is_finite()
                && self.clear_level > self.false_alarm
                && self.clear_level < 1.0,
            "clear_level",
            0,
            "must be in (false_alarm, 1)",
        )?;
        ensure(
            self.confirm_samples >= 1,
            "confirm_samples",
            0,
            "must be at least 1",
        )?;
        ensure(
            self.clear_samples >= 1,
            "clear_samples",
            0,
            "must be at least 1",
        )?;
        ensure(
            self.torque_noise.is_none_or(|s| s.is_finite() && s > 0.0),
            "torque_noise",
            0,
            "must be positive",
        )?;
        ensure(
            self.model_noise.is_finite() && self.model_noise >= 0.0,
            "model_noise",
            0,
            "must be non-negative",
        )?;
        ensure(
            self.delta.is_finite() && self.delta > 0.0,
            "delta",
            0,
            "must be positive",
        )
    }

    /// Flag threshold `γ = −2 ln α` (the χ²(2) quantile at `1 − α`).
    pub fn threshold(&self) -> f64 {
        -2.0 * libm::log(self.false_alarm)
    }
    /// Clear threshold `−2 ln α_clear`.
    pub fn clear_threshold(&self) -> f64 {
        -2.0 * libm::log(self.clear_level)
    }
}

/// The detector of one wheel.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelDetector {
    rls: Rls<2>,
    sigma: f64,
    statistic: f64,
    above: u32,
    below: u32,
    flagged: bool,
    prev: Option<(f64, f64)>,
}

/// What a detector did on one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    /// Nothing changed.
    None,
    /// The wheel became flagged.
    Flagged,
    /// The wheel was cleared.
    Cleared,
}

impl WheelDetector {
    /// A detector with residual standard deviation `sigma` (N m).
    pub fn new(cfg: &DetectorConfig, sigma: f64) -> Result<Self> {
        Ok(Self {
            rls: Rls::new(Vector2::new(1.0, 0.0), cfg.delta, cfg.forgetting_factor)?,
            sigma,
            statistic: 0.0,
            above: 0,
            below: 0,
            flagged: false,
            prev: None,
        })
    }

    /// The residual standard deviation of the regression for wheel `p`.
    pub fn residual_sigma(
        cfg: &DetectorConfig,
        p: &WheelParams,
        dt: f64,
        speed_noise: f64,
        gyro_noise: f64,
    ) -> f64 {
        if let Some(s) = cfg.torque_noise {
            return s;
        }
        let a = p.inertia * speed_noise / dt;
        let g = p.inertia * gyro_noise / dt;
        libm::sqrt(2.0 * a * a + 2.0 * g * g + cfg.model_noise * cfg.model_noise)
    }

    /// Whether the wheel is flagged.
    pub fn flagged(&self) -> bool {
        self.flagged
    }
    /// Last test statistic `T`.
    pub fn statistic(&self) -> f64 {
        self.statistic
    }
    /// RLS estimate `[κ, β]`.
    pub fn estimate(&self) -> &SVector<f64, 2> {
        self.rls.theta()
    }
    /// RLS `P`.
    pub fn covariance(&self) -> &SMatrix<f64, 2, 2> {
        self.rls.covariance()
    }

    /// Forgets the previous sample (after a missing measurement).
    pub fn break_sequence(&mut self) {
        self.prev = None;
    }

    /// One sample of wheel `i`: measured speed, projection `aᵀω` of the
    /// measured body rate, and the command held over the last `dt`.
    #[allow(clippy::too_many_arguments)]
    pub fn update<const N: usize>(
        &mut self,
        cfg: &DetectorConfig,
        sc: &Spacecraft<N>,
        i: usize,
        speed: f64,
        axis_rate: f64,
        cmd_prev: f64,
        dt: f64,
    ) -> Result<Transition> {
        let prev = self.prev.replace((speed, axis_rate));
        let Some((speed0, rate0)) = prev else {
            return Ok(Transition::None);
        };
        let p = &sc.wheels()[i];
        let mid = 0.5 * (speed + speed0);
        let y = p.inertia * ((speed - speed0) + (axis_rate - rate0)) / dt
            + friction_torque(p, p.viscous, p.coulomb, mid, sc.sign_eps());
        let u = motor_torque(p, &WheelHealth::nominal(p), cmd_prev, speed0);
        self.rls.update(&Vector2::new(u, 1.0), y)?;
        let d = self.rls.theta() - Vector2::new(1.0, 0.0);
        let lambda = self.rls.lambda();
        // C⁻¹ = (1 + λ) R / σ² with R = P⁻¹ the RLS information matrix
        self.statistic =
            d.dot(&(self.rls.information() * d)) * (1.0 + lambda) / (self.sigma * self.sigma);
        let mut tr = Transition::None;
        if self.statistic > cfg.threshold() {
            self.above += 1;
        } else {
            self.above = 0;
        }
        if self.statistic < cfg.clear_threshold() {
            self.below += 1;
        } else {
            self.below = 0;
        }
        if !self.flagged && self.above >= cfg.confirm_samples {
            self.flagged = true;
            tr = Transition::Flagged;
        } else if self.flagged && self.below >= cfg.clear_samples {
            self.flagged = false;
            tr = Transition::Cleared;
        }
        Ok(tr)
    }
}
