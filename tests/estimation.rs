//! Estimators on simulated data (issue: estimation core). Thresholds are the
//! issue's claims; the measured numbers are printed (`--nocapture`).

use memmae::estimators::Cause;
use memmae::estimators::{
    CauseSet, Decision, Diagnosis, Emmae3, EmmaeConfig, Memmae3, MemmaeConfig, Report,
};
use memmae::models::{FaultKind, Spacecraft};
use memmae::sim::{ClosedLoop, Fault, Maneuver, Sample, SimConfig, Simulator};
use nalgebra::SVector;

mod support;

fn run_memmae(samples: &[Sample<3>]) -> Vec<Report> {
    let mut m = Memmae3::new(Spacecraft::reference(), MemmaeConfig::default()).unwrap();
    support::run(&mut m, samples)
}

fn dead(wheel: usize, onset: f64, end: f64) -> Fault {
    Fault {
        wheel,
        kind: FaultKind::Dead,
        onset,
        end: Some(end),
    }
}

/// Delay from `onset` to the first flag of `wheel` before `end`.
fn delay(out: &[Report], wheel: usize, onset: f64, end: f64) -> Option<f64> {
    out.iter()
        .find(|o| o.t >= onset - 1e-9 && o.t < end && o.wheels()[wheel].flagged)
        .map(|o| o.t - onset)
}

/// Samples flagged on a healthy wheel outside 2 s after one of its faults ended (the metrics docs).
fn false_alarms(out: &[Report], samples: &[Sample<3>], faults: &[Fault]) -> usize {
    let mut n = 0;
    for (o, s) in out.iter().zip(samples) {
        for w in 0..3 {
            let grace = faults.iter().any(|f| {
                f.wheel == w && o.t >= f.onset && o.t < f.end.unwrap_or(f64::INFINITY) + 2.0
            });
            if o.wheels()[w].flagged && !s.faulty[w] && !grace {
                n += 1;
            }
        }
    }
    n
}

#[test]
fn single_dead_wheels_are_flagged_quickly_and_nothing_else() {
    // each wheel dies at three onsets along the sinusoid
    for wheel in 0..3 {
        for onset in [20.0, 47.0, 71.0] {
            let faults = vec![dead(wheel, onset, onset + 10.0)];
            let s = support::reference(
                Maneuver::sinusoidal_default(),
                faults.clone(),
                onset + 15.0,
                1,
            );
            let out = run_memmae(&s);
            let d = delay(&out, wheel, onset, onset + 10.0).expect("flagged");
            // the missing torque is the commanded one: the fault is observable
            // once the command is not ~0 (the metrics docs: the delay counts from onset)
            let k = (onset * 10.0) as usize;
            let cmd_at_onset = s[k].cmd[wheel].abs();
            println!(
                "RW{} dead at {onset} s: delay {d:.1} s (|cmd| at onset {cmd_at_onset:.3} N m)",
                wheel + 1
            );
            if cmd_at_onset > 0.02 {
                assert!(d <= 1.0 + 1e-9, "RW{} at {onset}: delay {d}", wheel + 1);
            } else {
                assert!(d <= 2.5, "RW{} at {onset}: delay {d}", wheel + 1);
            }
            assert_eq!(false_alarms(&out, &s, &faults), 0);
            for w in (0..3).filter(|w| *w != wheel) {
                assert!(
                    out.iter().all(|o| !o.wheels()[w].flagged),
                    "RW{} flagged wrongly",
                    w + 1
                );
            }
        }
    }
}

#[test]
fn two_simultaneous_dead_wheels_both_flagged_by_memmae_emmae_isolates_at_most_one() {
    let faults = vec![dead(1, 44.0, 55.0), dead(2, 44.0, 55.0)];
    for seed in 0..3 {
        let s = support::reference(Maneuver::sinusoidal_default(), faults.clone(), 60.0, seed);
        let out = run_memmae(&s);
        let d2 = delay(&out, 1, 44.0, 55.0).expect("RW2 flagged");
        let d3 = delay(&out, 2, 44.0, 55.0).expect("RW3 flagged");
        assert!(out.iter().any(|o| o.mode == 0b110), "mode RW2+RW3 reached");
        let mut e = Emmae3::new(Spacecraft::reference(), EmmaeConfig::default()).unwrap();
        let mut max_wheels = 0;
        for s in &s {
            max_wheels = max_wheels.max(support::step(&mut e, s).mode.count_ones());
        }
        println!("seed {seed}: MEMMAE RW2 {d2:.1} s, RW3 {d3:.1} s; EMMAE at most {max_wheels} wheel(s) at once");
        assert!(max_wheels <= 1);
        assert_eq!(false_alarms(&out, &s, &faults), 0);
    }
}

