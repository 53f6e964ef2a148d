//! Zero heap allocations per `step()` (counting global allocator). The
//! count is per thread, so the test harness's own threads (output capture,
//! other tests) cannot make it flaky.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use memmae::estimators::{Emmae3, EmmaeConfig, EmmaeFull3, Memmae3, MemmaeConfig};
use memmae::models::{FaultKind, Spacecraft};
use memmae::sim::{ClosedLoop, Fault, Maneuver, SimConfig, Simulator};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn estimator_steps_do_not_allocate() {
    let faults = vec![
        Fault {
            wheel: 0,
            kind: FaultKind::Dead,
            onset: 5.0,
            end: Some(12.0),
        },
        Fault {
            wheel: 1,
            kind: FaultKind::Bias(0.02),
            onset: 8.0,
            end: Some(15.0),
        },
    ];
    let sim = Simulator::new(Spacecraft::reference(), SimConfig::default(), faults).unwrap();
    let mut lp = ClosedLoop::with_default_gains(sim, Maneuver::sinusoidal_default());
    let mut samples = Vec::with_capacity(201);
    lp.run(201, |s| samples.push(*s));

    let mut m = Memmae3::new(Spacecraft::reference(), MemmaeConfig::default()).unwrap();
    let mut e = Emmae3::new(Spacecraft::reference(), EmmaeConfig::default()).unwrap();
    let mut f = EmmaeFull3::new(Spacecraft::reference(), EmmaeConfig::default()).unwrap();
    let before = allocations();
    let mut banks = 0;
    for s in &samples {
        let (t, g, w, c) = (
            s.measurement.t,
            &s.measurement.gyro,
            &s.measurement.wheel_speed,
            &s.cmd,
        );
        let o = m.step(t, g, w, c).unwrap();
        banks += o.ekf_steps;
        e.step(t, g, w, c).unwrap();
        f.step(t, g, w, c).unwrap();
    }
    let after = allocations();
    assert!(banks > 0, "the run must exercise the cause banks");
    // the recovery step, with the set changing and not
    let sc = Spacecraft::reference();
    let mut r = memmae::sim::Reconfiguration::new(&sc);
    let mut m = Memmae3::new(Spacecraft::reference(), MemmaeConfig::default()).unwrap();
    let before_r = allocations();
    for s in &samples {
        let o = m
            .step(
                s.measurement.t,
                &s.measurement.gyro,
                &s.measurement.wheel_speed,
                &s.cmd,
            )
            .unwrap();
        r.update(&sc, o);
        let tau = nalgebra::Vector3::new(1e-3, -2e-3, 5e-4);
        std::hint::black_box(r.command(&sc, &tau, &s.measurement.wheel_speed));
    }
    let mut want = [memmae::sim::WheelAction::Nominal; 3];
    want[0] = memmae::sim::WheelAction::Excluded;
    r.apply(&sc, want);
    assert_eq!(
        allocations() - before_r,
        0,
        "heap allocations in the recovery step"
    );
    assert_eq!(after - before, 0, "heap allocations during step()");
    // the counter itself works
    let v = std::hint::black_box(vec![1u8; 16]);
    assert!(allocations() > after && v.len() == 16);
}
