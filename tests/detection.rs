//! Step 1 on scenarios built to be observable, unobservable, persistent and
//! intermittent (issue: detection that finds every observable fault and
//! holds it). The campaign measures the rates; these assert the behaviour.

use memmae::estimators::{EventKind, Memmae3, MemmaeConfig, Report, WheelState};
use memmae::models::{Cause, FaultKind, Spacecraft, WheelParams};
use memmae::sim::{Fault, Maneuver, Sample};

mod support;

/// The reference spacecraft as an estimator with friction off by `1 + err`
/// per wheel believes it (the plant's friction is the model's times `1 + err`).
fn model(err: [f64; 3]) -> Spacecraft<3> {
    let sc = Spacecraft::reference();
    let wheels: [WheelParams; 3] = core::array::from_fn(|i| {
        let mut w = sc.wheels()[i];
        w.viscous /= 1.0 + err[i];
        w.coulomb /= 1.0 + err[i];
        w.stribeck /= 1.0 + err[i];
        w
    });
    Spacecraft::new(*sc.inertia(), wheels, sc.sign_eps()).unwrap()
}

fn run(sc: Spacecraft<3>, samples: &[Sample<3>]) -> Vec<Report> {
    let mut m = Memmae3::new(sc, MemmaeConfig::default()).unwrap();
    support::run(&mut m, samples)
}

fn first_flag(out: &[Report], wheel: usize, from: f64) -> Option<f64> {
    out.iter()
        .find(|o| o.t >= from - 1e-9 && o.wheels()[wheel].flagged)
        .map(|o| o.t - from)
}

fn fault(wheel: usize, kind: FaultKind, onset: f64, end: Option<f64>) -> Fault {
    support::fault(wheel, kind, onset, end)
}

const MISMATCH: [[f64; 3]; 3] = [[0.5, -0.5, 0.3], [-0.5, 0.5, -0.3], [0.0, 0.0, 0.0]];

#[test]
fn healthy_wheels_with_friction_off_by_half_raise_no_alarm() {
    // moving (sinusoid, zero crossings) and resting (pointing hold) wheels
    let maneuvers = [
        Maneuver::sinusoidal_default(),
        Maneuver::Target {
            euler_deg: [40.0, -60.0, 80.0],
        },
    ];
    for (m, maneuver) in maneuvers.iter().enumerate() {
        for seed in 0..3 {
            let s = support::reference(*maneuver, vec![], 600.0, 10 + seed);
            for err in MISMATCH {
                let out = run(model(err), &s);
                let worst = out
                    .iter()
                    .flat_map(|o| o.wheels().iter().map(|w| w.statistic / w.threshold))
                    .fold(0.0, f64::max);
                println!("maneuver {m} seed {seed} friction error {err:?}: largest T/h {worst:.2}");
                assert!(
                    out.iter().all(|o| o.mode == 0),
                    "maneuver {m} seed {seed} {err:?}"
                );
            }
        }
    }
}

#[test]
fn a_large_fault_trips_within_a_few_samples() {
    // a 0.05 N m bias torque: 7 noise floors per sample
    for wheel in 0..3 {
        let f = fault(wheel, FaultKind::Bias(0.05), 20.0, None);
        let s = support::reference(Maneuver::sinusoidal_default(), vec![f], 30.0, 3);
        let d = first_flag(&run(model([0.5, -0.5, 0.3]), &s), wheel, 20.0).expect("flagged");
        println!("RW{} bias 0.05 N m: delay {d:.1} s", wheel + 1);
        assert!(d <= 0.2 + 1e-9, "RW{}: {d}", wheel + 1);
    }
}

#[test]
fn a_small_persistent_fault_accumulates_evidence() {
    // 3e-3 N m, just over the friction allowance of a fast wheel
    // (0.5 x 2.4e-3 N m): each sample is a fraction of the noise floor,
    // but the integral grows
    let f = fault(1, FaultKind::Bias(3e-3), 20.0, None);
    for seed in 0..3 {
        let s = support::reference(Maneuver::sinusoidal_default(), vec![f], 80.0, seed);
        let out = run(model([0.5, 0.5, 0.5]), &s);
        let d = first_flag(&out, 1, 20.0).expect("flagged");
        println!("seed {seed}: RW2 bias 3e-3 N m flagged after {d:.1} s");
        assert!(d < 10.0, "seed {seed}: {d}");
        assert!(out
            .iter()
            .all(|o| !o.wheels()[0].flagged && !o.wheels()[2].flagged));
    }
}

