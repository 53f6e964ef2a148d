//! Tuning options by name: the one owner of the estimators' defaults,
//! units and validation. The bindings, the TOML `[detector]` /
//! `[diagnoser]` tables, the CLI and the docs all read [`OPTIONS`] and go
//! through [`MemmaeConfig::set`] / [`EmmaeConfig::set`], so nothing above
//! the core states a default of its own.

use super::emmae::EmmaeConfig;
use super::memmae::MemmaeConfig;
use crate::error::{Error, Result};

/// Where an option lives in a spacecraft TOML file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Table {
    /// `[detector]`: MEMMAE step 1.
    Detector,
    /// `[diagnoser]`: the EKF banks (MEMMAE step 2 and EMMAE).
    Diagnoser,
    /// `[sensors]`: sample time and noise, shared with the simulator.
    Sensors,
}

impl Table {
    /// The TOML table name.
    pub fn name(self) -> &'static str {
        match self {
            Table::Detector => "detector",
            Table::Diagnoser => "diagnoser",
            Table::Sensors => "sensors",
        }
    }
}

/// One tunable option.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptionInfo {
    /// Key (TOML and keyword argument).
    pub key: &'static str,
    /// TOML table.
    pub table: Table,
    /// Whether MEMMAE uses it.
    pub memmae: bool,
    /// Whether EMMAE uses it.
    pub emmae: bool,
    /// Unit (`""` when dimensionless, `"samples"` for counts).
    pub unit: &'static str,
    /// What it does.
    pub doc: &'static str,
}

const fn opt(
    key: &'static str,
    table: Table,
    memmae: bool,
    emmae: bool,
    unit: &'static str,
    doc: &'static str,
) -> OptionInfo {
    OptionInfo {
        key,
        table,
        memmae,
        emmae,
        unit,
        doc,
    }
}

