//! One report shape for every diagnoser (the method docs), and the trait they all
//! implement.
//!
//! A [`Report`] holds fixed-size arrays sized for [`MAX_WHEELS`] wheels, so
//! it is `Copy`, needs no allocation, and the same type serves MEMMAE, EMMAE
//! and the full-diagnostic EMMAE for every wheel count: the bindings and any
//! flight loop see one shape. Per-wheel fields that a method does not
//! estimate are NaN (for example EMMAE has no RLS `κ`, `β`).

use super::screen::ScreenCounts;
use nalgebra::{SVector, Vector3};

use super::model::Hypothesis;
use crate::error::{Error, Result};
use crate::models::{Cause, CAUSE_COUNT};

/// Most wheels a report (and the bindings) support.
pub const MAX_WHEELS: usize = 8;
/// Filters of a MEMMAE cause bank: no fault, then one per cause.
pub const BANK_SIZE: usize = CAUSE_COUNT + 1;
/// Most events one step can produce (flag, clear and decision per wheel).
pub const MAX_EVENTS: usize = 3 * MAX_WHEELS;
/// Most hypotheses of an always-running bank (full-diagnostic EMMAE).
pub const MAX_HYPOTHESES: usize = CAUSE_COUNT * MAX_WHEELS + 1;

/// A set of causes (bit `k` for `Cause::ALL[k]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct CauseSet(pub u8);

impl CauseSet {
    /// The code of a "no fault" decision in the bindings' `decision` arrays
    /// (the first bit above the causes); -1 means no bank, 0 pending.
    pub const NO_FAULT_CODE: i8 = 1 << CAUSE_COUNT;

    /// The set of one cause.
    pub fn single(c: Cause) -> Self {
        Self(1 << c.index())
    }
    /// Whether the set holds `Cause::ALL[k]`.
    pub fn contains_index(&self, k: usize) -> bool {
        self.0 & (1 << k) != 0
    }
    /// Whether the set holds `c`.
    pub fn contains(&self, c: Cause) -> bool {
        self.contains_index(c.index())
    }
    /// Number of causes in the set.
    pub fn len(&self) -> usize {
        self.0.count_ones() as usize
    }
    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.0 == 0
    }
    /// Causes in table order.
    pub fn iter(&self) -> impl Iterator<Item = Cause> + '_ {
        Cause::ALL
            .into_iter()
            .filter(|c| self.contains_index(c.index()))
    }
}

/// What a bank has decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Not yet confident.
    Pending,
    /// The no-fault hypothesis explains the data: the detection is withdrawn.
    NoFault,
    /// The cause is one of this set (one element when identified).
    Causes(CauseSet),
}

impl Decision {
    /// The binding's integer code: 0 pending, [`CauseSet::NO_FAULT_CODE`],
    /// else the cause bitmask.
    pub fn code(&self) -> i8 {
        match self {
            Decision::Pending => 0,
            Decision::NoFault => CauseSet::NO_FAULT_CODE,
            Decision::Causes(s) => s.0 as i8,
        }
    }
}

/// Step-2 report of one wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diagnosis {
    /// Probabilities of no fault, then each cause in table order (NaN where
    /// the method has no such hypothesis). For EMMAE "no fault" is the
    /// probability that this wheel is healthy (one minus the probability of
    /// the hypotheses that blame it).
    pub probabilities: [f64; BANK_SIZE],
    /// The most probable cause (`None`: no fault is most probable, or the
    /// method does not name causes).
    pub best: Option<Cause>,
    /// Causes still plausible.
    pub plausible: CauseSet,
    /// Probability of the decision (the plausible set's, or no fault's).
    pub probability: f64,
    /// Estimate of the best hypothesis' parameter in physical units (`K`
    /// N m/A, `b` N m s/rad, `c`, bias and EMMAE's torque N m); NaN if none.
    pub estimate: f64,
    /// Its standard deviation (from the filter covariance).
    pub estimate_std: f64,
    /// The decision.
    pub decision: Decision,
}

/// Health state of a wheel as step 1 sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WheelState {
    /// Not flagged.
    #[default]
    Healthy,
    /// Flagged as faulty, the fault showing in the data.
    Flagged,
    /// Still flagged, but the fault has stopped showing (command or speed
    /// quiet) and the wheel is not yet proven healthy.
    Held,
}