#[test]
fn viscous_friction_on_a_resting_wheel_is_not_flagged() {
    // a pointing hold at the initial attitude: the wheels stay near 0 rad/s,
    // so b W is near zero and the fault is unobservable (the metrics docs)
    let f = fault(0, FaultKind::Viscous(4e-4), 10.0, None);
    let hold = Maneuver::Target {
        euler_deg: [0.0, 0.0, 0.0],
    };
    let s = support::reference(hold, vec![f], 120.0, 4);
    let top = s
        .iter()
        .map(|x| x.truth.wheel_speed[0].abs())
        .fold(0.0, f64::max);
    let out = run(Spacecraft::reference(), &s);
    println!("RW1 speed stays below {top:.3} rad/s");
    assert!(top < 0.5, "the wheel should rest: {top}");
    assert!(out.iter().all(|o| o.mode == 0));
}

#[test]
fn a_persistent_fault_that_goes_quiet_is_held_not_cleared() {
    // RW1 at 30 % torque from 2 s: visible during the slew, invisible once
    // the spacecraft holds the target and the command is ~0
    let f = fault(0, FaultKind::Gain(0.3), 2.0, None);
    let slew = Maneuver::Target {
        euler_deg: [60.0, 40.0, 80.0],
    };
    for seed in 0..3 {
        let s = support::reference(slew, vec![f], 150.0, seed);
        let out = run(Spacecraft::reference(), &s);
        let d = first_flag(&out, 0, 2.0).expect("flagged");
        let cleared = out.iter().any(|o| o.t > 2.0 + d && !o.wheels()[0].flagged);
        let held_at = out
            .iter()
            .find(|o| o.wheels()[0].state == WheelState::Held)
            .map(|o| o.t);
        let held_events: Vec<_> = out
            .iter()
            .flat_map(|o| o.events().iter().copied())
            .filter_map(|e| match e.kind {
                EventKind::Held(set) if e.wheel == 0 => Some(set),
                _ => None,
            })
            .collect();
        println!(
            "seed {seed}: flagged after {d:.1} s, held from {held_at:?}, held sets {held_events:?}"
        );
        assert!(d < 2.0, "seed {seed}");
        assert!(!cleared, "seed {seed}: cleared while the fault is active");
        assert!(held_at.is_some(), "seed {seed}: never reported held");
        // held because the K explanation needs a command to show
        assert!(
            held_events.iter().all(|s| s.contains(Cause::MotorConstant)),
            "seed {seed}"
        );
        assert_eq!(out.last().unwrap().wheels()[0].state, WheelState::Held);
    }
}

#[test]
fn an_intermittent_fault_clears_soon_after_each_end_and_flags_again() {
    let faults = vec![
        fault(0, FaultKind::Dead, 15.0, Some(30.0)),
        fault(0, FaultKind::Dead, 45.0, Some(60.0)),
    ];
    for seed in 0..5 {
        let s = support::reference(Maneuver::sinusoidal_default(), faults.clone(), 75.0, seed);
        let out = run(model([0.3, -0.3, 0.5]), &s);
        let mut clears = vec![];
        let mut flags = vec![];
        for o in &out {
            for e in o.events() {
                match e.kind {
                    EventKind::Cleared(set) if e.wheel == 0 => clears.push((o.t, set)),
                    EventKind::Flagged if e.wheel == 0 => flags.push(o.t),
                    _ => {}
                }
            }
        }
        println!("seed {seed}: flags {flags:?}, clears {clears:?}");
        assert_eq!(flags.len(), 2, "seed {seed}");
        assert!(
            flags[0] - 15.0 < 1.0 && flags[1] - 45.0 < 1.0,
            "seed {seed}"
        );
        assert_eq!(clears.len(), 2, "seed {seed}");
        for (end, (t, set)) in [30.0, 60.0].iter().zip(&clears) {
            assert!(*t >= *end && *t - end <= 3.0, "seed {seed}: cleared at {t}");
            assert!(
                set.contains(Cause::MotorConstant),
                "seed {seed}: K ruled out when clearing"
            );
        }
        assert!(out
            .iter()
            .all(|o| !o.wheels()[1].flagged && !o.wheels()[2].flagged));
    }
}

/// 90 s of the sinusoidal maneuver: RW1 dead 20-35 s, RW2 a persistent
/// bias from 30 s (both steps have work: flags, holds, clears, banks).
fn dead_then_bias() -> Vec<Sample<3>> {
    support::reference(
        Maneuver::sinusoidal_default(),
        vec![
            fault(0, FaultKind::Dead, 20.0, Some(35.0)),
            fault(1, FaultKind::Bias(0.02), 30.0, None),
        ],
        90.0,
        5,
    )
}

