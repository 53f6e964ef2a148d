//! One test body run over every diagnoser through the `Diagnoser` trait
//! (MEMMAE, EMMAE, full-diagnostic EMMAE; 3 and 4 wheels): the report is
//! consistent with itself, events match the flag transitions, the fused
//! state tracks the truth, missing samples are skipped, and bad arguments
//! are errors.

use memmae::estimators::{
    Diagnoser, Emmae, EmmaeConfig, EventKind, Memmae, MemmaeConfig, WheelState,
};
use memmae::models::FaultKind;
use memmae::sim::{Maneuver, Sample};
use memmae::Error;

mod support;

fn check_contract<const N: usize>(name: &str, d: &mut dyn Diagnoser, s: &[Sample<N>]) {
    assert_eq!(d.wheel_count(), N, "{name}");
    let mut flagged = [false; N];
    let mut ever = [false; N];
    let mut skipped = 0;
    for (k, x) in s.iter().enumerate() {
        let mut x = *x;
        if k % 97 == 50 {
            x.measurement.wheel_speed[0] = f64::NAN;
            skipped += 1;
        }
        let r = *support::step(d, &x);
        assert_eq!(r.t, x.measurement.t);
        assert_eq!(r.wheel_count(), N);
        assert_eq!(r.skipped, x.measurement.wheel_speed[0].is_nan(), "{name}");
        let mut mode = 0;
        for (i, w) in r.wheels().iter().enumerate() {
            assert_eq!(w.flagged, w.state != WheelState::Healthy, "{name}");
            if w.flagged {
                mode |= 1 << i;
                ever[i] = true;
            }
            assert_eq!(w.flagged_now, w.flagged && !flagged[i], "{name} t={}", r.t);
            assert_eq!(w.cleared_now, !w.flagged && flagged[i], "{name} t={}", r.t);
            flagged[i] = w.flagged;
            if let Some(dg) = w.diagnosis {
                let p: Vec<f64> = dg
                    .probabilities
                    .iter()
                    .copied()
                    .filter(|v| !v.is_nan())
                    .collect();
                assert!(
                    p.iter().all(|v| (0.0..=1.0 + 1e-6).contains(v)),
                    "{name}: {p:?}"
                );
            }
        }
        assert_eq!(r.mode, mode, "{name}");
        let hp = r.hypothesis_probabilities();
        if !hp.is_empty() {
            // to the rounding of the filters' scalar (f64, or f32 with `f32-filters`)
            let tol = 1e-12_f64.max(16.0 * memmae::estimators::real::EPSILON);
            assert!((hp.iter().sum::<f64>() - 1.0).abs() < tol, "{name}");
        }
        for e in r.events() {
            let w = &r.wheels()[e.wheel];
            match e.kind {
                EventKind::Flagged => assert!(w.flagged_now),
                EventKind::Cleared(_) => assert!(w.cleared_now && !w.flagged),
                EventKind::Held(set) => {
                    assert!(w.state == WheelState::Held && !set.is_empty(), "{name}")
                }
                EventKind::Resumed => assert!(w.state == WheelState::Flagged, "{name}"),
                EventKind::Final(_) => assert!(w.cleared_now, "{name}"),
                EventKind::Diagnosed(_) => assert!(w.decided_now && w.diagnosis.is_some()),
            }
        }
        // the fused body rate follows the truth within a few gyro sigmas
        if k > 20 {
            for j in 0..3 {
                let err = (r.fused_state()[j] - x.truth.w[j]).abs();
                assert!(err < 2e-4, "{name} t={}: fused rate error {err}", r.t);
            }
        }
    }
    assert!(ever[1], "{name}: the dead RW2 was never flagged");
    assert_eq!(d.skipped(), skipped, "{name}");
    let g = [0.0; 3];
    let err = d.step_slices(1e9, &g, &[0.0; 2], &[0.0; N]).unwrap_err();
    assert!(
        matches!(err, Error::WrongLength { expected, got: 2, .. } if expected == N),
        "{name}"
    );
    let err = d.step_slices(0.0, &g, &[0.0; N], &[0.0; N]).unwrap_err();
    assert!(matches!(err, Error::NonIncreasingTime { .. }), "{name}");
}

#[test]
fn every_diagnoser_keeps_the_report_contract() {
    let faults = vec![support::fault(1, FaultKind::Dead, 20.0, Some(35.0))];
    let s3 = support::simulate_with(
        memmae::models::Spacecraft::reference(),
        Maneuver::sinusoidal_default(),
        faults.clone(),
        450,
        5,
        [0.0; 3],
    );
    let s4 = support::simulate_with(
        memmae::models::Spacecraft::pyramid4(),
        Maneuver::sinusoidal_default(),
        faults,
        450,
        5,
        [0.0; 4],
    );
    let (m, e) = (MemmaeConfig::default(), EmmaeConfig::default());
    let sc3 = memmae::models::Spacecraft::reference;
    let sc4 = memmae::models::Spacecraft::pyramid4;
    let mut three: Vec<(&str, Box<dyn Diagnoser>)> = vec![
        (
            "memmae",
            Box::new(Memmae::<3, 7, 6>::new(sc3(), m).unwrap()),
        ),
        (
            "emmae",
            Box::new(Emmae::<3, 7, 6, 4>::new(sc3(), e).unwrap()),
        ),
        (
            "emmae-full",
            Box::new(Emmae::<3, 7, 6, 13>::new(sc3(), e).unwrap()),
        ),
    ];
    for (name, d) in &mut three {
        check_contract(name, d.as_mut(), &s3);
    }
    let mut four: Vec<(&str, Box<dyn Diagnoser>)> = vec![
        (
            "memmae4",
            Box::new(Memmae::<4, 8, 7>::new(sc4(), m).unwrap()),
        ),
        (
            "emmae4",
            Box::new(Emmae::<4, 8, 7, 5>::new(sc4(), e).unwrap()),
        ),
        (
            "emmae-full4",
            Box::new(Emmae::<4, 8, 7, 17>::new(sc4(), e).unwrap()),
        ),
    ];
    for (name, d) in &mut four {
        check_contract(name, d.as_mut(), &s4);
    }
}