/// Every option, in documentation order.
#[rustfmt::skip]
pub const OPTIONS: &[OptionInfo] = &[
    opt("false_alarm_rate", Table::Detector, true, false, "1/h", "false alarms per wheel-hour the step-1 threshold is set for (a bound on the realized rate within the allowances)"),
    opt("friction_allowance", Table::Detector, true, false, "", "friction-model error the step-1 test tolerates, as a fraction of the nominal friction"),
    opt("torque_allowance", Table::Detector, true, false, "N m", "absolute torque-model error the step-1 test tolerates"),
    opt("drift", Table::Detector, true, false, "1/s", "evidence discount of the step-1 CUSUM, noise floors per second"),
    opt("confirm_samples", Table::Detector, true, false, "samples", "consecutive samples above the threshold to flag"),
    opt("clear_margin", Table::Detector, true, false, "", "noise floors beyond the threshold a cause's predicted fault must reach on nominal data to be ruled out"),
    opt("plausible_ratio", Table::Detector, true, false, "", "a cause fit explaining this fraction of the best fit must be ruled out before clearing, in (0, 1]"),
    opt("rule_out_on_residual", Table::Detector, true, false, "", "1: a cause is also ruled out when the residual falls short of the smallest fault its fit allows by more than the threshold (plus clear_margin) over samples of one sign; 0: by its predicted fault alone"),
    opt("forgetting_factor", Table::Detector, true, false, "", "forgetting factor of the reported kappa, beta estimate, in (0, 1)"),
    opt("report_estimate", Table::Detector, true, false, "", "1: compute the reported kappa, beta estimate (plots, the paper's figures); 0: not (NaN in reports; the test does not use it)"),
    opt("calibration_memory", Table::Detector, true, false, "s", "memory of the on-board friction calibration that a second step-1 test uses (0: off, else at least 50 s)"),
    opt("calibrated_allowance", Table::Detector, true, false, "", "friction-model error the calibrated test still tolerates, as a fraction of the nominal friction"),
    opt("detect_only", Table::Detector, true, false, "", "1: step 1 only (the flags of both steps with clear_on_decision = 0, no cause banks, no diagnosis); 0: both steps"),
    opt("clear_on_decision", Table::Diagnoser, true, false, "", "1: a held wheel clears once step 1 has ruled out the causes the standing diagnosis names; 0: every cause step 1 finds plausible (step 1's flags then do not depend on step 2)"),
    opt("probability_floor", Table::Diagnoser, true, true, "", "lower bound of every hypothesis probability"),
    opt("ambiguity_ratio", Table::Diagnoser, true, false, "", "causes within this ratio of the best stay plausible"),
    opt("separated_ratio", Table::Diagnoser, true, false, "", "the same for a cause the data separate from the best (command range, zero crossing, speed range), in (0, 1]"),
    opt("decision_probability", Table::Diagnoser, true, false, "", "probability at which a cause bank decides, in (0.5, 1)"),
    opt("evidence_memory", Table::Diagnoser, true, false, "s", "memory of the episode evidence a cause decision weighs (log-likelihoods since the flag, discounted by exp(-age/memory))"),
    opt("size_prior_K", Table::Diagnoser, true, false, "", "plausible K-ratio change: a cause's probability is weighed by exp(-(change/size)^2/2)"),
    opt("size_prior_b", Table::Diagnoser, true, false, "N m s/rad", "plausible viscous-friction change (as size_prior_K)"),
    opt("size_prior_c", Table::Diagnoser, true, false, "N m", "plausible Coulomb-friction change (as size_prior_K)"),
    opt("size_prior_bias", Table::Diagnoser, true, false, "N m", "plausible bias torque (as size_prior_K)"),
    opt("detection_probability", Table::Diagnoser, false, true, "", "probability at which EMMAE declares a hypothesis, in (0, 1)"),
    opt("body_torque_noise", Table::Diagnoser, true, true, "N m/sqrt(s)", "unmodelled body torque density of the filters"),
    opt("wheel_torque_noise", Table::Diagnoser, true, true, "N m/sqrt(s)", "unmodelled wheel torque density of the filters"),
    opt("substeps", Table::Diagnoser, true, true, "", "how the filters predict over a sample: 0, one step of the linearized model (phi_1 of the Jacobian, to the order of the covariance's transition); 1 to 100, RK4 in that many sub-steps"),
    opt("torque_random_walk", Table::Diagnoser, false, true, "N m/sqrt(s)", "random walk of EMMAE's unknown wheel torque"),
    opt("dt", Table::Sensors, true, true, "s", "sample time"),
    opt("gyro_noise", Table::Sensors, true, true, "rad/s", "gyro noise standard deviation"),
    opt("wheel_speed_noise", Table::Sensors, true, true, "rad/s", "tachometer noise standard deviation"),
    opt("gyro_range", Table::Sensors, true, true, "rad/s", "largest body rate the gyro measures (per axis); beyond it a sample is rejected"),
    opt("stuck_samples", Table::Sensors, true, true, "samples", "a value repeated exactly this many times in a row is a stuck sensor and rejected (0: off)"),
    opt("gap_samples", Table::Sensors, true, true, "samples", "a time without an accepted sample longer than this many sample times is a gap; the estimators restart after it"),
];

/// The option named `key`.
pub fn option(key: &str) -> Option<&'static OptionInfo> {
    OPTIONS.iter().find(|o| o.key == key)
}

fn unknown() -> Error {
    Error::InvalidParameter {
        name: "option",
        wheel: 0,
        reason: "unknown key (see OPTIONS)",
    }
}

/// A whole number of samples, 0 (off) or at least 2.
fn count_or_off(v: f64, name: &'static str) -> Result<u32> {
    if v == 0.0 {
        return Ok(0);
    }
    match count(v, name) {
        Ok(n) if n >= 2 => Ok(n),
        _ => Err(Error::InvalidParameter {
            name,
            wheel: 0,
            reason: "must be 0 (off) or a whole number from 2 to 1000000",
        }),
    }
}

/// The prediction's sub-steps: 0 (the linearized step) or 1 to 100 (RK4).
fn substeps(v: f64) -> Result<u32> {
    if (0.0..=100.0).contains(&v) && libm::trunc(v) == v {
        Ok(v as u32)
    } else {
        Err(Error::InvalidParameter {
            name: "substeps",
            wheel: 0,
            reason: "must be 0 (the linearized step) or a whole number from 1 to 100 (RK4)",
        })
    }
}