#[test]
fn detect_only_gives_the_same_flags_without_any_bank() {
    // as the full method that clears on step 1's evidence alone
    // (clear_on_decision = 0: no diagnosis narrows what must be ruled out)
    let s = dead_then_bias();
    let step_1_alone = MemmaeConfig {
        clear_on_decision: false,
        ..MemmaeConfig::default()
    };
    let mut m = Memmae3::new(Spacecraft::reference(), step_1_alone).unwrap();
    let full = support::run(&mut m, &s);
    let cfg = MemmaeConfig {
        detect_only: true,
        ..step_1_alone
    };
    let mut m = Memmae3::new(Spacecraft::reference(), cfg).unwrap();
    let only = support::run(&mut m, &s);
    assert!(full.iter().any(|o| o.ekf_steps > 0));
    assert!(only.iter().all(|o| o.ekf_steps == 0));
    for (a, b) in full.iter().zip(&only) {
        assert_eq!(a.mode, b.mode, "t = {}", a.t);
        for i in 0..3 {
            assert_eq!(a.wheels()[i].state, b.wheels()[i].state, "t = {}", a.t);
            assert_eq!(
                a.wheels()[i].statistic.to_bits(),
                b.wheels()[i].statistic.to_bits()
            );
        }
    }
}

#[test]
fn without_the_reported_estimate_everything_else_is_the_same() {
    // report_estimate = 0 (a flight build's choice): kappa, beta NaN, and
    // every other number of every report and every event bit for bit
    let s = dead_then_bias();
    let full = run(Spacecraft::reference(), &s);
    let mut cfg = MemmaeConfig::default();
    cfg.set("report_estimate", 0.0).unwrap();
    assert!(cfg.set("report_estimate", 0.5).is_err());
    let mut m = Memmae3::new(Spacecraft::reference(), cfg).unwrap();
    let lean = support::run(&mut m, &s);
    assert!(full
        .iter()
        .any(|o| o.ekf_steps > 0 && !o.events().is_empty()));
    for (a, b) in full.iter().zip(&lean) {
        for (wa, wb) in a.wheels().iter().zip(b.wheels()) {
            assert!(wa.kappa.is_finite() && wa.beta.is_finite(), "t = {}", a.t);
            assert!(wb.kappa.is_nan() && wb.beta.is_nan(), "t = {}", a.t);
            let (mut wa, mut wb) = (*wa, *wb);
            (wa.kappa, wa.beta, wb.kappa, wb.beta) = (0.0, 0.0, 0.0, 0.0);
            assert_eq!(format!("{wa:?}"), format!("{wb:?}"), "t = {}", a.t);
        }
        assert_eq!(format!("{:?}", a.events()), format!("{:?}", b.events()));
        assert_eq!(
            format!("{:?}", a.fused_state()),
            format!("{:?}", b.fused_state())
        );
        assert_eq!((a.mode, a.ekf_steps), (b.mode, b.ekf_steps), "t = {}", a.t);
    }
}

#[test]
fn the_calibration_finds_a_fault_the_stated_friction_error_hides() {
    // the model's friction is 1/0.65 = 1.54 times the plant's (inside the
    // +-50 % the allowance states); the spacecraft holds an attitude with
    // the wheels at 215-270 rad/s. From
    // 300 s a viscous fault on RW1 adds about half the model's friction: the
    // uncalibrated test must tolerate that (the model's own error plus the
    // allowance come to 0.85 of it), the calibrated one, after 300 s of
    // healthy flight, need not
    let model = model([-0.35; 3]);
    let w0 = [250.0, -250.0, 250.0];
    let tau = 4e-6 * 250.0 + 2e-3;
    let extra = 0.5 * tau / 0.65 / 250.0;
    let f = fault(0, FaultKind::Viscous(4e-6 + extra), 300.0, None);
    let hold = Maneuver::Target {
        euler_deg: [10.0, -10.0, 5.0],
    };
    let s = support::reference_from(hold, vec![f], 400.0, 4, w0);
    for i in 0..3 {
        let (lo, hi) = s.iter().fold((f64::MAX, f64::MIN), |(a, b), x| {
            let w = x.measurement.wheel_speed[i];
            (a.min(w), b.max(w))
        });
        println!("RW{}: {lo:.1} to {hi:.1} rad/s", i + 1);
    }
    assert!(
        s.iter()
            .all(|x| x.measurement.wheel_speed.iter().all(|w| w.abs() > 100.0)),
        "the wheels stay away from rest"
    );
    let calibrated = run(model.clone(), &s);
    let mut off = MemmaeConfig::default();
    off.detector.calibration_memory = 0.0;
    let mut m = Memmae3::new(model, off).unwrap();
    let plain = support::run(&mut m, &s);
    for (label, out) in [("calibrated", &calibrated), ("uncalibrated", &plain)] {
        let before = out.iter().filter(|o| o.t < 300.0).all(|o| o.mode == 0);
        assert!(before, "{label}: no alarm before the fault");
        for wheel in 1..3 {
            assert!(
                first_flag(out, wheel, 0.0).is_none(),
                "{label}: RW{}",
                wheel + 1
            );
        }
    }
    let d = first_flag(&calibrated, 0, 300.0).expect("the calibrated test flags RW1");
    println!("viscous fault of half the friction under a 35 % model error: flagged after {d:.1} s");
    assert!(d < 20.0, "{d}");
    assert!(
        first_flag(&plain, 0, 300.0).is_none(),
        "hidden from the uncalibrated test"
    );
}

