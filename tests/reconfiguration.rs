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
