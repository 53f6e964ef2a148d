//! Screening of the measurements before any estimator sees them.
//!
//! Real telemetry has spikes, stuck sensors and gaps. Every sample's body
//! rate and wheel speeds pass three tests, channel by channel, and a
//! channel that fails is treated as missing (NaN): that sample's updates are
//! skipped, exactly as for a dropout, and nothing non-physical ever enters a
//! filter or test state.
//!
//! - **Range**: a wheel speed beyond `SPEED_RANGE` times the wheel's speed
//!   limit, or a body rate beyond `gyro_range`, cannot be a measurement.
//! - **Jump**: from the last accepted value of the channel, the plant cannot
//!   move faster than its largest acceleration (all motors at full torque
//!   plus the friction at full speed, with a margin of `ACCEL_MARGIN`) plus
//!   `JUMP_SIGMAS` noise sigmas of the difference. After `JUMP_CONFIRM`
//!   rejected samples in a row that agree with each other, the new level is
//!   accepted (the reference was the outlier, or the sensor re-zeroed) and
//!   the estimators restart from it.
//! - **Stuck**: a value that appears bit for bit in `stuck_samples`
//!   consecutive samples is a frozen sensor or a repeated packet (with the
//!   configured noise an exact repeat is practically impossible); from that
//!   sample on, until it changes, the channel is missing. The default, 2,
//!   rejects the first repeat: a frozen tachometer on an accelerating wheel
//!   already looks like a fault after one sample. Quantized sensors whose
//!   resolution is near their noise repeat values honestly: set it higher,
//!   or 0 to turn the test off.
//!
//! A **gap** is a time since the last accepted sample longer than
//! `gap_samples` sample times (missing rows, or rows whose measurements were
//! all missing or rejected). After a gap the estimators restart from the
//! data: the detector does not integrate its residual across the gap and a
//! running bank re-initializes its states from the measurement, keeping its
//! fault parameters and probabilities.
//!
//! Counts of everything rejected are kept for the report.

use nalgebra::SVector;

use crate::error::{ensure, Result};
use crate::math;
use crate::models::Spacecraft;

/// A wheel speed beyond this multiple of the wheel's speed limit is out of range.
pub const SPEED_RANGE: f64 = 1.5;
/// Margin on the plant's largest acceleration in the jump test.
pub const ACCEL_MARGIN: f64 = 2.0;
/// Noise sigmas of a one-sample difference allowed beyond the acceleration bound.
pub const JUMP_SIGMAS: f64 = 10.0;
/// Rejected jumps in a row (agreeing with each other) after which the new level is accepted.
pub const JUMP_CONFIRM: u32 = 3;

/// Screening settings (the `[sensors]` table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScreenConfig {
    /// Largest body rate the gyro can measure, rad/s (each axis).
    pub gyro_range: f64,
    /// Exact repeats in a row that make a channel stuck (0: off).
    pub stuck_samples: u32,
    /// A time without an accepted sample longer than this many sample
    /// times is a gap after which the estimators restart.
    pub gap_samples: f64,
}

impl Default for ScreenConfig {
    fn default() -> Self {
        Self {
            gyro_range: 7.0,
            stuck_samples: 2,
            gap_samples: 5.0,
        }
    }
}

impl ScreenConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<()> {
        ensure(
            self.gyro_range.is_finite() && self.gyro_range > 0.0,
            "sensors.gyro_range",
            0,
            "must be positive (rad/s)",
        )?;
        ensure(
            self.stuck_samples != 1,
            "sensors.stuck_samples",
            0,
            "must be 0 (off) or at least 2",
        )?;
        ensure(
            self.gap_samples.is_finite() && self.gap_samples >= 1.0,
            "sensors.gap_samples",
            0,
            "must be at least 1 (samples)",
        )
    }
}

/// What the screen has rejected so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ScreenCounts {
    /// Channel values out of range (one sample can count several).
    pub out_of_range: u64,
    /// Channel values that jumped further than the plant can move.
    pub jumps: u64,
    /// Channel values of a stuck sensor.
    pub stuck: u64,
    /// Restarts after a gap (or after an accepted level jump).
    pub restarts: u64,
    /// Samples with at least one rejected channel.
    pub rejected_samples: u64,
}

/// This sample's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Screened {
    /// Every channel is present and accepted.
    pub valid: bool,
    /// Some channel was rejected (not merely missing).
    pub rejected: bool,
    /// The estimators restart from this sample (after a gap or a level jump).
    pub restart: bool,
}