#[test]
fn a_bias_under_a_steady_command_clears_soon_after_it_ends() {
    // a bias the attitude loop cancels leaves the command steady, where a
    // motor-constant fit explains the residual as well; it needs the
    // delivered torque reversed or raised by half (|K / K_nom - 1| beyond
    // the cause's domain) for a positive bias on RW2 and RW3 here, so it
    // must not hold the wheel once the bias ends and the wheel moves on
    // (before the domain rule: cleared after 2.7-4.8 s in two of these)
    for wheel in [1, 2] {
        for bias in [0.01, 0.02] {
            let f = fault(wheel, FaultKind::Bias(bias), 10.0, Some(30.0));
            let s = support::reference(Maneuver::sinusoidal_default(), vec![f], 45.0, 1);
            let out = run(model([0.3, -0.3, 0.2]), &s);
            let flag = first_flag(&out, wheel, 10.0).expect("flagged");
            let active = out
                .iter()
                .any(|o| o.t > 10.0 + flag && o.t < 30.0 && !o.wheels()[wheel].flagged);
            let clear = out
                .iter()
                .find(|o| o.t > 30.0 && !o.wheels()[wheel].flagged)
                .map(|o| o.t - 30.0);
            println!(
                "RW{} bias {bias}: flagged after {flag:.1} s, cleared after {clear:?}",
                wheel + 1
            );
            assert!(flag < 1.0);
            assert!(!active, "RW{}: cleared while active", wheel + 1);
            assert!(
                clear.is_some_and(|c| c <= 3.0),
                "RW{} bias {bias}",
                wheel + 1
            );
        }
    }
}

#[test]
fn a_dead_wheel_resting_under_a_small_command_is_never_cleared() {
    // RW1 dies while the spacecraft holds its target, the wheels near rest
    // and commands of a few mN m that friction alone could hold: the
    // residual's size there says nothing of the motor's, so the K cause
    // must stay plausible and the wheel flagged to the end
    let slew = Maneuver::Target {
        euler_deg: [20.0, -10.0, 15.0],
    };
    for seed in 0..4 {
        let f = fault(0, FaultKind::Dead, 25.0, None);
        let s = support::reference(slew, vec![f], 120.0, seed);
        let out = run(model([0.4, -0.4, 0.2]), &s);
        let d = first_flag(&out, 0, 25.0).expect("flagged");
        let cleared = out
            .iter()
            .find(|o| o.t > 25.0 + d && !o.wheels()[0].flagged)
            .map(|o| o.t);
        println!("seed {seed}: flagged after {d:.1} s, cleared at {cleared:?}");
        assert!(
            cleared.is_none(),
            "seed {seed}: cleared while the wheel is dead"
        );
    }
}

