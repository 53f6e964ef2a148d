//! The plant simulator: RK4 with sub-steps and zero-order hold of the
//! commands (the method docs: Plant), seeded sensors (the method docs: Plant, sensors), fault schedules
//! (the method docs: Faults), and the closed loop with the controller of the method docs: Attitude control.
//!
//! All randomness comes from one ChaCha8 generator seeded by the user; the
//! order of draws is fixed (gyro x, y, z, attitude x, y, z, wheels 1..N at
//! each sample), so the same seed gives bit-identical output whichever API
//! drives the loop.

use nalgebra::{SVector, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::controller::{AttitudeController, ControllerGains};
use super::maneuvers::Maneuver;
use super::reconfiguration::{Reconfiguration, WheelAction};
use crate::error::{ensure, ensure_range, Result};
use crate::estimators::Diagnoser;
use crate::math::{quat_canonical, quat_from_rotation_vector, quat_mul, Quat};
use crate::models::dynamics::{derivative, PlantState, StateDerivative};
use crate::models::{Disturbances, FaultKind, Spacecraft, WheelHealth};

/// Sensor models and sample time (the method docs: Plant, sensors; the configuration docs `[sensors]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorConfig {
    /// Control / FDD sample time, s.
    pub dt: f64,
    /// Gyro white-noise standard deviation, rad/s.
    pub gyro_noise: f64,
    /// Constant gyro bias, rad/s.
    pub gyro_bias: Vector3<f64>,
    /// Tachometer white-noise standard deviation, rad/s.
    pub wheel_speed_noise: f64,
    /// Star-tracker noise per axis, rad.
    pub attitude_noise: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            dt: 0.1,
            gyro_noise: 1e-5,
            gyro_bias: Vector3::new(5e-6, -5e-6, 5e-6),
            wheel_speed_noise: 0.05,
            attitude_noise: 4.8e-5,
        }
    }
}

/// One scheduled fault: active on `[onset, end)` (`end = None`: to the end).
/// An intermittent fault is several entries on the same wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// Wheel index, 0-based.
    pub wheel: usize,
    /// What fails and by how much.
    pub kind: FaultKind,
    /// Onset time, s.
    pub onset: f64,
    /// End time, s.
    pub end: Option<f64>,
}

impl Fault {
    /// Whether the fault acts at time `t`.
    pub fn active(&self, t: f64) -> bool {
        t >= self.onset && self.end.is_none_or(|e| t < e)
    }
}

/// Simulation settings other than the spacecraft.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Plant integration step, s (an integer divisor of the sample time),
    /// on every sample where some wheel's friction is not smooth (see
    /// `smooth_dt`).
    pub plant_dt: f64,
    /// Plant integration step on a smooth sample, s (an integer divisor of
    /// the sample time, at least `plant_dt`; equal to it: `plant_dt` on
    /// every sample). A sample is smooth when no fault starts or ends
    /// inside it and every wheel, over all the speeds the sample can reach
    /// (`W ± 1.5 |dW/dt| dt`), stays below the speed limit and either out
    /// of the smooth sign's transition (`|W| > 20 W_eps`, where `tanh` is 1
    /// to 1e-17) or, nearer rest, moves by less than `W_eps` while
    /// friction's steepest pole there, `(b + (c + d) / W_eps) / Js`, is at
    /// most 0.5 per step of `smooth_dt`. There RK4 over the longer step is
    /// as accurate as the sensors need (the method docs: Plant,
    /// integration).
    pub smooth_dt: f64,
    /// Sensors and sample time.
    pub sensors: SensorConfig,
    /// External torques.
    pub disturbances: Disturbances,
    /// Seed of the one random generator.
    pub seed: u64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            plant_dt: 0.01,
            smooth_dt: SMOOTH_DT,
            sensors: SensorConfig::default(),
            disturbances: Disturbances::default(),
            seed: 0,
        }
    }
}

/// What the sensors report at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement<const N: usize> {
    /// Sample time, s.
    pub t: f64,
    /// Gyro body rate, rad/s.
    pub gyro: Vector3<f64>,
    /// Star-tracker attitude (q4 >= 0).
    pub attitude: Quat,
    /// Tachometer wheel speeds, rad/s.
    pub wheel_speed: SVector<f64, N>,
}

