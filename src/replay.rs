//! Replaying recorded telemetry through a diagnoser with a checksum of every
//! output bit: the same code runs on the host and on a flight processor
//! (`embedded/`, the emulated Cortex-M4F), so equal event lines and equal
//! checksums prove the core computes the same numbers on both.
//!
//! A snippet is a flat `f64` array of rows `[t, wx, wy, wz, W1..WN,
//! u1..uN]` (s, rad/s, rad/s, N m; the command held over the next sample),
//! stored little-endian. [`detection_snippet`] (with `std`) makes one from
//! the simulator; [`Checksum`] folds every report into a 64-bit FNV-1a
//! hash; [`EventLine`] prints an event with integers and names only (no
//! float formatting, which a small target would have to link).

use core::fmt;

use nalgebra::{SVector, Vector3};

use crate::estimators::{CauseSet, Decision, Event, EventKind, Report, WheelState};

/// Width of one snippet row for `n` wheels.
pub const fn row_width(n: usize) -> usize {
    4 + 2 * n
}

/// One row of a little-endian snippet: time, gyro, wheel speeds, commands.
pub fn row<const N: usize>(
    bytes: &[u8],
    k: usize,
) -> (f64, Vector3<f64>, SVector<f64, N>, SVector<f64, N>) {
    let w = row_width(N);
    let at = |j: usize| {
        let i = (k * w + j) * 8;
        let mut b = [0u8; 8];
        b.copy_from_slice(&bytes[i..i + 8]);
        f64::from_le_bytes(b)
    };
    (
        at(0),
        Vector3::new(at(1), at(2), at(3)),
        SVector::from_fn(|i, _| at(4 + i)),
        SVector::from_fn(|i, _| at(4 + N + i)),
    )
}

/// Rows in a snippet of `bytes` for `n` wheels.
pub fn rows(bytes: &[u8], n: usize) -> usize {
    bytes.len() / (8 * row_width(n))
}

/// FNV-1a (64-bit) over the bits of every number of every report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Checksum(u64);

impl Default for Checksum {
    fn default() -> Self {
        Self::new()
    }
}

impl Checksum {
    /// The FNV-1a offset basis.
    pub const fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    /// The hash so far.
    pub fn value(&self) -> u64 {
        self.0
    }

    fn u64(&mut self, x: u64) {
        for b in x.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    fn f64(&mut self, x: f64) {
        // every NaN hashes alike: its payload is not a result
        self.u64(if x.is_nan() {
            0x7ff8_0000_0000_0000
        } else {
            x.to_bits()
        });
    }

    fn decision(&mut self, d: Decision) {
        self.u64(match d {
            Decision::Pending => 0,
            Decision::NoFault => 1,
            Decision::Causes(set) => 2 + u64::from(set.0),
        });
    }

    /// Folds one report in: time, mode, per-wheel state, statistics,
    /// estimates and diagnoses, events, fused state, hypothesis probabilities.
    pub fn report(&mut self, r: &Report) {
        self.f64(r.t);
        self.u64(u64::from(r.mode));
        self.u64(u64::from(r.ekf_steps));
        self.u64(u64::from(r.skipped) | u64::from(r.rejected) << 1 | u64::from(r.restarted) << 2);
        for w in r.wheels() {
            self.u64(match w.state {
                WheelState::Healthy => 0,
                WheelState::Flagged => 1,
                WheelState::Held => 2,
            });
            for x in [w.statistic, w.threshold, w.kappa, w.beta] {
                self.f64(x);
            }
            if let Some(d) = w.diagnosis {
                for x in d.probabilities {
                    self.f64(x);
                }
                self.f64(d.probability);
                self.f64(d.estimate);
                self.f64(d.estimate_std);
                self.decision(d.decision);
            }
        }
        for e in r.events() {
            self.u64(e.wheel as u64);
            self.u64(kind_code(&e.kind));
            self.f64(e.probability);
            self.f64(e.estimate);
            self.f64(e.estimate_std);
        }
        for &x in r.fused_state() {
            self.f64(x);
        }
        for &x in r.hypothesis_probabilities() {
            self.f64(x);
        }
    }
}

fn kind_code(kind: &EventKind) -> u64 {
    let set = |s: &CauseSet| u64::from(s.0);
    match kind {
        EventKind::Flagged => 0,
        EventKind::Held(s) => 0x100 | set(s),
        EventKind::Resumed => 0x200,
        EventKind::Cleared(s) => 0x300 | set(s),
        EventKind::Diagnosed(d) => 0x400 | decision_code(d),
        EventKind::Final(d) => 0x500 | decision_code(d),
    }
}

fn decision_code(d: &Decision) -> u64 {
    match d {
        Decision::Pending => 0,
        Decision::NoFault => 0x80,
        Decision::Causes(s) => u64::from(s.0),
    }
}

/// An event as one line of text with integers and names only:
/// `event 15300 ms RW1 diagnosed K|bias`.
#[derive(Debug, Clone, Copy)]
pub struct EventLine<'a> {
    /// Sample time, s (printed in whole milliseconds).
    pub t: f64,
    /// The event.
    pub event: &'a Event,
}