#[test]
fn the_residual_shortfall_rules_a_small_bias_out_sooner() {
    // a small bias on RW3 of the sinusoid, 20-40 s: its predicted fault
    // less twice the allowance clears the bound in over 3 s (3.1 s); the
    // residual's shortfall from the smallest fault the fit allows, less
    // one allowance, within 3 s (2.6 s). Before the end both flag the same
    // samples. (A bias of 0.002 N m, at 2.6 s from onset, is never
    // cleared by either: the fit's lower bound, three standard errors of
    // the telescoped noise and the friction allowance below its estimate,
    // is too close to no fault to tell from the data.)
    let f = fault(2, FaultKind::Bias(0.004), 20.0, Some(40.0));
    let s = support::reference(Maneuver::sinusoidal_default(), vec![f], 60.0, 1);
    let clear_of = |residual: bool| {
        let mut cfg = MemmaeConfig::default();
        cfg.detector.rule_out_on_residual = residual;
        let mut m = Memmae3::new(model([0.2, -0.2, 0.1]), cfg).unwrap();
        let out = support::run(&mut m, &s);
        let flags: Vec<bool> = out
            .iter()
            .filter(|o| o.t < 40.0)
            .map(|o| o.wheels()[2].flagged)
            .collect();
        let clear = out
            .iter()
            .find(|o| o.t > 40.0 && !o.wheels()[2].flagged)
            .map(|o| o.t - 40.0);
        (flags, clear)
    };
    let (flags_on, on) = clear_of(true);
    let (flags_off, off) = clear_of(false);
    println!("cleared after {on:?} with the shortfall test, {off:?} without");
    assert_eq!(flags_on, flags_off);
    assert!(flags_on.iter().any(|&f| f), "never flagged");
    let on = on.expect("cleared with the shortfall test");
    assert!(on <= 3.0);
    assert!(off.is_none_or(|off| off > 3.0));
}

#[test]
fn a_sweep_of_false_alarm_rates_flags_as_a_detect_only_memmae_at_each() {
    use memmae::estimators::DetectionSweep;
    // faults that trip, hold and clear at some settings and not others,
    // with friction off, a missing row, NaN speeds and an outlier the
    // screen rejects: the shared screen and residuals must not change a bit
    let faults = vec![
        fault(0, FaultKind::Bias(0.0015), 15.0, Some(30.0)),
        fault(1, FaultKind::Coulomb(0.004), 40.0, None),
    ];
    let mut s = support::reference(Maneuver::sinusoidal_default(), faults, 80.0, 5);
    s.remove(300); // a missing row at 30 s
    s[500].measurement.wheel_speed[2] = f64::NAN;
    s[501].measurement.wheel_speed[0] = f64::NAN;
    s[650].measurement.wheel_speed[1] += 50.0;
    let rates = [10.0, 1.0, 1e-4, 1e-12];
    let sc = model([0.4, -0.3, 0.2]);
    let cfg = MemmaeConfig::default();
    let mut sweep = DetectionSweep::<3, 6>::new(sc.clone(), cfg, &rates).unwrap();
    let mut alone: Vec<Memmae3> = rates
        .iter()
        .map(|&r| {
            let mut c = cfg;
            c.detect_only = true;
            c.detector.false_alarm_rate = r;
            Memmae3::new(sc.clone(), c).unwrap()
        })
        .collect();
    let mut flags = [false; 12];
    let mut flagged = [0usize; 4];
    let mut first = [f64::NAN; 4];
    let mut series: [Vec<bool>; 4] = Default::default();
    let mut rejected = 0;
    for x in &s {
        let m = &x.measurement;
        sweep
            .step(m.t, &m.gyro, &m.wheel_speed, &x.cmd, &mut flags)
            .unwrap();
        for (k, d) in alone.iter_mut().enumerate() {
            let r = d.step(m.t, &m.gyro, &m.wheel_speed, &x.cmd).unwrap();
            rejected += usize::from(k == 0 && r.rejected);
            for i in 0..3 {
                let at = format!("t {} rate {} RW{}", m.t, rates[k], i + 1);
                assert_eq!(flags[3 * k + i], r.wheels()[i].flagged, "{at}");
                let statistic = sweep.detector(k, i).statistic();
                assert_eq!(
                    statistic.to_bits(),
                    r.wheels()[i].statistic.to_bits(),
                    "{at}"
                );
                flagged[k] += usize::from(flags[3 * k + i]);
                series[k].push(flags[3 * k + i]);
                if flags[3 * k + i] && first[k].is_nan() {
                    first[k] = m.t;
                }
            }
        }
    }
    println!("wheel-samples flagged per setting: {flagged:?}, first flags at {first:?} s");
    // the outlier was rejected (and nothing else), the faults are seen at
    // every setting, and the settings do differ
    assert_eq!(rejected, 1, "samples the screen rejected");
    assert!(flagged.iter().all(|&f| f > 0));
    for k in 1..4 {
        assert_ne!(series[k - 1], series[k], "settings {} and {k}", k - 1);
    }
    let mut short = [false; 3];
    let x = &s[0];
    let err = sweep.step(
        1e6,
        &x.measurement.gyro,
        &x.measurement.wheel_speed,
        &x.cmd,
        &mut short,
    );
    assert!(matches!(
        err,
        Err(memmae::Error::WrongLength { what: "flags", .. })
    ));
}