/// The plant with its sensors and fault schedule.
#[derive(Debug, Clone)]
pub struct Simulator<const N: usize> {
    sc: Spacecraft<N>,
    cfg: SimConfig,
    faults: Vec<Fault>,
    x: PlantState<N>,
    k: u64,
    substeps: u32,
    /// Sub-steps of a smooth sample (at most `substeps`).
    smooth_substeps: u32,
    rng: ChaCha8Rng,
}

/// The default [`SimConfig::smooth_dt`], s: two RK4 steps over a 0.1 s
/// sample (one step drifts the inertial momentum by 7e-9 of itself over
/// 1000 s of maneuvering, two by less than 1e-9).
pub const SMOOTH_DT: f64 = 0.05;
/// Smooth-sign widths beyond which `tanh(W / W_eps)` is 1 to 1e-17 (a
/// smooth sample's wheels stay beyond them).
const SMOOTH_SIGN: f64 = 20.0;
/// Largest `|pole| h` of friction at rest a smooth sample's step takes.
const SMOOTH_REST_POLE: f64 = 0.5;

impl SensorConfig {
    /// Checks every value (noise may be zero: a noise-free simulation).
    pub fn validate(&self) -> Result<()> {
        let s = self;
        ensure_range(
            s.dt,
            1e-4,
            100.0,
            "sensors.dt",
            0,
            "must be in [1e-4, 100] s",
        )?;
        for (name, v, hi, why) in [
            (
                "sensors.gyro_noise",
                s.gyro_noise,
                1.0,
                "must be in [0, 1] rad/s",
            ),
            (
                "sensors.wheel_speed_noise",
                s.wheel_speed_noise,
                100.0,
                "must be in [0, 100] rad/s",
            ),
            (
                "sensors.attitude_noise",
                s.attitude_noise,
                1.0,
                "must be in [0, 1] rad",
            ),
        ] {
            ensure_range(v, 0.0, hi, name, 0, why)?;
        }
        ensure(
            s.gyro_bias.iter().all(|b| b.is_finite() && b.abs() <= 1.0),
            "sensors.gyro_bias",
            0,
            "must be in [-1, 1] rad/s",
        )?;
        Ok(())
    }
}

/// The integration steps of length `step` in a sample `dt`; an error
/// naming `key` unless `step` divides `dt` into a whole number of them.
fn steps_per_sample(dt: f64, step: f64, key: &'static str) -> Result<u32> {
    let ratio = dt / step;
    ensure(
        (ratio - ratio.round()).abs() < 1e-9 * ratio,
        key,
        0,
        "must divide sensors.dt into an integer number of steps",
    )?;
    Ok(ratio.round() as u32)
}

impl<const N: usize> Simulator<N> {
    /// A simulator starting at rest in the identity attitude at `t = 0`.
    pub fn new(sc: Spacecraft<N>, cfg: SimConfig, faults: Vec<Fault>) -> Result<Self> {
        let s = &cfg.sensors;
        s.validate()?;
        ensure(
            cfg.plant_dt.is_finite() && cfg.plant_dt > 0.0 && cfg.plant_dt <= s.dt,
            "plant_dt",
            0,
            "must be positive and at most sensors.dt",
        )?;
        let substeps = steps_per_sample(s.dt, cfg.plant_dt, "plant_dt")?;
        // a smooth step the size of the sample or more is one step per sample
        let smooth_dt = cfg.smooth_dt.min(s.dt);
        ensure(
            cfg.smooth_dt.is_finite() && smooth_dt >= cfg.plant_dt,
            "smooth_dt",
            0,
            "must be at least plant_dt",
        )?;
        let smooth_substeps = steps_per_sample(s.dt, smooth_dt, "smooth_dt")?;
        for f in &faults {
            ensure(f.wheel < N, "faults.wheel", 0, "wheel number out of range")?;
            ensure(
                f.onset.is_finite(),
                "faults.onset",
                f.wheel + 1,
                "must be finite",
            )?;
            ensure(
                f.end.is_none_or(|e| e.is_finite() && e > f.onset),
                "faults.end",
                f.wheel + 1,
                "must be after the onset",
            )?;
            let ok = match f.kind {
                FaultKind::Dead => true,
                FaultKind::Gain(a) => a.is_finite() && (0.0..=1.0).contains(&a),
                FaultKind::Viscous(b) => b.is_finite() && b >= 0.0,
                FaultKind::Coulomb(c) => c.is_finite() && c >= 0.0,
                FaultKind::Bias(t) => t.is_finite(),
            };
            ensure(
                ok,
                "faults.magnitude",
                f.wheel + 1,
                "out of range for the fault kind",
            )?;
        }
        Ok(Self {
            substeps,
            smooth_substeps: smooth_substeps.clamp(1, substeps),
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            x: PlantState::new(
                crate::math::quat_identity(),
                Vector3::zeros(),
                SVector::zeros(),
            ),
            sc,
            cfg,
            faults,
            k: 0,
        })
    }

