//! Defective telemetry through the estimators: wild samples, stuck sensors
//! and gaps (issue: robust to real telemetry). Each defect is injected into
//! simulated data; the estimators must give the clean run's flags, keep
//! every state finite, and count what they rejected.

use memmae::estimators::{Diagnoser, Emmae3, EmmaeConfig, Memmae3, MemmaeConfig, Report};
use memmae::models::{FaultKind, Spacecraft};
use memmae::sim::{Maneuver, Sample};

mod support;

fn memmae() -> Memmae3 {
    Memmae3::new(Spacecraft::reference(), MemmaeConfig::default()).unwrap()
}

fn emmae() -> Emmae3 {
    Emmae3::new(Spacecraft::reference(), EmmaeConfig::default()).unwrap()
}

/// Flag times per wheel (rounded to the sample).
fn flags(out: &[Report]) -> Vec<(usize, i64)> {
    out.iter()
        .flat_map(|o| {
            (0..3)
                .filter(|&i| o.wheels()[i].flagged_now)
                .map(move |i| (i + 1, (o.t * 10.0).round() as i64))
        })
        .collect()
}

fn dead_then_bias() -> Vec<Sample<3>> {
    support::reference(
        Maneuver::sinusoidal_default(),
        vec![
            support::fault(0, FaultKind::Dead, 20.0, Some(35.0)),
            support::fault(1, FaultKind::Bias(0.02), 50.0, Some(65.0)),
        ],
        80.0,
        3,
    )
}

#[test]
fn a_wild_sample_is_rejected_and_changes_nothing_else() {
    let clean = dead_then_bias();
    let expected = flags(&support::run(&mut memmae(), &clean));
    assert!(expected.len() >= 2, "{expected:?}");
    for wild in [1e308, 1e50, 1e300, -1e3, 50.0] {
        for channel in 0..6 {
            let mut s = clean.clone();
            if channel < 3 {
                s[10].measurement.gyro[channel] = wild * 1e-3;
            } else {
                s[10].measurement.wheel_speed[channel - 3] += wild;
            }
            let mut m = memmae();
            let out = support::run(&mut m, &s);
            assert_eq!(flags(&out), expected, "{wild} in channel {channel}");
            assert!(out[10].rejected && out[10].skipped && !out[11].skipped);
            assert!(out
                .iter()
                .all(|o| o.wheels().iter().all(|w| w.statistic.is_finite())));
            let c = m.screen_counts();
            assert_eq!(c.rejected_samples, 1, "{wild} in channel {channel}");
            assert_eq!(c.out_of_range + c.jumps, 1);
        }
    }
}

#[test]
fn a_stuck_sensor_is_rejected_until_it_moves() {
    let clean = dead_then_bias();
    let expected = flags(&support::run(&mut memmae(), &clean));
    let mut s = clean.clone();
    // RW3's tachometer frozen for 4 s while the wheel moves
    let frozen = s[100].measurement.wheel_speed[2];
    for x in &mut s[100..140] {
        x.measurement.wheel_speed[2] = frozen;
    }
    let mut m = memmae();
    let out = support::run(&mut m, &s);
    assert_eq!(flags(&out), expected);
    assert_eq!(m.screen_counts().stuck, 39);
    assert!(!out[100].skipped && out[101].skipped && out[139].skipped && !out[140].skipped);
}

#[test]
fn after_a_gap_the_estimators_restart_without_alarm_or_abort() {
    // healthy, then a fault bank running across a 600 s gap
    let healthy = support::reference(Maneuver::sinusoidal_default(), vec![], 700.0, 4);
    for gap in [10.0, 30.0, 600.0] {
        let s: Vec<_> = healthy
            .iter()
            .filter(|x| x.measurement.t < 40.0 || x.measurement.t >= 40.0 + gap)
            .copied()
            .collect();
        let mut m = memmae();
        let out = support::run(&mut m, &s);
        assert!(out.iter().all(|o| o.mode == 0), "gap {gap}: false alarm");
        assert_eq!(m.screen_counts().restarts, 1);
        let mut e = emmae();
        let out = support::run(&mut e, &s);
        assert!(
            out.iter().all(|o| o.mode == 0),
            "EMMAE gap {gap}: false alarm"
        );
    }
    let faulty = support::reference(
        Maneuver::sinusoidal_default(),
        vec![support::fault(0, FaultKind::Dead, 15.0, None)],
        700.0,
        4,
    );
    let s: Vec<_> = faulty
        .iter()
        .filter(|x| x.measurement.t < 25.0 || x.measurement.t >= 625.0)
        .copied()
        .collect();
    for d in [&mut memmae() as &mut dyn Diagnoser, &mut emmae()] {
        let out = support::run(d, &s);
        let restart = out.iter().position(|o| o.restarted).unwrap();
        assert_eq!(out[restart].t.round(), 625.0);
        // the fault is still there after the gap and still flagged at the end
        assert!(out[restart - 1].wheels()[0].flagged);
        assert!(out.last().unwrap().wheels()[0].flagged);
    }
}