/// Per-wheel part of a report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelReport {
    /// Step-1 state.
    pub state: WheelState,
    /// Step-1 flag (`state != Healthy`).
    pub flagged: bool,
    /// Test statistic: MEMMAE's CUSUM `T` in noise floors (flag above
    /// `threshold`); EMMAE's probability of the hypotheses that blame this
    /// wheel.
    pub statistic: f64,
    /// The statistic's threshold (MEMMAE's `h`; EMMAE's detection probability).
    pub threshold: f64,
    /// Torque-gain estimate `κ` (1 healthy; NaN for EMMAE).
    pub kappa: f64,
    /// Unexplained torque `β`, N m (0 healthy; NaN for EMMAE).
    pub beta: f64,
    /// The wheel became flagged at this sample.
    pub flagged_now: bool,
    /// The wheel was cleared at this sample.
    pub cleared_now: bool,
    /// Step 2, while a bank runs for this wheel.
    pub diagnosis: Option<Diagnosis>,
    /// The decision changed to a new confident one at this sample.
    pub decided_now: bool,
}

impl WheelReport {
    /// A healthy wheel with nothing estimated.
    pub const HEALTHY: WheelReport = WheelReport {
        state: WheelState::Healthy,
        flagged: false,
        statistic: 0.0,
        threshold: f64::NAN,
        kappa: f64::NAN,
        beta: f64::NAN,
        flagged_now: false,
        cleared_now: false,
        diagnosis: None,
        decided_now: false,
    };
}

/// What an event says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventKind {
    /// The wheel became flagged.
    Flagged,
    /// The flagged wheel's fault stopped showing; the set holds the causes
    /// not yet ruled out (what excitation would have to show).
    Held(CauseSet),
    /// The fault shows again on a held wheel.
    Resumed,
    /// The wheel was cleared; the set holds the causes the data ruled out
    /// (empty where the method does not say).
    Cleared(CauseSet),
    /// A new confident decision (causes or no fault).
    Diagnosed(Decision),
    /// The episode's final diagnosis when the wheel clears: its last
    /// confident cause (a "no fault" decided after a cause, as the fault
    /// went away, does not replace it), or "no fault" if no cause was decided.
    Final(Decision),
}

/// One event of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// Wheel, 0-based.
    pub wheel: usize,
    /// What happened.
    pub kind: EventKind,
    /// Probability of a decision (NaN for flag and clear).
    pub probability: f64,
    /// Estimate of a decided cause (NaN otherwise).
    pub estimate: f64,
    /// Its standard deviation (NaN otherwise).
    pub estimate_std: f64,
}

/// One step's output, the same for every diagnoser and wheel count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Report {
    /// Sample time, s.
    pub t: f64,
    wheel_count: usize,
    wheels: [WheelReport; MAX_WHEELS],
    /// Fault mode: bit `i` set when wheel `i` (0-based) is flagged.
    pub mode: u32,
    fused: [f64; MAX_WHEELS + 3],
    /// EKF steps done at this sample.
    pub ekf_steps: u32,
    /// Whether this sample's measurement was missing (NaN) and skipped.
    pub skipped: bool,
    /// Whether the screen rejected a channel of this sample (then skipped).
    pub rejected: bool,
    /// Whether the estimators restarted at this sample after a gap.
    pub restarted: bool,
    events: [Event; MAX_EVENTS],
    event_count: usize,
    hypothesis_p: [f64; MAX_HYPOTHESES],
    hypothesis_count: usize,
}

impl Report {
    /// An empty report for `n` wheels (`n <= MAX_WHEELS`).
    pub fn new(n: usize) -> Self {
        Self {
            t: f64::NAN,
            wheel_count: n.min(MAX_WHEELS),
            wheels: [WheelReport::HEALTHY; MAX_WHEELS],
            mode: 0,
            fused: [f64::NAN; MAX_WHEELS + 3],
            ekf_steps: 0,
            skipped: false,
            rejected: false,
            restarted: false,
            events: [Event {
                wheel: 0,
                kind: EventKind::Flagged,
                probability: f64::NAN,
                estimate: f64::NAN,
                estimate_std: f64::NAN,
            }; MAX_EVENTS],
            event_count: 0,
            hypothesis_p: [f64::NAN; MAX_HYPOTHESES],
            hypothesis_count: 0,
        }
    }

    /// Starts the report of a new sample: clears the per-step fields.
    pub(crate) fn begin(&mut self, t: f64) {
        self.t = t;
        self.event_count = 0;
        self.ekf_steps = 0;
        self.mode = 0;
        // only the wheels in use (the others stay as `new` left them)
        for w in &mut self.wheels[..self.wheel_count] {
            *w = WheelReport::HEALTHY;
        }
    }