    /// Replaces the true state (for example a non-zero initial momentum).
    pub fn set_state(&mut self, x: PlantState<N>) {
        self.x = x;
    }
    /// True state now.
    pub fn state(&self) -> &PlantState<N> {
        &self.x
    }
    /// Time now, s (`k dt`, exact multiples of the sample time).
    pub fn time(&self) -> f64 {
        self.k as f64 * self.cfg.sensors.dt
    }
    /// The spacecraft simulated.
    pub fn spacecraft(&self) -> &Spacecraft<N> {
        &self.sc
    }
    /// The settings.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }
    /// The fault schedule.
    pub fn faults(&self) -> &[Fault] {
        &self.faults
    }

    /// Effective wheel parameters at time `t`.
    pub fn health_at(&self, t: f64) -> [WheelHealth; N] {
        let mut h = core::array::from_fn(|i| WheelHealth::nominal(&self.sc.wheels()[i]));
        for f in self.faults.iter().filter(|f| f.active(t)) {
            h[f.wheel].apply(&f.kind);
        }
        h
    }

    /// Which wheels are faulty at time `t`.
    pub fn faulty_at(&self, t: f64) -> [bool; N] {
        let h = self.health_at(t);
        core::array::from_fn(|i| h[i].is_faulty(&self.sc.wheels()[i]))
    }

    /// Samples the sensors at the current time (draws noise).
    pub fn measure(&mut self) -> Measurement<N> {
        let s = self.cfg.sensors;
        let mut n = || -> f64 { self.rng.sample(StandardNormal) };
        let gyro = self.x.w + s.gyro_bias + Vector3::new(n(), n(), n()) * s.gyro_noise;
        let rot = Vector3::new(n(), n(), n()) * s.attitude_noise;
        let attitude = quat_canonical(&quat_mul(&quat_from_rotation_vector(&rot), &self.x.q));
        let noise = SVector::<f64, N>::from_fn(|_, _| n());
        let wheel_speed = self.x.wheel_speed + noise * s.wheel_speed_noise;
        Measurement {
            t: self.time(),
            gyro,
            attitude,
            wheel_speed,
        }
    }

    /// Integrates the plant over one sample with `cmd` held (zero-order
    /// hold): RK4 in steps of `plant_dt`, or of `smooth_dt` where the
    /// sample is smooth ([`SimConfig::smooth_dt`]).
    pub fn advance(&mut self, cmd: &SVector<f64, N>) {
        let dt = self.cfg.sensors.dt;
        let t0 = self.time();
        // The external torque (about 1e-6 N m) changes over the orbit
        // (period ~95 min) and with the attitude (rates ~0.01 rad/s): it is
        // evaluated once per sample and held over its sub-steps (15 % of the
        // simulator's instructions saved). Against one evaluation per
        // sub-step, the closed-loop trajectories of the 150 s detection run
        // (seed 1) differ by at most 2.2e-4 rad/s in wheel speed (0.004
        // tachometer sigmas) and 2.6e-7 rad/s in body rate (0.03 gyro
        // sigmas); the loop, not the hold, amplifies it to that (measured).
        let m_ext = self
            .cfg
            .disturbances
            .torque(t0, &self.x.q, self.sc.inertia());
        let health = self.health_at(t0);
        // the first stage of the first sub-step, whatever its length
        let k1 = derivative(&self.sc, &self.x, cmd, &health, &m_ext);
        let n = if self.smooth_substeps < self.substeps && self.smooth(t0, &k1, &health) {
            self.smooth_substeps
        } else {
            self.substeps
        };
        let h = dt / n as f64;
        self.x = self.rk4(h, cmd, &health, &m_ext, &k1);
        for j in 1..n {
            let t = t0 + j as f64 * h;
            let health = self.health_at(t);
            let k1 = derivative(&self.sc, &self.x, cmd, &health, &m_ext);
            self.x = self.rk4(h, cmd, &health, &m_ext, &k1);
        }
        self.k += 1;
    }

