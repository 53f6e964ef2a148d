//! Criterion benches of one `step()` of each estimator and of the simulator,
//! for N = 3, 4, 6 and 8 wheels, so the growth of cost with N is visible.
//! Run: `cargo bench --bench estimators` (see BENCHMARKS.md).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use memmae::estimators::real::{real, Real};
use memmae::estimators::{
    BankConfig, Cause, Ekf, Emmae, EmmaeConfig, FilterModel, Hypothesis, Memmae, MemmaeConfig, Rls,
};
use memmae::models::WheelHealth;
use memmae::sim::{ClosedLoop, Maneuver, SimConfig, Simulator};
use nalgebra::{SMatrix, SVector, Vector2};
use std::hint::black_box;
use std::time::{Duration, Instant};

#[path = "../tests/support/mod.rs"]
mod support;
use support::{samples, simulate_with, spacecraft};

const WARM: usize = 50;

/// Times only `step` calls on recorded samples: the samples after the
/// warm-up in one timed stretch per estimator, rebuilding (untimed) the
/// estimator when the recording runs out, so time never goes backwards.
/// (A clock read around every step would add its own ~30 ns to each.)
fn timed_steps<E, R>(
    iters: u64,
    len: usize,
    mut build: impl FnMut() -> E,
    mut step: impl FnMut(&mut E, usize) -> R,
) -> Duration {
    let mut total = Duration::ZERO;
    let mut left = iters;
    while left > 0 {
        let mut e = build();
        for k in 0..WARM {
            black_box(step(&mut e, k));
        }
        let n = left.min((len - WARM) as u64) as usize;
        let t0 = Instant::now();
        for k in WARM..WARM + n {
            black_box(step(&mut e, k));
        }
        total += t0.elapsed();
        left -= n as u64;
    }
    total
}

macro_rules! bench_wheels {
    ($c:expr, $n:literal, $ss:literal, $os:literal, $h:literal, $hf:literal) => {{
        let c: &mut Criterion = $c;
        let sc = spacecraft::<$n>();
        let nominal = samples::<$n>(&[], 600);
        let one = samples::<$n>(&[0], 600);
        let two = samples::<$n>(&[0, 1], 600);
        // the wheels biased to +-150 rad/s, as flight wheels are: the
        // prediction's linearized path (from rest: RK4 and the stiff path)
        let spinning = simulate_with(
            spacecraft::<$n>(),
            Maneuver::sinusoidal_default(),
            vec![],
            600,
            0,
            core::array::from_fn(|i| if i % 2 == 0 { 150.0 } else { -150.0 }),
        );

        // one augmented EKF predict + update (the viscous hypothesis on RW1)
        for (label, data) in [("from rest", &nominal), ("spinning", &spinning)] {
            c.bench_with_input(
                BenchmarkId::new(
                    "ekf predict+update",
                    format!("N={} state={} obs={} {label}", $n, $ss, $os),
                ),
                &$n,
                |b, _| {
                    let base: [WheelHealth; $n] =
                        core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
                    let model = FilterModel {
                        sc: &sc,
                        base: &base,
                        hypothesis: Hypothesis::Cause {
                            wheel: 0,
                            cause: Cause::Viscous,
                        },
                    };
                    // in the filters' scalar (f64, or f32 with `f32-filters`)
                    let q = SVector::<Real, $ss>::from_element(1e-8);
                    let r =
                        SVector::<Real, $os>::from_fn(|i, _| if i < 3 { 1e-10 } else { 2.5e-3 });
                    let substeps = BankConfig::default().substeps;
                    // the filter starts where the first sample says (a filter
                    // tracks the measured state; starting it at rest would time
                    // the stiff path of friction at zero speed instead)
                    let start = || {
                        let m = &data[0].measurement;
                        let mut x = SVector::<Real, $ss>::zeros();
                        for (i, v) in m.gyro.iter().chain(m.wheel_speed.iter()).enumerate() {
                            x[i] = real(*v);
                        }
                        x[$ss - 1] = real(sc.wheels()[0].viscous);
                        Ekf::<$ss, $os>::new(x, SMatrix::identity() * 1e-3)
                    };
                    let mut k = 0usize;
                    let mut ekf = start();
                    b.iter(|| {
                        let s = &data[k % data.len()];
                        k += 1;
                        if k % data.len() == 0 {
                            ekf = start();
                        }
                        let (xn, f) = model.propagate(&ekf.x, &s.cmd.cast(), 0.1, substeps);
                        ekf.predict_diagonal(xn, &f, &q);
                        let z = SVector::<Real, $os>::from_iterator(
                            s.measurement
                                .gyro
                                .iter()
                                .chain(s.measurement.wheel_speed.iter())
                                .map(|v| real(*v)),
                        );
                        black_box(ekf.update_leading(&z, &r).unwrap());
                    })
                },
            );
        }
        let cfg = MemmaeConfig::default();
        for (label, data) in [
            ("nominal", &nominal),
            ("one flagged", &one),
            ("two flagged", &two),
        ] {
            c.bench_with_input(
                BenchmarkId::new(format!("memmae step {label}"), format!("N={}", $n)),
                &$n,
                |b, _| {
                    b.iter_custom(|iters| {
                        timed_steps(
                            iters,
                            data.len(),
                            || Memmae::<$n, $ss, $os>::new(sc.clone(), cfg).unwrap(),
                            |m, k| support::step(m, &data[k]).ekf_steps,
                        )
                    })
                },
            );
        }
        let ecfg = EmmaeConfig::default();
        c.bench_with_input(
            BenchmarkId::new(format!("emmae step ({} filters)", $h), format!("N={}", $n)),
            &$n,
            |b, _| {
                b.iter_custom(|iters| {
                    timed_steps(
                        iters,
                        nominal.len(),
                        || Emmae::<$n, $ss, $os, $h>::new(sc.clone(), ecfg).unwrap(),
                        |e, k| support::step(e, &nominal[k]).ekf_steps,
                    )
                })
            },
        );
        c.bench_with_input(
            BenchmarkId::new(
                format!("emmae full step ({} filters)", $hf),
                format!("N={}", $n),
            ),
            &$n,
            |b, _| {
                b.iter_custom(|iters| {
                    timed_steps(
                        iters,
                        nominal.len(),
                        || Emmae::<$n, $ss, $os, $hf>::new(sc.clone(), ecfg).unwrap(),
                        |e, k| support::step(e, &nominal[k]).ekf_steps,
                    )
                })
            },
        );
        c.bench_with_input(
            BenchmarkId::new("simulator control step", format!("N={}", $n)),
            &$n,
            |b, _| {
                let sim = Simulator::new(sc.clone(), SimConfig::default(), vec![]).unwrap();
                let mut lp = ClosedLoop::with_default_gains(sim, Maneuver::sinusoidal_default());
                b.iter(|| black_box(lp.step(None)))
            },
        );
    }};
}

