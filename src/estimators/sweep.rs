//! MEMMAE's step 1 at several detector settings over one stream of data
//! (a campaign's ROC): one screen and one pass over the samples, one set of
//! wheel detectors per setting.
//!
//! With `detect_only`, a [`Memmae`](super::Memmae) step runs the screen,
//! which depends on the data alone, and then each wheel's detector: its
//! residual against the nominal wheel (the friction law with its `tanh` and
//! `exp`, the allowance), which depends on the data and the configuration
//! but not on the threshold, and the test, whose state does depend on the
//! threshold (the statistic is capped at it while flagged, and the
//! calibration learns only while the wheel is quiet). So the screen and the
//! residuals are computed once per sample and the tests once per setting:
//! the flags of setting `s` are those of a detect-only `Memmae` at that
//! false-alarm rate, bit for bit (tested against it).

use nalgebra::{SVector, Vector3};

use super::detector::{DetectorConfig, WheelDetector};
use super::memmae::{observation, try_from_fn, MemmaeConfig, MISSING_ROW};
use super::report::{typed_inputs, CauseSet};
use super::screen::Screen;
use crate::models::spacecraft::Spacecraft;
use crate::{Error, Result};

/// Step 1 of MEMMAE for `N` wheels (observation size `OS = N + 3`) at each
/// of several detector settings.
#[derive(Debug, Clone)]
pub struct DetectionSweep<const N: usize, const OS: usize> {
    sc: Spacecraft<N>,
    cfg: MemmaeConfig,
    /// One detector configuration per setting (`cfg.detector` with the
    /// setting's false-alarm rate).
    settings: Vec<DetectorConfig>,
    /// One set of wheel detectors per setting.
    detectors: Vec<[WheelDetector; N]>,
    screen: Screen<OS>,
    last_t: Option<f64>,
    last_cmd: SVector<f64, N>,
}

impl<const N: usize, const OS: usize> DetectionSweep<N, OS> {
    /// The sweep of `cfg` over the false-alarm rates (per wheel-hour) of
    /// its detector.
    pub fn new(sc: Spacecraft<N>, cfg: MemmaeConfig, false_alarm_rates: &[f64]) -> Result<Self> {
        const { assert!(OS == N + 3, "observation size must be N + 3") }
        cfg.validate()?;
        let mut settings = Vec::with_capacity(false_alarm_rates.len());
        let mut detectors = Vec::with_capacity(false_alarm_rates.len());
        for &rate in false_alarm_rates {
            let d = DetectorConfig {
                false_alarm_rate: rate,
                ..cfg.detector
            };
            d.validate()?;
            detectors.push(try_from_fn(|i| {
                WheelDetector::new(
                    &d,
                    &sc.wheels()[i],
                    sc.sign_eps(),
                    cfg.dt,
                    cfg.wheel_speed_noise,
                    cfg.gyro_noise,
                )
            })?);
            settings.push(d);
        }
        let screen = Screen::new(
            &sc,
            cfg.screen,
            cfg.dt,
            cfg.gyro_noise,
            cfg.wheel_speed_noise,
        )?;
        Ok(Self {
            sc,
            cfg,
            settings,
            detectors,
            screen,
            last_t: None,
            last_cmd: SVector::zeros(),
        })
    }

    /// Number of settings.
    pub fn settings(&self) -> usize {
        self.settings.len()
    }

    /// The detector of wheel `wheel` (0-based) at setting `setting`.
    pub fn detector(&self, setting: usize, wheel: usize) -> &WheelDetector {
        &self.detectors[setting][wheel]
    }

    /// One sample, as [`Memmae::step`](super::Memmae::step); `flags[s * N +
    /// i]` is set to whether setting `s` has wheel `i` (0-based) flagged or
    /// held after it. `flags` must hold `settings() * N` values.
    pub fn step(
        &mut self,
        t: f64,
        gyro: &Vector3<f64>,
        wheel_speed: &SVector<f64, N>,
        wheel_cmds: &SVector<f64, N>,
        flags: &mut [bool],
    ) -> Result<()> {
        if flags.len() != self.settings.len() * N {
            return Err(Error::WrongLength {
                what: "flags",
                expected: self.settings.len() * N,
                got: flags.len(),
            });
        }
        let (mut z, _) = observation::<N, OS>(self.last_t, t, gyro, wheel_speed, wheel_cmds)?;
        let screened = self.screen.screen(t, &mut z);
        let valid = screened.valid;
        let dt = self.last_t.map(|p| t - p);
        let missing_row = dt.is_some_and(|d| d > MISSING_ROW * self.cfg.dt);
        let gyro = &z.fixed_rows::<3>(0).into_owned();
        let axis_rates: [f64; N] = core::array::from_fn(|i| self.sc.wheels()[i].axis.dot(gyro));
        let base = &self.cfg.detector;
        for i in 0..N {
            let p = &self.sc.wheels()[i];
            if !valid {
                for (cfg, dets) in self.settings.iter().zip(&mut self.detectors) {
                    dets[i].break_sequence();
                    if let Some(dt) = dt {
                        dets[i].idle(cfg, dt);
                    }
                }
                continue;
            }
            let dt = dt.unwrap_or(1.0);
            let (speed, rate) = (z[3 + i], axis_rates[i]);
            // every setting's detector has seen the same samples and breaks:
            // they share the previous sample, and so the residual
            let mut residual = None;
            for (cfg, dets) in self.settings.iter().zip(&mut self.detectors) {
                let det = &mut dets[i];
                if screened.restart || missing_row {
                    det.break_sequence();
                }
                let Some(prev) = det.advance(cfg, speed, rate, dt) else {
                    continue;
                };
                let r = *residual.get_or_insert_with(|| {
                    det.residual(base, &self.sc, i, prev, speed, rate, self.last_cmd[i], dt)
                });
                // (a detect-only MEMMAE never decides a cause: no focus)
                det.apply(cfg, p, &r, dt, CauseSet::default())?;
            }
        }
        for (dets, out) in self.detectors.iter().zip(flags.chunks_exact_mut(N)) {
            for (det, f) in dets.iter().zip(out) {
                *f = det.flagged();
            }
        }
        self.last_t = Some(t);
        self.last_cmd = *wheel_cmds;
        Ok(())
    }
}

/// A [`DetectionSweep`] of any wheel count, for callers that know it at
/// run time only.
pub trait Sweep {
    /// Number of wheels.
    fn wheel_count(&self) -> usize;
    /// [`DetectionSweep::step`] from slices (as many wheel speeds and
    /// commands as wheels).
    fn step_slices(
        &mut self,
        t: f64,
        gyro: &[f64; 3],
        wheel_speed: &[f64],
        wheel_cmds: &[f64],
        flags: &mut [bool],
    ) -> Result<()>;
}

impl<const N: usize, const OS: usize> Sweep for DetectionSweep<N, OS> {
    fn wheel_count(&self) -> usize {
        N
    }
    fn step_slices(
        &mut self,
        t: f64,
        gyro: &[f64; 3],
        wheel_speed: &[f64],
        wheel_cmds: &[f64],
        flags: &mut [bool],
    ) -> Result<()> {
        let (g, w, c) = typed_inputs::<N>(gyro, wheel_speed, wheel_cmds)?;
        self.step(t, &g, &w, &c, flags)
    }
}