    /// Whether the sample from `t0`, where the state's derivative is `d`,
    /// is smooth ([`SimConfig::smooth_dt`]).
    fn smooth(&self, t0: f64, d: &StateDerivative<N>, health: &[WheelHealth; N]) -> bool {
        let dt = self.cfg.sensors.dt;
        let inside = |t: f64| t > t0 && t <= t0 + dt;
        if self
            .faults
            .iter()
            .any(|f| inside(f.onset) || f.end.is_some_and(inside))
        {
            return false;
        }
        let eps = self.sc.sign_eps();
        let region = SMOOTH_SIGN * eps;
        let h = dt / self.smooth_substeps as f64;
        self.sc.wheels().iter().enumerate().all(|(i, p)| {
            let reach = 1.5 * d.dwheel[i].abs() * dt;
            let w = self.x.wheel_speed[i].abs();
            if w + reach >= p.max_speed {
                return false;
            }
            if w - reach > region {
                return true;
            }
            // near rest: smooth while the wheel moves by less than a sign
            // width over the sample and friction's steepest pole there,
            // `(b + (c + d) / W_eps) / Js`, is slow for the longer step
            let hw = &health[i];
            let pole = (hw.viscous + (hw.coulomb + p.stribeck) / eps) / p.inertia;
            reach <= eps && pole * h <= SMOOTH_REST_POLE
        })
    }

    /// One RK4 step of length `h` from the state, `k1` its derivative there.
    fn rk4(
        &self,
        h: f64,
        cmd: &SVector<f64, N>,
        health: &[WheelHealth; N],
        m_ext: &Vector3<f64>,
        k1: &StateDerivative<N>,
    ) -> PlantState<N> {
        let f = |x: &PlantState<N>| derivative(&self.sc, x, cmd, health, m_ext);
        let x = &self.x;
        let k2 = f(&x.advanced(k1, h / 2.0));
        let k3 = f(&x.advanced(&k2, h / 2.0));
        let k4 = f(&x.advanced(&k3, h));
        let mut next = PlantState {
            q: x.q + (k1.dq + (k2.dq + k3.dq) * 2.0 + k4.dq) * (h / 6.0),
            w: x.w + (k1.dw + (k2.dw + k3.dw) * 2.0 + k4.dw) * (h / 6.0),
            wheel_speed: x.wheel_speed
                + (k1.dwheel + (k2.dwheel + k3.dwheel) * 2.0 + k4.dwheel) * (h / 6.0),
        };
        next.q /= next.q.norm();
        next
    }
}

/// One closed-loop sample: what was measured and commanded at `t`, with the
/// true state at `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<const N: usize> {
    /// Sensor readings at `t`.
    pub measurement: Measurement<N>,
    /// With FDIR in the loop, the recovery action per wheel after this
    /// sample's report (they shape the next command); all nominal without.
    pub actions: [WheelAction; N],
    /// Whether this sample's report changed an action.
    pub reconfigured: bool,
    /// Commanded wheel torques issued at `t`, held over `[t, t + dt)`, N m.
    pub cmd: SVector<f64, N>,
    /// True state at `t`.
    pub truth: PlantState<N>,
    /// Which wheels are faulty at `t`.
    pub faulty: [bool; N],
}

/// Simulator, controller and maneuver in one loop.
#[derive(Debug)]
pub struct ClosedLoop<const N: usize> {
    sim: Simulator<N>,
    controller: AttitudeController<N>,
    maneuver: Maneuver,
    /// Later maneuvers and their start times (s), in time order.
    later: Vec<(f64, Maneuver)>,
    fdir: Option<Fdir<N>>,
}

/// Fault detection, isolation and recovery in the loop: a diagnoser fed
/// every sample and the recovery step that turns its reports into the
/// controller's allocation. The reconfiguration acts from the next sample
/// (the diagnoser needs the command of this one).
pub struct Fdir<const N: usize> {
    diagnoser: Box<dyn Diagnoser + Send + Sync>,
    recovery: Reconfiguration<N>,
    errors: u64,
}

impl<const N: usize> Fdir<N> {
    /// The recovery state.
    pub fn recovery(&self) -> &Reconfiguration<N> {
        &self.recovery
    }
    /// The diagnoser in the loop.
    pub fn diagnoser(&self) -> &dyn Diagnoser {
        self.diagnoser.as_ref()
    }
    /// Samples the diagnoser could not process (the recovery kept its state).
    pub fn errors(&self) -> u64 {
        self.errors
    }
}

