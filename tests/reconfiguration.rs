//! Recovery from the diagnoser's own reports (issue: close the loop): a
//! dead wheel is taken out once decided and restored when it clears, a
//! healthy run never changes the allocation, and the step allocates nothing.

use memmae::estimators::{Memmae3, Memmae4, MemmaeConfig};
use memmae::models::FaultKind;
use memmae::sim::{Maneuver, Reconfiguration, WheelAction};

mod support;

#[test]
fn a_decided_dead_wheel_is_taken_out_and_restored_at_its_clear() {
    let s = support::reference(
        Maneuver::sinusoidal_default(),
        vec![support::fault(0, FaultKind::Dead, 20.0, Some(40.0))],
        80.0,
        2,
    );
    let sc = memmae::models::Spacecraft::reference();
    let mut m = Memmae3::new(sc.clone(), MemmaeConfig::default()).unwrap();
    let mut r = Reconfiguration::new(&sc);
    let mut excluded = Vec::new();
    for x in &s {
        let rep = support::step(&mut m, x);
        r.update(&sc, rep);
        excluded.push((x.measurement.t, r.actions()[0] == WheelAction::Excluded));
    }
    let first = excluded.iter().find(|e| e.1).map(|e| e.0).unwrap();
    let last = excluded.iter().rev().find(|e| e.1).map(|e| e.0).unwrap();
    assert!((20.0..22.0).contains(&first), "excluded at {first}");
    assert!((40.0..45.0).contains(&last), "restored after {last}");
    assert_eq!(r.actions(), &[WheelAction::Nominal; 3]);
    assert_eq!(r.changes(), 2);
}

#[test]
fn a_healthy_run_never_changes_the_allocation() {
    let s = support::samples::<4>(&[], 3000);
    let sc = support::spacecraft::<4>();
    let mut m = Memmae4::new(sc.clone(), MemmaeConfig::default()).unwrap();
    let mut r = Reconfiguration::new(&sc);
    for x in &s {
        let rep = support::step(&mut m, x);
        assert!(!r.update(&sc, rep));
    }
    assert_eq!(r.changes(), 0);
    assert_eq!(r.allocation(), sc.distribution());
}

/// Settle time (s from the start) to `tol_deg`, and the peak error after
/// `from` s, of a closed loop flown for `seconds`.
fn fly(
    fdir: bool,
    faults: Vec<memmae::sim::Fault>,
    seconds: f64,
    force: Option<[WheelAction; 4]>,
) -> (Option<f64>, f64, u64) {
    use memmae::math::{quat_angle_between, quat_from_euler321};
    use memmae::sim::{ClosedLoop, SimConfig, Simulator};
    let sc = support::spacecraft::<4>();
    let sim = Simulator::new(sc.clone(), SimConfig::default(), faults).unwrap();
    let target = Maneuver::Target {
        euler_deg: [60.0, 40.0, 80.0],
    };
    let mut lp = ClosedLoop::with_default_gains(sim, target);
    if fdir {
        let m = Memmae4::new(sc.clone(), MemmaeConfig::default()).unwrap();
        lp = lp.with_fdir(Box::new(m));
    }
    if let Some(a) = force {
        assert!(lp.force_actions(a));
    }
    let q_ref = quat_from_euler321(60f64.to_radians(), 40f64.to_radians(), 80f64.to_radians());
    let mut settled: Option<f64> = None;
    let mut peak: f64 = 0.0;
    let n = (seconds / 0.1).round() as usize;
    for _ in 0..n {
        let s = lp.step(None);
        let err = quat_angle_between(&s.truth.q, &q_ref).to_degrees();
        if err > 0.5 {
            settled = None;
        } else if settled.is_none() {
            settled = Some(s.measurement.t);
        }
        if s.measurement.t >= 8.0 {
            peak = peak.max(err);
        }
    }
    let changes = lp.fdir().map_or(0, |f| f.recovery().changes());
    (settled, peak, changes)
}

#[test]
fn a_wheel_dead_mid_slew_is_taken_out_and_the_pyramid_settles() {
    let dead = || vec![support::fault(0, FaultKind::Dead, 8.0, None)];
    let (healthy, _, c0) = fly(true, vec![], 120.0, None);
    let (with, peak_with, c1) = fly(true, dead(), 120.0, None);
    let (without, peak_without, _) = fly(false, dead(), 120.0, None);
    println!("settle: healthy {healthy:?}, with FDIR {with:?}, without {without:?}; peak after the fault {peak_with:.2} vs {peak_without:.2} deg");
    assert_eq!(c0, 0, "no reconfiguration on the healthy slew");
    assert_eq!(c1, 1, "one reconfiguration: RW1 out");
    let (h, w) = (healthy.unwrap(), with.unwrap());
    assert!(w <= 1.3 * h, "settles at {w} s, healthy {h} s");
    // without recovery the allocation keeps commanding the dead wheel
    assert!(without.is_none_or(|t| t > w), "without FDIR {without:?}");
}

#[test]
fn a_forced_false_isolation_keeps_three_axis_pointing_on_the_pyramid() {
    let mut force = [WheelAction::Nominal; 4];
    force[2] = WheelAction::Excluded;
    let (healthy, _, _) = fly(false, vec![], 120.0, None);
    let (forced, peak, changes) = fly(true, vec![], 120.0, Some(force));
    println!("settle: healthy {healthy:?}, RW3 wrongly out {forced:?}, peak {peak:.2} deg");
    // the forced exclusion stays (the reports of a healthy RW3 do not undo
    // a ground command) and three wheels still point the spacecraft
    assert_eq!(changes, 1);
    assert!(forced.unwrap() <= 1.3 * healthy.unwrap());
}