/// Per-channel screening state: channels are the 3 gyro axes, then the wheels.
#[derive(Debug, Clone)]
pub struct Screen<const OS: usize> {
    cfg: ScreenConfig,
    dt: f64,
    range: SVector<f64, OS>,
    accel: SVector<f64, OS>,
    /// `JUMP_SIGMAS √2 σ`: the noise part of the jump bound.
    jump_noise: SVector<f64, OS>,
    /// Last accepted value and its time.
    reference: [Option<(f64, f64)>; OS],
    /// Last raw value and how many times in a row it was repeated.
    last_raw: [(f64, u32); OS],
    /// Consecutive jump rejections and the last rejected value.
    jumping: [(u32, f64); OS],
    last_valid_t: Option<f64>,
    counts: ScreenCounts,
}

impl<const OS: usize> Screen<OS> {
    /// The screen of a spacecraft's measurements (`OS = N + 3`).
    pub fn new<const N: usize>(
        sc: &Spacecraft<N>,
        cfg: ScreenConfig,
        dt: f64,
        gyro_noise: f64,
        wheel_speed_noise: f64,
    ) -> Result<Self> {
        cfg.validate()?;
        let wheels = sc.wheels();
        // the largest torque a wheel can feel: full motor torque plus the
        // friction at full speed
        let torque = |i: usize| {
            let p = &wheels[i];
            p.max_torque() + p.coulomb + p.stribeck + p.viscous * p.max_speed
        };
        let total: f64 = (0..N).map(torque).sum();
        let j_min = math::smallest_eigenvalue(sc.inertia());
        let body_accel = ACCEL_MARGIN * total / j_min;
        let mut range = SVector::<f64, OS>::zeros();
        let mut accel = SVector::<f64, OS>::zeros();
        let mut noise = SVector::<f64, OS>::zeros();
        for c in 0..OS {
            if c < 3 {
                range[c] = cfg.gyro_range;
                accel[c] = body_accel;
                noise[c] = gyro_noise;
            } else {
                let i = c - 3;
                let p = &wheels[i];
                range[c] = SPEED_RANGE * p.max_speed + JUMP_SIGMAS * wheel_speed_noise;
                // the wheel's own torque plus the body's acceleration seen on its axis
                accel[c] = ACCEL_MARGIN * torque(i) / p.inertia + body_accel;
                noise[c] = wheel_speed_noise;
            }
        }
        Ok(Self {
            cfg,
            dt,
            range,
            accel,
            jump_noise: noise.map(|s| JUMP_SIGMAS * core::f64::consts::SQRT_2 * s),
            reference: [None; OS],
            last_raw: [(f64::NAN, 0); OS],
            jumping: [(0, f64::NAN); OS],
            last_valid_t: None,
            counts: ScreenCounts::default(),
        })
    }

    /// What has been rejected so far.
    pub fn counts(&self) -> ScreenCounts {
        self.counts
    }