impl<const N: usize> core::fmt::Debug for Fdir<N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Fdir")
            .field("recovery", &self.recovery)
            .field("errors", &self.errors)
            .finish_non_exhaustive()
    }
}

impl<const N: usize> ClosedLoop<N> {
    /// The closed loop with the given controller gains.
    pub fn new(sim: Simulator<N>, gains: ControllerGains, maneuver: Maneuver) -> Self {
        let controller = AttitudeController::new(sim.spacecraft(), gains);
        Self {
            sim,
            controller,
            maneuver,
            later: Vec::new(),
            fdir: None,
        }
    }

    /// The same loop flying `later` maneuvers after the first: each
    /// `(start, maneuver)` takes over at `start` seconds (a sinusoid then
    /// runs on the time since its start). Starts must increase and be
    /// positive and finite.
    pub fn with_schedule(mut self, later: Vec<(f64, Maneuver)>) -> Result<Self> {
        let mut previous = 0.0;
        for (start, _) in &later {
            if !(start.is_finite() && *start > previous) {
                return Err(crate::Error::InvalidParameter {
                    name: "maneuvers.start",
                    wheel: 0,
                    reason: "must be finite and increase from one maneuver to the next (the first starts at 0)",
                });
            }
            previous = *start;
        }
        self.later = later;
        Ok(self)
    }

    /// The maneuver flown at `t` and the time it has flown.
    fn maneuver_at(&self, t: f64) -> (&Maneuver, f64) {
        match self.later.iter().rev().find(|(start, _)| t >= *start) {
            Some((start, m)) => (m, t - start),
            None => (&self.maneuver, t),
        }
    }

    /// The same loop with FDIR: `diagnoser` (for this spacecraft model)
    /// watches every sample and a [`Reconfiguration`] acts on its reports.
    pub fn with_fdir(mut self, diagnoser: Box<dyn Diagnoser + Send + Sync>) -> Self {
        self.fdir = Some(Fdir {
            diagnoser,
            recovery: Reconfiguration::new(self.sim.spacecraft()),
            errors: 0,
        });
        self
    }

    /// FDIR in the loop, if any.
    pub fn fdir(&self) -> Option<&Fdir<N>> {
        self.fdir.as_ref()
    }

    /// Forces recovery actions that the reports then leave alone (a ground
    /// command, or a test of a false isolation); `false` without FDIR or
    /// when nothing changed.
    pub fn force_actions(&mut self, actions: [WheelAction; N]) -> bool {
        let sc = self.sim.spacecraft();
        self.fdir
            .as_mut()
            .is_some_and(|f| f.recovery.force(sc, actions))
    }

    /// The closed loop with the default gains ([`DEFAULT_BANDWIDTH`], [`DEFAULT_DAMPING`]).
    pub fn with_default_gains(sim: Simulator<N>, maneuver: Maneuver) -> Self {
        let gains =
            ControllerGains::from_bandwidth(sim.spacecraft(), DEFAULT_BANDWIDTH, DEFAULT_DAMPING);
        Self::new(sim, gains, maneuver)
    }

    /// The plant simulator.
    pub fn simulator(&self) -> &Simulator<N> {
        &self.sim
    }
    /// The maneuver flown.
    pub fn maneuver(&self) -> &Maneuver {
        &self.maneuver
    }

    /// Measures, computes the command (the controller's, or `cmd_override`
    /// for open-loop use), then advances the plant over one sample.
    pub fn step(&mut self, cmd_override: Option<&SVector<f64, N>>) -> Sample<N> {
        let m = self.sim.measure();
        let (maneuver, since) = self.maneuver_at(m.t);
        let (q_ref, w_ref) = maneuver.reference(since);
        let sc = self.sim.spacecraft();
        let allocation = self
            .fdir
            .as_ref()
            .map_or(sc.distribution(), |f| f.recovery.allocation());
        let mut own = self.controller.update_allocated(
            allocation,
            self.sim.config().sensors.dt,
            &m.attitude,
            &m.gyro,
            &q_ref,
            &w_ref,
        );
        if let Some(f) = &self.fdir {
            let tau = self.controller.torque();
            f.recovery.compensate(sc, &mut own, &m.wheel_speed, &tau);
        }
        let cmd = cmd_override.copied().unwrap_or(own);
        let mut reconfigured = false;
        let mut actions = [WheelAction::Nominal; N];
        if let Some(f) = &mut self.fdir {
            let g = m.gyro;
            let r = f.diagnoser.step_slices(
                m.t,
                &[g[0], g[1], g[2]],
                m.wheel_speed.as_slice(),
                cmd.as_slice(),
            );
            match r {
                Ok(report) => reconfigured = f.recovery.update(sc, report),
                Err(_) => f.errors += 1,
            }
            actions = *f.recovery.actions();
        }
        let sample = Sample {
            measurement: m,
            cmd,
            truth: *self.sim.state(),
            faulty: self.sim.faulty_at(m.t),
            actions,
            reconfigured,
        };
        self.sim.advance(&cmd);
        sample
    }