    /// Number of wheels.
    pub fn wheel_count(&self) -> usize {
        self.wheel_count
    }
    /// Per wheel, 0-based.
    pub fn wheels(&self) -> &[WheelReport] {
        &self.wheels[..self.wheel_count]
    }
    /// Mutable per-wheel reports.
    pub(crate) fn wheels_mut(&mut self) -> &mut [WheelReport] {
        &mut self.wheels[..self.wheel_count]
    }
    /// Fused state `[ω, W]` (eq. 18).
    pub fn fused_state(&self) -> &[f64] {
        &self.fused[..self.wheel_count + 3]
    }
    pub(crate) fn set_fused(&mut self, x: impl Iterator<Item = f64>) {
        for (o, v) in self.fused.iter_mut().zip(x) {
            *o = v;
        }
    }
    /// Probabilities of the method's always-running bank, in
    /// [`Diagnoser::hypotheses`] order (EMMAE; empty for MEMMAE).
    pub fn hypothesis_probabilities(&self) -> &[f64] {
        &self.hypothesis_p[..self.hypothesis_count]
    }
    pub(crate) fn set_hypothesis_probabilities(&mut self, p: &[f64]) {
        let n = p.len().min(MAX_HYPOTHESES);
        self.hypothesis_p[..n].copy_from_slice(&p[..n]);
        self.hypothesis_count = n;
    }
    /// Events of this step, in the order they happened.
    pub fn events(&self) -> &[Event] {
        &self.events[..self.event_count]
    }
    /// An event without a probability or estimate (flag, hold, clear).
    pub(crate) fn push_event(&mut self, wheel: usize, kind: EventKind) {
        self.push_decision(wheel, kind, f64::NAN, f64::NAN, f64::NAN);
    }
    /// An event with the decision's probability and estimate ± std.
    pub(crate) fn push_decision(
        &mut self,
        wheel: usize,
        kind: EventKind,
        p: f64,
        estimate: f64,
        estimate_std: f64,
    ) {
        if self.event_count < MAX_EVENTS {
            self.events[self.event_count] = Event {
                wheel,
                kind,
                probability: p,
                estimate,
                estimate_std,
            };
            self.event_count += 1;
        }
    }
    /// Sets `mode` and each wheel's `flagged` from the states.
    pub(crate) fn finish(&mut self) {
        let mut mode = 0;
        for (i, w) in self.wheels_mut().iter_mut().enumerate() {
            w.flagged = w.state != WheelState::Healthy;
            if w.flagged {
                mode |= 1 << i;
            }
        }
        self.mode = mode;
    }
}

/// What every fault detector / diagnoser does: one sample in, one
/// [`Report`] out. Object safe, so a binding or a flight loop can hold a
/// `Box<dyn Diagnoser>` of any method and wheel count.
pub trait Diagnoser {
    /// Number of wheels.
    fn wheel_count(&self) -> usize;
    /// One sample: time (s), measured body rate (rad/s), measured wheel
    /// speeds (rad/s, one per wheel) and the torque commands issued at `t`
    /// (N m, held over the next sample). NaN measurements mean "missing".
    fn step_slices(
        &mut self,
        t: f64,
        gyro: &[f64; 3],
        wheel_speed: &[f64],
        wheel_cmds: &[f64],
    ) -> Result<&Report>;
    /// The last report.
    fn report(&self) -> &Report;
    /// Samples skipped so far because a measurement was missing or rejected.
    fn skipped(&self) -> u64;
    /// What the measurement screen has rejected so far.
    fn screen_counts(&self) -> ScreenCounts;
    /// The hypotheses of the method's always-running bank, in probability
    /// order (EMMAE); empty for MEMMAE, whose per-wheel banks hold one
    /// filter per cause of the cause table.
    fn hypotheses(&self) -> &[Hypothesis];
}

/// The arguments of [`Diagnoser::step_slices`] as the typed vectors of an
/// `N`-wheel estimator, checking the slice lengths.
pub(crate) fn typed_inputs<const N: usize>(
    gyro: &[f64; 3],
    wheel_speed: &[f64],
    wheel_cmds: &[f64],
) -> Result<(Vector3<f64>, SVector<f64, N>, SVector<f64, N>)> {
    let fixed = |v: &[f64], what: &'static str| {
        if v.len() == N {
            Ok(SVector::<f64, N>::from_fn(|i, _| v[i]))
        } else {
            Err(Error::WrongLength {
                what,
                expected: N,
                got: v.len(),
            })
        }
    };
    Ok((
        Vector3::from(*gyro),
        fixed(wheel_speed, "wheel_speeds")?,
        fixed(wheel_cmds, "wheel_cmds")?,
    ))
}