    /// Screens the observation `z = [gyro, wheel speeds]` taken at `t`:
    /// rejected channels become NaN.
    pub fn screen(&mut self, t: f64, z: &mut SVector<f64, OS>) -> Screened {
        let mut rejected = false;
        let mut level_jump = false;
        let stuck_after = self.cfg.stuck_samples;
        for c in 0..OS {
            let v = z[c];
            if math::is_nan(v) {
                // a dropout ends a run of repeats
                self.last_raw[c] = (f64::NAN, 0);
                continue;
            }
            // stuck: count exact repeats of the raw value
            let (last, repeats) = self.last_raw[c];
            let repeats = if v.to_bits() == last.to_bits() {
                repeats + 1
            } else {
                0
            };
            self.last_raw[c] = (v, repeats);
            if stuck_after > 0 && repeats + 1 >= stuck_after {
                self.counts.stuck += 1;
                z[c] = f64::NAN;
                rejected = true;
                continue;
            }
            if libm::fabs(v) > self.range[c] {
                self.counts.out_of_range += 1;
                z[c] = f64::NAN;
                rejected = true;
                continue;
            }
            if let Some((r, tr)) = self.reference[c] {
                let bound = self.accel[c] * (t - tr) + self.jump_noise[c];
                if libm::fabs(v - r) > bound {
                    let (n, prev) = self.jumping[c];
                    // the rejected values must agree with each other to be a new level
                    let agrees = n == 0
                        || libm::fabs(v - prev) <= self.accel[c] * self.dt + self.jump_noise[c];
                    let n = if agrees { n + 1 } else { 1 };
                    if n < JUMP_CONFIRM {
                        self.jumping[c] = (n, v);
                        self.counts.jumps += 1;
                        z[c] = f64::NAN;
                        rejected = true;
                        continue;
                    }
                    level_jump = true;
                }
            }
            self.jumping[c] = (0, f64::NAN);
        }
        if rejected {
            self.counts.rejected_samples += 1;
        }
        let valid = z.iter().all(|v| v.is_finite());
        let mut restart = false;
        if valid {
            let gap = self
                .last_valid_t
                .is_some_and(|p| t - p > self.cfg.gap_samples * self.dt * (1.0 + 1e-9));
            restart = gap || level_jump;
            if restart {
                self.counts.restarts += 1;
            }
            self.last_valid_t = Some(t);
        }
        // accepted values become the channels' references, also on a
        // sample another channel made invalid
        for c in 0..OS {
            if z[c].is_finite() {
                self.reference[c] = Some((z[c], t));
            }
        }
        Screened {
            valid,
            rejected,
            restart,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::spacecraft::WheelParams;
    use nalgebra::{Matrix3, Vector3};

    fn screen() -> Screen<6> {
        let wheels = [Vector3::x(), Vector3::y(), Vector3::z()].map(WheelParams::reference);
        let sc = Spacecraft::new(
            Matrix3::from_diagonal(&Vector3::new(10.0, 12.0, 8.0)),
            wheels,
            0.05,
        )
        .unwrap();
        Screen::new(&sc, ScreenConfig::default(), 0.1, 1e-5, 0.05).unwrap()
    }

    fn z(w1: f64, k: usize) -> SVector<f64, 6> {
        // distinct values so nothing repeats
        let e = k as f64 * 1e-6;
        SVector::from_column_slice(&[1e-3 + e, -1e-3 + e, e, w1 + e, 20.0 + e, -30.0 + e])
    }

    #[test]
    fn a_wild_sample_is_rejected_and_the_next_accepted() {
        let mut s = screen();
        let mut t = 0.0;
        for k in 0..5 {
            let mut zk = z(100.0, k);
            assert!(s.screen(t, &mut zk).valid);
            t += 0.1;
        }
        // range 1.5 x 628 rad/s; jump bound about 4.7 rad/s per sample
        for (j, wild) in [1e308, 1e50, 1e3, 120.0, -1e300].into_iter().enumerate() {
            let mut zk = z(wild, 5 + 2 * j);
            let r = s.screen(t, &mut zk);
            assert!(!r.valid && r.rejected, "{wild}");
            assert!(zk[3].is_nan() && zk[4].is_finite());
            t += 0.1;
            // the next sample of the true level is accepted, no restart
            let mut zk = z(100.0, 6 + 2 * j);
            let r = s.screen(t, &mut zk);
            assert!(r.valid && !r.restart, "{wild}");
            t += 0.1;
        }
        let c = s.counts();
        assert_eq!((c.out_of_range, c.jumps, c.rejected_samples), (4, 1, 5));
    }

    #[test]
    fn a_stuck_channel_is_rejected_from_the_first_repeat_by_default() {
        for (stuck_samples, expected) in [
            (2, [true, false, false, false, false, false]),
            (3, [true, true, false, false, false, false]),
            (0, [true; 6]),
        ] {
            let mut s = screen();
            s.cfg.stuck_samples = stuck_samples;
            let mut valid = [false; 6];
            for (k, v) in valid.iter_mut().enumerate() {
                let mut zk = z(100.0, k);
                zk[4] = 20.0; // RW2 frozen
                *v = s.screen(k as f64 * 0.1, &mut zk).valid;
            }
            assert_eq!(valid, expected, "stuck_samples {stuck_samples}");
            let rejected = expected.iter().filter(|v| !**v).count() as u64;
            assert_eq!(s.counts().stuck, rejected);
        }
    }

    #[test]
    fn a_gap_or_a_confirmed_level_jump_restarts() {
        let mut s = screen();
        let mut zk = z(100.0, 0);
        s.screen(0.0, &mut zk);
        let mut zk = z(100.0, 1);
        assert!(!s.screen(0.5, &mut zk).restart); // 5 samples: no gap
        let mut zk = z(100.0, 2);
        assert!(s.screen(1.1, &mut zk).restart); // 6 samples
                                                 // a new level, repeated: rejected twice, then accepted with a restart
        let out: [(bool, bool); 3] = core::array::from_fn(|k| {
            let mut zk = z(300.0, 10 + k);
            let r = s.screen(1.2 + 0.1 * k as f64, &mut zk);
            (r.valid, r.restart)
        });
        assert_eq!(out, [(false, false), (false, false), (true, true)]);
        assert_eq!(s.counts().restarts, 2);
    }
}