/// A whole number of samples, at least 1.
fn count(v: f64, name: &'static str) -> Result<u32> {
    if (1.0..=1e6).contains(&v) && libm::trunc(v) == v {
        Ok(v as u32)
    } else {
        Err(Error::InvalidParameter {
            name,
            wheel: 0,
            reason: "must be a whole number from 1 to 1000000",
        })
    }
}

/// A 0/1 option.
fn switch(v: f64, name: &'static str) -> Result<bool> {
    match v {
        0.0 => Ok(false),
        1.0 => Ok(true),
        _ => Err(Error::InvalidParameter {
            name,
            wheel: 0,
            reason: "must be 0 or 1",
        }),
    }
}

impl MemmaeConfig {
    /// The value of option `key` (`None` for keys MEMMAE does not use;
    /// NaN for an unset optional value).
    pub fn get(&self, key: &str) -> Option<f64> {
        let d = &self.detector;
        let b = &self.bank;
        Some(match key {
            "false_alarm_rate" => d.false_alarm_rate,
            "friction_allowance" => d.friction_allowance,
            "torque_allowance" => d.torque_allowance,
            "drift" => d.drift,
            "confirm_samples" => f64::from(d.confirm_samples),
            "clear_margin" => d.clear_margin,
            "plausible_ratio" => d.plausible_ratio,
            "forgetting_factor" => d.forgetting_factor,
            "calibration_memory" => d.calibration_memory,
            "calibrated_allowance" => d.calibrated_allowance,
            "report_estimate" => f64::from(u8::from(d.report_estimate)),
            "rule_out_on_residual" => f64::from(u8::from(d.rule_out_on_residual)),
            "detect_only" => f64::from(u8::from(self.detect_only)),
            "clear_on_decision" => f64::from(u8::from(self.clear_on_decision)),
            "probability_floor" => b.probability_floor,
            "ambiguity_ratio" => self.ambiguity_ratio,
            "separated_ratio" => self.separated_ratio,
            "decision_probability" => self.decision_probability,
            "evidence_memory" => self.evidence_memory,
            "size_prior_K" => self.size_prior[0],
            "size_prior_b" => self.size_prior[1],
            "size_prior_c" => self.size_prior[2],
            "size_prior_bias" => self.size_prior[3],
            "body_torque_noise" => b.body_torque_noise,
            "wheel_torque_noise" => b.wheel_torque_noise,
            "substeps" => f64::from(b.substeps),
            "dt" => self.dt,
            "gyro_noise" => self.gyro_noise,
            "wheel_speed_noise" => self.wheel_speed_noise,
            "gyro_range" => self.screen.gyro_range,
            "stuck_samples" => f64::from(self.screen.stuck_samples),
            "gap_samples" => self.screen.gap_samples,
            _ => return None,
        })
    }

    /// Sets option `key` (checked as a whole by [`MemmaeConfig::validate`]).
    pub fn set(&mut self, key: &str, v: f64) -> Result<()> {
        let d = &mut self.detector;
        let b = &mut self.bank;
        match key {
            "false_alarm_rate" => d.false_alarm_rate = v,
            "friction_allowance" => d.friction_allowance = v,
            "torque_allowance" => d.torque_allowance = v,
            "drift" => d.drift = v,
            "confirm_samples" => d.confirm_samples = count(v, "confirm_samples")?,
            "clear_margin" => d.clear_margin = v,
            "plausible_ratio" => d.plausible_ratio = v,
            "forgetting_factor" => d.forgetting_factor = v,
            "calibration_memory" => d.calibration_memory = v,
            "calibrated_allowance" => d.calibrated_allowance = v,
            "report_estimate" => d.report_estimate = switch(v, "report_estimate")?,
            "rule_out_on_residual" => d.rule_out_on_residual = switch(v, "rule_out_on_residual")?,
            "detect_only" => self.detect_only = switch(v, "detect_only")?,
            "clear_on_decision" => self.clear_on_decision = switch(v, "clear_on_decision")?,
            "probability_floor" => b.probability_floor = v,
            "ambiguity_ratio" => self.ambiguity_ratio = v,
            "separated_ratio" => self.separated_ratio = v,
            "decision_probability" => self.decision_probability = v,
            "evidence_memory" => self.evidence_memory = v,
            "size_prior_K" => self.size_prior[0] = v,
            "size_prior_b" => self.size_prior[1] = v,
            "size_prior_c" => self.size_prior[2] = v,
            "size_prior_bias" => self.size_prior[3] = v,
            "body_torque_noise" => b.body_torque_noise = v,
            "wheel_torque_noise" => b.wheel_torque_noise = v,
            "substeps" => b.substeps = substeps(v)?,
            "dt" => self.dt = v,
            "gyro_noise" => self.gyro_noise = v,
            "wheel_speed_noise" => self.wheel_speed_noise = v,
            "gyro_range" => self.screen.gyro_range = v,
            "stuck_samples" => self.screen.stuck_samples = count_or_off(v, "stuck_samples")?,
            "gap_samples" => self.screen.gap_samples = v,
            _ => return Err(unknown()),
        }
        Ok(())
    }
}