#[test]
fn no_false_alarm_on_the_nofault_run() {
    for seed in 0..5 {
        let s = support::reference(Maneuver::sinusoidal_default(), vec![], 150.0, seed);
        let out = run_memmae(&s);
        assert!(out.iter().all(|o| o.mode == 0), "seed {seed}");
    }
}

fn decisions(out: &[Report], wheel: usize) -> Vec<(f64, Diagnosis)> {
    out.iter()
        .filter(|o| o.wheels()[wheel].decided_now)
        .map(|o| (o.t, o.wheels()[wheel].diagnosis.unwrap()))
        .collect()
}

#[test]
fn viscous_fault_is_diagnosed_as_b_with_its_size() {
    let faults = vec![Fault {
        wheel: 0,
        kind: FaultKind::Viscous(4e-4),
        onset: 0.0,
        end: None,
    }];
    for seed in 0..3 {
        let s = support::reference(
            Maneuver::Target {
                euler_deg: [40.0, -60.0, 80.0],
            },
            faults.clone(),
            60.0,
            seed,
        );
        let out = run_memmae(&s);
        let flagged = out
            .iter()
            .find(|o| o.wheels()[0].flagged)
            .map(|o| o.t)
            .expect("RW1 flagged");
        let b = decisions(&out, 0)
            .into_iter()
            .find(|(_, d)| d.decision == Decision::Causes(CauseSet(0b0010)))
            .expect("decided b");
        println!("seed {seed}: RW1 flagged at {flagged:.1} s, b decided at {:.1} s, p = {:.3}, b = {:.3e}", b.0, b.1.probability, b.1.estimate);
        assert!(b.1.probability > 0.9);
        assert!((b.1.estimate - 4e-4).abs() < 0.2 * 4e-4);
        assert!(out
            .iter()
            .all(|o| !o.wheels()[1].flagged && !o.wheels()[2].flagged));
    }
}

/// A Coulomb rise on RW1 while RW1 spins one way only (momentum bias) is
/// indistinguishable from a bias torque; when RW1 crosses zero it is not.
#[test]
fn coulomb_versus_bias_is_reported_ambiguous_until_data_separate_them() {
    let fault = vec![Fault {
        wheel: 0,
        kind: FaultKind::Coulomb(0.03),
        onset: 10.0,
        end: None,
    }];
    // ambiguous: RW1 biased to +200 rad/s never crosses zero
    let s = support::reference_from(
        Maneuver::sinusoidal_default(),
        fault.clone(),
        60.0,
        2,
        [200.0, 0.0, 0.0],
    );
    assert!(s.iter().all(|x| x.truth.wheel_speed[0] > 50.0));
    let out = run_memmae(&s);
    let last = out
        .iter()
        .rev()
        .find_map(|o| o.wheels()[0].diagnosis)
        .expect("diagnosed");
    println!(
        "one-way wheel: {:?} p={:?}",
        last.decision, last.probabilities
    );
    assert!(
        last.plausible.contains(Cause::Coulomb) && last.plausible.contains(Cause::Bias),
        "{last:?}"
    );
    assert!(last.plausible.len() >= 2);
    // separable: RW1 swings through zero
    let s = support::reference(Maneuver::sinusoidal_default(), fault, 60.0, 2);
    assert!(
        s.iter().any(|x| x.truth.wheel_speed[0] > 5.0)
            && s.iter().any(|x| x.truth.wheel_speed[0] < -5.0)
    );
    let out = run_memmae(&s);
    let decided = decisions(&out, 0);
    println!(
        "zero-crossing wheel: {:?}",
        decided
            .iter()
            .map(|(t, d)| (t, d.decision, d.estimate))
            .collect::<Vec<_>>()
    );
    let (_, d) = decided.last().expect("decided");
    assert_eq!(d.decision, Decision::Causes(CauseSet(0b0100)), "{d:?}");
    assert!(
        (d.estimate - 0.03).abs() < 0.2 * 0.03,
        "c estimate {}",
        d.estimate
    );
}

