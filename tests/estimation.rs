//! Estimators on simulated data (issue: estimation core).

use memmae::estimators::{Decision, Emmae3, EmmaeConfig, Memmae3, MemmaeConfig, MemmaeOutput};
use memmae::models::{FaultKind, Spacecraft};
use memmae::sim::{ClosedLoop, Fault, Maneuver, Sample, SimConfig, Simulator};

fn simulate(maneuver: Maneuver, faults: Vec<Fault>, seconds: f64, seed: u64) -> Vec<Sample<3>> {
    let cfg = SimConfig {
        seed,
        ..SimConfig::default()
    };
    let sim = Simulator::new(Spacecraft::reference(), cfg, faults).unwrap();
    let mut lp = ClosedLoop::with_default_gains(sim, maneuver);
    let mut out = Vec::new();
    lp.run((seconds / 0.1) as usize + 1, |s| out.push(*s));
    out
}

fn run_memmae(samples: &[Sample<3>]) -> Vec<MemmaeOutput<3, 6>> {
    let mut m = Memmae3::new(Spacecraft::reference(), MemmaeConfig::default()).unwrap();
    samples
        .iter()
        .map(|s| {
            m.step(
                s.measurement.t,
                &s.measurement.gyro,
                &s.measurement.wheel_speed,
                &s.cmd,
            )
            .unwrap()
        })
        .collect()
}

fn dead(wheel: usize, onset: f64, end: f64) -> Fault {
    Fault {
        wheel,
        kind: FaultKind::Dead,
        onset,
        end: Some(end),
    }
}

/// First time at or after `onset` (and before `end`) at which `wheel` is flagged.
fn first_flag(out: &[MemmaeOutput<3, 6>], wheel: usize, onset: f64, end: f64) -> Option<f64> {
    out.iter()
        .find(|o| o.t >= onset - 1e-9 && o.t < end && o.wheels[wheel].flagged)
        .map(|o| o.t)
}

#[test]
fn explore_detection() {
    let faults = vec![
        dead(0, 15.0, 30.0),
        dead(0, 45.0, 60.0),
        dead(1, 45.0, 60.0),
        dead(1, 75.0, 90.0),
        dead(1, 105.0, 120.0),
        dead(2, 105.0, 120.0),
    ];
    for seed in 0..3 {
        let s = simulate(Maneuver::sinusoidal_default(), faults.clone(), 150.0, seed);
        let out = run_memmae(&s);
        for f in &faults {
            let t = first_flag(&out, f.wheel, f.onset, f.end.unwrap());
            println!(
                "seed {seed} wheel {} onset {} flagged {:?}",
                f.wheel + 1,
                f.onset,
                t.map(|t| t - f.onset)
            );
        }
        // false alarms
        let mut fa = 0;
        for (o, s) in out.iter().zip(&s) {
            for w in 0..3 {
                let recently = faults
                    .iter()
                    .any(|f| f.wheel == w && o.t >= f.onset && o.t < f.end.unwrap() + 2.0);
                if o.wheels[w].flagged && !s.faulty[w] && !recently {
                    fa += 1;
                    println!("  FA t={} wheel {} T={}", o.t, w + 1, o.wheels[w].statistic);
                }
            }
        }
        println!("seed {seed} false-alarm samples {fa}");
        for o in out
            .iter()
            .filter(|o| o.wheels.iter().any(|w| w.decided_now))
        {
            for (w, r) in o.wheels.iter().enumerate() {
                if r.decided_now {
                    let d = r.diagnosis.unwrap();
                    println!(
                        "  t={} wheel {} decided {:?} p={:.3} est={:.3e} probs={:?}",
                        o.t,
                        w + 1,
                        d.decision,
                        d.probability,
                        d.estimate,
                        d.probabilities
                    );
                }
            }
        }
    }
}

#[test]
fn explore_diagnosis() {
    let faults = vec![Fault {
        wheel: 0,
        kind: FaultKind::Viscous(4e-4),
        onset: 0.0,
        end: None,
    }];
    let s = simulate(
        Maneuver::Target {
            euler_deg: [40.0, -60.0, 80.0],
        },
        faults,
        60.0,
        0,
    );
    let out = run_memmae(&s);
    for o in out.iter().step_by(10) {
        let r = &o.wheels[0];
        println!(
            "t={:.1} f={} T={:.1} k={:.3} b={:.2e} W={:.1} diag={:?}",
            o.t,
            r.flagged,
            r.statistic,
            r.kappa,
            r.beta,
            s[(o.t * 10.0).round() as usize].truth.wheel_speed[0],
            r.diagnosis
                .map(|d| (d.decision, d.probabilities, d.estimate))
        );
    }
}

#[test]
fn explore_emmae() {
    let faults = vec![
        dead(0, 14.0, 28.0),
        dead(1, 44.0, 55.0),
        dead(2, 44.0, 55.0),
    ];
    let s = simulate(Maneuver::sinusoidal_default(), faults.clone(), 70.0, 0);
    let out = run_memmae(&s);
    let mut e = Emmae3::new(Spacecraft::reference(), EmmaeConfig::default()).unwrap();
    let eo: Vec<_> = s
        .iter()
        .map(|s| {
            e.step(
                s.measurement.t,
                &s.measurement.gyro,
                &s.measurement.wheel_speed,
                &s.cmd,
            )
            .unwrap()
        })
        .collect();
    for k in (0..eo.len()).step_by(5) {
        println!(
            "t={:.1} memmae mode={:03b} emmae wheel={:?} p={:?}",
            eo[k].t,
            out[k].mode,
            eo[k].flagged_wheel.map(|w| w + 1),
            eo[k].probabilities.map(|p| (p * 100.0).round() / 100.0)
        );
    }
    let _ = Decision::Pending;
}

#[test]
fn explore_trace() {
    let faults = vec![
        dead(0, 14.0, 28.0),
        dead(1, 44.0, 55.0),
        dead(2, 44.0, 55.0),
    ];
    let s = simulate(Maneuver::sinusoidal_default(), faults, 60.0, 0);
    let mut m = Memmae3::new(Spacecraft::reference(), MemmaeConfig::default()).unwrap();
    for s in &s {
        let o = m
            .step(
                s.measurement.t,
                &s.measurement.gyro,
                &s.measurement.wheel_speed,
                &s.cmd,
            )
            .unwrap();
        if o.t > 43.0 && o.t < 52.0 && ((o.t * 10.0).round() as i64) % 3 == 0 {
            let p = m.detector(2).covariance();
            println!(
                "t={:.1} cmd={:.4} W={:.2} T={:.1} k={:.3} b={:.2e} P=[{:.2e} {:.2e} {:.2e}]",
                o.t,
                s.cmd[2],
                s.truth.wheel_speed[2],
                o.wheels[2].statistic,
                o.wheels[2].kappa,
                o.wheels[2].beta,
                p[(0, 0)],
                p[(0, 1)],
                p[(1, 1)]
            );
        }
    }
}