impl EmmaeConfig {
    /// The value of option `key` (`None` for keys EMMAE does not use).
    pub fn get(&self, key: &str) -> Option<f64> {
        let b = &self.bank;
        Some(match key {
            "probability_floor" => b.probability_floor,
            "detection_probability" => self.detection_probability,
            "body_torque_noise" => b.body_torque_noise,
            "wheel_torque_noise" => b.wheel_torque_noise,
            "substeps" => f64::from(b.substeps),
            "torque_random_walk" => b.parameter_noise.delivered_torque,
            "dt" => self.dt,
            "gyro_noise" => self.gyro_noise,
            "wheel_speed_noise" => self.wheel_speed_noise,
            "gyro_range" => self.screen.gyro_range,
            "stuck_samples" => f64::from(self.screen.stuck_samples),
            "gap_samples" => self.screen.gap_samples,
            _ => return None,
        })
    }

    /// Sets option `key` (checked when the estimator is built).
    pub fn set(&mut self, key: &str, v: f64) -> Result<()> {
        let b = &mut self.bank;
        match key {
            "probability_floor" => b.probability_floor = v,
            "detection_probability" => self.detection_probability = v,
            "body_torque_noise" => b.body_torque_noise = v,
            "wheel_torque_noise" => b.wheel_torque_noise = v,
            "substeps" => b.substeps = substeps(v)?,
            "torque_random_walk" => b.parameter_noise.delivered_torque = v,
            "dt" => self.dt = v,
            "gyro_noise" => self.gyro_noise = v,
            "wheel_speed_noise" => self.wheel_speed_noise = v,
            "gyro_range" => self.screen.gyro_range = v,
            "stuck_samples" => self.screen.stuck_samples = count_or_off(v, "stuck_samples")?,
            "gap_samples" => self.screen.gap_samples = v,
            _ => return Err(unknown()),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_option_round_trips_and_is_used_by_a_method() {
        let mut m = MemmaeConfig::default();
        let mut e = EmmaeConfig::default();
        for o in OPTIONS {
            assert!(o.memmae || o.emmae, "{} is used by no method", o.key);
            assert_eq!(m.get(o.key).is_some(), o.memmae, "{}", o.key);
            assert_eq!(e.get(o.key).is_some(), o.emmae, "{}", o.key);
            if let Some(v) = m.get(o.key).filter(|v| !v.is_nan()) {
                m.set(o.key, v).unwrap();
            }
            if let Some(v) = e.get(o.key) {
                e.set(o.key, v).unwrap();
            }
        }
        assert_eq!(m, MemmaeConfig::default());
        assert_eq!(e, EmmaeConfig::default());
        assert!(m.set("confirm_samples", 2.5).is_err());
        assert!(m.set("confirm_samples", -1.0).is_err());
        assert!(m.set("nonsense", 1.0).is_err());
        for bad in [101.0, 0.5, -1.0, f64::NAN] {
            assert!(m.set("substeps", bad).is_err(), "{bad}");
            assert!(e.set("substeps", bad).is_err(), "{bad}");
        }
        m.set("substeps", 4.0).unwrap();
        e.set("substeps", 0.0).unwrap();
        assert_eq!((m.bank.substeps, e.bank.substeps), (4, 0));
    }
}