#[test]
fn missing_samples_are_skipped_counted_and_raise_no_alarm() {
    let mut s = support::reference(Maneuver::sinusoidal_default(), vec![], 60.0, 3);
    for k in (50..s.len()).step_by(37) {
        s[k].measurement.wheel_speed[k % 3] = f64::NAN;
    }
    let mut m = Memmae3::new(Spacecraft::reference(), MemmaeConfig::default()).unwrap();
    for x in &s {
        assert_eq!(support::step(&mut m, x).mode, 0);
    }
    assert_eq!(m.skipped(), (50..s.len()).step_by(37).count() as u64);
}

#[test]
fn pyramid_of_four_detects_a_dead_wheel() {
    let faults = vec![Fault {
        wheel: 3,
        kind: FaultKind::Dead,
        onset: 20.0,
        end: Some(35.0),
    }];
    let sim = Simulator::new(Spacecraft::pyramid4(), SimConfig::default(), faults).unwrap();
    let mut lp = ClosedLoop::with_default_gains(sim, Maneuver::sinusoidal_default());
    let mut m =
        memmae::estimators::Memmae4::new(Spacecraft::pyramid4(), MemmaeConfig::default()).unwrap();
    let mut first = None;
    let mut wrong = false;
    lp.run(500, |s| {
        let o = support::step(&mut m, s);
        if o.wheels()[3].flagged && first.is_none() && o.t >= 20.0 {
            first = Some(o.t - 20.0);
        }
        wrong |= o.wheels()[..3].iter().any(|w| w.flagged);
    });
    println!("pyramid RW4 delay {first:?}");
    assert!(first.is_some_and(|d| d < 2.5));
    assert!(!wrong);
}

#[test]
fn bank_covariances_stay_symmetric_positive_definite_over_a_million_steps() {
    use memmae::estimators::{Bank, BankConfig, Hypothesis};
    use memmae::models::WheelHealth;
    let sc = Spacecraft::reference();
    let base = core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
    let r = SVector::<f64, 6>::from([1e-10, 1e-10, 1e-10, 2.5e-3, 2.5e-3, 2.5e-3]);
    let hyps = [
        Hypothesis::NoFault,
        Hypothesis::Cause {
            wheel: 0,
            cause: Cause::MotorConstant,
        },
        Hypothesis::Cause {
            wheel: 1,
            cause: Cause::Viscous,
        },
        Hypothesis::Cause {
            wheel: 2,
            cause: Cause::Coulomb,
        },
        Hypothesis::DeliveredTorque { wheel: 0 },
    ];
    let mut bank = Bank::<7, 6, 5>::new(
        &sc,
        &BankConfig::default(),
        hyps,
        &SVector::from([0.0, 0.0, 0.0, 10.0, -5.0, 0.0]),
        &r,
        0.1,
    );
    // deterministic pseudo-noise (xorshift) so the filters see new data each step
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut noise = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state as f64 / u64::MAX as f64) - 0.5
    };
    let mut speeds = [10.0, -5.0, 0.0];
    for k in 0..1_000_000u32 {
        let t = k as f64 * 0.1;
        let u = SVector::from([
            0.05 * (0.2 * t).sin(),
            0.03 * (0.13 * t).cos(),
            0.02 * (0.07 * t).sin(),
        ]);
        for i in 0..3 {
            speeds[i] += u[i] / 0.01 * 0.1 * 0.999;
            speeds[i] = speeds[i].clamp(-400.0, 400.0);
        }
        let z = SVector::from([
            1e-5 * noise(),
            1e-5 * noise(),
            1e-5 * noise(),
            speeds[0] + 0.1 * noise(),
            speeds[1] + 0.1 * noise(),
            speeds[2] + 0.1 * noise(),
        ]);
        bank.step(&sc, &base, &u, 0.1, Some(&z), &r).unwrap();
        if k % 10_000 == 0 || k == 999_999 {
            // relative to the rounding of the filters' scalar (f64, or f32
            // with `f32-filters`)
            let tol = 1e-12_f64.max(16.0 * memmae::estimators::real::EPSILON);
            for f in bank.filters() {
                let p = f.p.map(memmae::estimators::real::wide);
                assert_eq!(p, p.transpose(), "step {k}: asymmetric");
                let eig = p.symmetric_eigenvalues();
                assert!(
                    eig.min() >= -tol * eig.max().max(1e-300),
                    "step {k}: eigenvalue {}",
                    eig.min()
                );
                assert!(
                    p.diagonal().iter().take(6).all(|d| *d > 0.0),
                    "step {k}: state variance not positive"
                );
            }
            let sum: f64 = bank.probabilities().iter().sum();
            assert!((sum - 1.0).abs() < tol);
        }
    }
}