fn bench(c: &mut Criterion) {
    c.bench_function("rls step (2 parameters)", |b| {
        let mut rls = Rls::<2>::new(Vector2::new(1.0, 0.0), 1e-4, 0.7).unwrap();
        let mut k = 0u64;
        b.iter(|| {
            k += 1;
            let u = ((k % 100) as f64 - 50.0) * 1e-3;
            black_box(rls.update(&Vector2::new(u, 1.0), u * 0.9).unwrap())
        })
    });
    let sc4 = support::spacecraft::<4>();
    c.bench_function("reconfiguration update, no change (N=4)", |b| {
        let mut m = memmae::estimators::Memmae4::new(sc4.clone(), Default::default()).unwrap();
        let s = support::samples::<4>(&[], 2);
        let mut r = memmae::sim::Reconfiguration::new(&sc4);
        let rep = *support::step(&mut m, &s[0]);
        let tau = nalgebra::Vector3::new(1e-3, -2e-3, 5e-4);
        b.iter(|| {
            r.update(&sc4, black_box(&rep));
            black_box(r.command(&sc4, &tau, &s[0].measurement.wheel_speed))
        })
    });
    c.bench_function("reconfiguration, wheel set changes (N=4)", |b| {
        use memmae::sim::WheelAction;
        let mut r = memmae::sim::Reconfiguration::new(&sc4);
        let mut k = 0usize;
        b.iter(|| {
            k += 1;
            let mut want = [WheelAction::Nominal; 4];
            want[k % 4] = WheelAction::Excluded;
            black_box(r.apply(&sc4, want))
        })
    });
    bench_wheels!(c, 3, 7, 6, 4, 13);
    bench_wheels!(c, 4, 8, 7, 5, 17);
    bench_wheels!(c, 6, 10, 9, 7, 25);
    bench_wheels!(c, 8, 12, 11, 9, 33);
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
