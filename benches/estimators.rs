//! Criterion benches of one `step()` of each estimator and of the simulator
//! (quick numbers for the estimation issue; the benchmarks issue extends
//! them to N = 4, 6, 8). Run: `cargo bench --bench estimators`.

use criterion::{criterion_group, criterion_main, Criterion};
use memmae::estimators::{Emmae3, EmmaeConfig, EmmaeFull3, Memmae3, MemmaeConfig};
use memmae::models::{FaultKind, Spacecraft};
use memmae::sim::{ClosedLoop, Fault, Maneuver, Sample, SimConfig, Simulator};
use nalgebra::{SVector, Vector3};
use std::hint::black_box;
use std::time::{Duration, Instant};

fn samples(faults: Vec<Fault>) -> Vec<Sample<3>> {
    let sim = Simulator::new(Spacecraft::reference(), SimConfig::default(), faults).unwrap();
    let mut lp = ClosedLoop::with_default_gains(sim, Maneuver::sinusoidal_default());
    let mut out = Vec::new();
    lp.run(1501, |s| out.push(*s));
    out
}

const WARM: usize = 100;

fn warm(samples: &[Sample<3>]) -> Memmae3 {
    let mut m = Memmae3::new(Spacecraft::reference(), MemmaeConfig::default()).unwrap();
    for s in &samples[..WARM] {
        m.step(
            s.measurement.t,
            &s.measurement.gyro,
            &s.measurement.wheel_speed,
            &s.cmd,
        )
        .unwrap();
    }
    m
}

fn bench(c: &mut Criterion) {
    let nominal = samples(vec![]);
    let faulty = samples(vec![Fault {
        wheel: 0,
        kind: FaultKind::Dead,
        onset: 0.0,
        end: None,
    }]);

    // Nominal: a healthy wheel set at rest (no bank runs; the cost does not
    // depend on the values).
    c.bench_function("memmae3 step nominal", |b| {
        let mut m = Memmae3::new(Spacecraft::reference(), MemmaeConfig::default()).unwrap();
        let (g, w, u) = (
            Vector3::zeros(),
            SVector::from([10.0, -5.0, 3.0]),
            SVector::zeros(),
        );
        let mut k = 0u64;
        b.iter(|| {
            k += 1;
            black_box(m.step(k as f64 * 0.1, &g, &w, &u).unwrap())
        })
    });
    // One wheel flagged: RW1 dead from t = 0; only the step calls are timed,
    // and the estimator is rebuilt (untimed) when the recorded run wraps.
    c.bench_function("memmae3 step one wheel flagged", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut m = warm(&faulty);
            let mut k = WARM;
            for _ in 0..iters {
                if k == faulty.len() {
                    m = warm(&faulty);
                    k = WARM;
                }
                let s = &faulty[k];
                k += 1;
                let t0 = Instant::now();
                let o = m
                    .step(
                        s.measurement.t,
                        &s.measurement.gyro,
                        &s.measurement.wheel_speed,
                        &s.cmd,
                    )
                    .unwrap();
                total += t0.elapsed();
                assert_eq!(black_box(o).ekf_steps, 5);
            }
            total
        })
    });
    c.bench_function("emmae3 step (4 filters)", |b| {
        let mut e = Emmae3::new(Spacecraft::reference(), EmmaeConfig::default()).unwrap();
        let mut k = 0usize;
        b.iter(|| {
            let s = &nominal[k % nominal.len()];
            let t = k as f64 * 0.1;
            k += 1;
            black_box(
                e.step(t, &s.measurement.gyro, &s.measurement.wheel_speed, &s.cmd)
                    .unwrap(),
            );
        })
    });
    c.bench_function("emmae3 full step (13 filters)", |b| {
        let mut e = EmmaeFull3::new(Spacecraft::reference(), EmmaeConfig::default()).unwrap();
        let mut k = 0usize;
        b.iter(|| {
            let s = &nominal[k % nominal.len()];
            let t = k as f64 * 0.1;
            k += 1;
            black_box(
                e.step(t, &s.measurement.gyro, &s.measurement.wheel_speed, &s.cmd)
                    .unwrap(),
            );
        })
    });
    c.bench_function("simulator control step (10 RK4 sub-steps)", |b| {
        let sim = Simulator::new(Spacecraft::reference(), SimConfig::default(), vec![]).unwrap();
        let mut lp = ClosedLoop::with_default_gains(sim, Maneuver::sinusoidal_default());
        b.iter(|| black_box(lp.step(None)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