    /// Runs `samples` steps and calls `sink` with each.
    pub fn run(&mut self, samples: usize, mut sink: impl FnMut(&Sample<N>)) {
        for _ in 0..samples {
            let s = self.step(None);
            sink(&s);
        }
    }
}

/// Default controller bandwidth, rad/s.
pub const DEFAULT_BANDWIDTH: f64 = 0.4;
/// Default controller damping ratio.
pub const DEFAULT_DAMPING: f64 = 1.0;

#[cfg(test)]
mod tests {
    use super::*;

    fn spinning(speeds: [f64; 3], faults: Vec<Fault>) -> Simulator<3> {
        let mut sim =
            Simulator::new(Spacecraft::reference(), SimConfig::default(), faults).unwrap();
        sim.set_state(PlantState::new(
            crate::math::quat_identity(),
            Vector3::zeros(),
            SVector::from(speeds),
        ));
        sim
    }

    fn smooth_now(sim: &Simulator<3>, cmd: [f64; 3]) -> bool {
        let t0 = sim.time();
        let health = sim.health_at(t0);
        let d = derivative(
            &sim.sc,
            &sim.x,
            &SVector::from(cmd),
            &health,
            &Vector3::zeros(),
        );
        sim.smooth(t0, &d, &health)
    }

    #[test]
    fn a_sample_is_smooth_only_where_friction_is_and_no_fault_changes() {
        let quiet = [0.0; 3];
        assert!(smooth_now(&spinning([50.0, -3.0, 1.2], vec![]), quiet));
        // a wheel that the command can bring within 20 sign widths (1
        // rad/s) of rest within the sample and across the sign's width
        // there: 0.2 N m on 0.01 kg m² is 2 rad/s in 0.1 s
        assert!(!smooth_now(
            &spinning([50.0, -3.0, 2.5], vec![]),
            [0.0, 0.0, -0.2]
        ));
        assert!(!smooth_now(
            &spinning([50.0, -3.0, 0.3], vec![]),
            [0.0, 0.0, 0.05]
        ));
        // near rest, moving by less than a sign width (friction alone
        // slows it by 0.03 rad/s), with friction's pole at rest 6/s
        assert!(smooth_now(&spinning([50.0, -3.0, 0.9], vec![]), quiet));
        assert!(smooth_now(
            &spinning([50.0, -3.0, 0.0], vec![]),
            [0.0, 0.0, 1e-3]
        ));
        // at rest with a Coulomb fault of 0.02 N m: a pole of 42/s
        let stuck = vec![Fault {
            wheel: 2,
            kind: FaultKind::Coulomb(0.02),
            onset: 0.0,
            end: None,
        }];
        assert!(!smooth_now(&spinning([50.0, -3.0, 0.0], stuck), quiet));
        // at the speed limit
        let limit = Spacecraft::<3>::reference().wheels()[0].max_speed;
        // (friction slows it by 0.045 rad/s over the sample)
        assert!(!smooth_now(
            &spinning([limit - 0.04, -3.0, 5.0], vec![]),
            quiet
        ));
        assert!(smooth_now(
            &spinning([limit - 0.1, -3.0, 5.0], vec![]),
            quiet
        ));
        // a fault that starts or ends inside the sample (not at its start)
        let fault = |onset: f64, end: Option<f64>| Fault {
            wheel: 1,
            kind: FaultKind::Viscous(1e-3),
            onset,
            end,
        };
        for faults in [vec![fault(0.05, None)], vec![fault(-1.0, Some(0.1))]] {
            assert!(!smooth_now(&spinning([50.0, -3.0, 5.0], faults), quiet));
        }
        for faults in [vec![fault(0.0, None)], vec![fault(0.1 + 1e-9, None)]] {
            assert!(smooth_now(&spinning([50.0, -3.0, 5.0], faults), quiet));
        }
    }
}