impl fmt::Display for EventLine<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // whole milliseconds without float formatting
        let ms = (self.t * 1000.0 + 0.5) as u64;
        write!(f, "event {ms} ms RW{} ", self.event.wheel + 1)?;
        let causes = |f: &mut fmt::Formatter<'_>, s: &CauseSet| {
            for (i, c) in s.iter().enumerate() {
                f.write_str(if i == 0 { "" } else { "|" })?;
                f.write_str(c.letter())?;
            }
            Ok(())
        };
        let decision = |f: &mut fmt::Formatter<'_>, d: &Decision| match d {
            Decision::Pending => f.write_str("pending"),
            Decision::NoFault => f.write_str("none"),
            Decision::Causes(s) => causes(f, s),
        };
        match &self.event.kind {
            EventKind::Flagged => f.write_str("flagged"),
            EventKind::Resumed => f.write_str("resumed"),
            EventKind::Held(s) => {
                f.write_str("held ")?;
                causes(f, s)
            }
            EventKind::Cleared(s) => {
                f.write_str("cleared ")?;
                causes(f, s)
            }
            EventKind::Diagnosed(d) => {
                f.write_str("diagnosed ")?;
                decision(f, d)
            }
            EventKind::Final(d) => {
                f.write_str("final ")?;
                decision(f, d)
            }
        }
    }
}

/// The detection scenario's first `seconds` on `spacecraft` (the
/// sinusoidal maneuver; RW1 dead from 15 to 30 s, RW1 and RW2 from 45 to
/// 60 s; seed 0) as a little-endian snippet.
#[cfg(feature = "std")]
pub fn detection_snippet<const N: usize>(
    spacecraft: crate::models::Spacecraft<N>,
    seconds: f64,
) -> std::vec::Vec<u8> {
    use crate::models::FaultKind;
    use crate::sim::Fault;

    let dead = |wheel, onset, end| Fault {
        wheel,
        kind: FaultKind::Dead,
        onset,
        end: Some(end),
    };
    let faults = std::vec![
        dead(0, 15.0, 30.0),
        dead(0, 45.0, 60.0),
        dead(1, 45.0, 60.0)
    ];
    sinusoidal_snippet(spacecraft, faults, seconds)
}

/// The sinusoidal maneuver's first `seconds` on `spacecraft` with RW1's
/// Coulomb friction raised to 0.03 N m from 10 s on (seed 0): a wheel
/// that crosses zero speed under a large Coulomb level, where the cause
/// filters' stiff path runs.
#[cfg(feature = "std")]
pub fn coulomb_snippet<const N: usize>(
    spacecraft: crate::models::Spacecraft<N>,
    seconds: f64,
) -> std::vec::Vec<u8> {
    use crate::models::FaultKind;
    use crate::sim::Fault;

    let faults = std::vec![Fault {
        wheel: 0,
        kind: FaultKind::Coulomb(0.03),
        onset: 10.0,
        end: None,
    }];
    sinusoidal_snippet(spacecraft, faults, seconds)
}

#[cfg(feature = "std")]
fn sinusoidal_snippet<const N: usize>(
    spacecraft: crate::models::Spacecraft<N>,
    faults: std::vec::Vec<crate::sim::Fault>,
    seconds: f64,
) -> std::vec::Vec<u8> {
    use crate::sim::{ClosedLoop, Maneuver, SimConfig, Simulator};

    let sim = Simulator::new(spacecraft, SimConfig::default(), faults)
        .expect("a valid spacecraft and faults on its wheels");
    let mut lp = ClosedLoop::with_default_gains(sim, Maneuver::sinusoidal_default());
    let samples = (seconds / SimConfig::default().sensors.dt).round() as usize + 1;
    let mut out = std::vec::Vec::with_capacity(samples * row_width(N) * 8);
    lp.run(samples, |s| {
        let m = &s.measurement;
        let values = [m.t]
            .into_iter()
            .chain(m.gyro.iter().copied())
            .chain(m.wheel_speed.iter().copied())
            .chain(s.cmd.iter().copied());
        for x in values {
            out.extend_from_slice(&x.to_le_bytes());
        }
    });
    out
}
