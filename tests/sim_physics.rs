//! Physics invariants and paper claims of the simulator (issue: foundation).

use memmae::math::{quat_angle_between, quat_to_dcm};
use memmae::models::dynamics::PlantState;
use memmae::models::{Disturbances, FaultKind, Spacecraft};
use memmae::sim::{ClosedLoop, Fault, Maneuver, SimConfig, Simulator};
use nalgebra::{SVector, Vector3};

fn quiet_config() -> SimConfig {
    SimConfig {
        disturbances: Disturbances::none(),
        ..SimConfig::default()
    }
}

fn inertial_momentum<const N: usize>(sc: &Spacecraft<N>, x: &PlantState<N>) -> Vector3<f64> {
    quat_to_dcm(&x.q).transpose() * sc.momentum(&x.w, &x.wheel_speed)
}

#[test]
fn momentum_is_conserved_over_1000_s_of_maneuvering_with_friction() {
    let sc = Spacecraft::reference();
    let mut sim = Simulator::new(sc.clone(), quiet_config(), vec![]).unwrap();
    // Start with wheel momentum so that friction does real work.
    sim.set_state(PlantState::new(
        memmae::math::quat_identity(),
        Vector3::new(0.01, -0.02, 0.015),
        SVector::from([50.0, -80.0, 120.0]),
    ));
    let h0 = inertial_momentum(&sc, sim.state());
    let mut lp = ClosedLoop::with_default_gains(sim, Maneuver::sinusoidal_default());
    let mut worst: f64 = 0.0;
    let mut worst_norm: f64 = 0.0;
    lp.run(10_000, |s| {
        let h = inertial_momentum(&sc, &s.truth);
        worst = worst.max((h - h0).norm() / h0.norm());
        worst_norm = worst_norm.max((s.truth.q.norm() - 1.0).abs());
    });
    assert!(worst < 1e-9, "relative momentum drift {worst}");
    assert!(worst_norm < 1e-14, "quaternion norm error {worst_norm}");
}

#[test]
fn kinetic_energy_only_decreases_with_motors_off() {
    let sc = Spacecraft::reference();
    let mut sim = Simulator::new(sc.clone(), quiet_config(), vec![]).unwrap();
    sim.set_state(PlantState::new(
        memmae::math::quat_identity(),
        Vector3::new(0.02, -0.01, 0.03),
        SVector::from([100.0, -60.0, 3.0]),
    ));
    let mut e = sc.kinetic_energy(&sim.state().w, &sim.state().wheel_speed);
    let zero = SVector::<f64, 3>::zeros();
    for _ in 0..3000 {
        sim.advance(&zero);
        let e2 = sc.kinetic_energy(&sim.state().w, &sim.state().wheel_speed);
        assert!(e2 <= e + 1e-15 * e, "energy rose from {e} to {e2}");
        e = e2;
    }
}

#[test]
fn slew_settles_within_half_a_degree_before_30_s_with_wheels_below_2500_rpm() {
    let sc = Spacecraft::reference();
    let sim = Simulator::new(sc, SimConfig::default(), vec![]).unwrap();
    let man = Maneuver::Target {
        euler_deg: [60.0, 40.0, 80.0],
    };
    let target = man.attitude(0.0);
    let mut lp = ClosedLoop::with_default_gains(sim, man);
    let mut settle = f64::NAN;
    let mut peak_rpm: f64 = 0.0;
    lp.run(601, |s| {
        let err = quat_angle_between(&s.truth.q, &target).to_degrees();
        if err > 0.5 {
            settle = f64::NAN;
        } else if settle.is_nan() {
            settle = s.measurement.t;
        }
        peak_rpm = peak_rpm.max(s.truth.wheel_speed.abs().max() * 30.0 / std::f64::consts::PI);
    });
    println!("settle {settle} s, peak {peak_rpm} rpm");
    assert!(settle < 30.0, "settle time {settle}");
    assert!(peak_rpm < 2500.0, "peak wheel speed {peak_rpm} rpm");
}

/// Net torque on each wheel over one sample, from the state change:
/// `Js (ΔW + aᵀΔω) / Δt` (the wheel equation of the method docs: Plant, integrated).
fn measured_wheel_torque(kind: FaultKind) -> ([f64; 3], [f64; 3]) {
    let sc = Spacecraft::reference();
    let cfg = SimConfig {
        plant_dt: 0.001,
        sensors: memmae::sim::SensorConfig {
            dt: 0.01,
            ..Default::default()
        },
        ..quiet_config()
    };
    let fault = Fault {
        wheel: 0,
        kind,
        onset: 0.0,
        end: None,
    };
    let mut sim = Simulator::new(sc.clone(), cfg, vec![fault]).unwrap();
    sim.set_state(PlantState::new(
        memmae::math::quat_identity(),
        Vector3::zeros(),
        SVector::from([100.0, -50.0, 30.0]),
    ));
    let x0 = *sim.state();
    sim.advance(&SVector::from([0.05, 0.05, -0.03]));
    let x1 = *sim.state();
    let mut tau = [0.0; 3];
    let mut mid = [0.0; 3];
    for i in 0..3 {
        let a = sc.wheels()[i].axis;
        tau[i] = 0.01 * ((x1.wheel_speed[i] - x0.wheel_speed[i]) + a.dot(&(x1.w - x0.w))) / 0.01;
        mid[i] = 0.5 * (x1.wheel_speed[i] + x0.wheel_speed[i]);
    }
    (tau, mid)
}

#[test]
fn each_fault_kind_changes_the_wheel_as_its_physics_says() {
    // Hand-computed friction at the interval's mid speed; at |W| >= 30 rad/s
    // the smooth sign is 1 to 1e-260 and the Stribeck term is below 1e-15.
    let friction = |b: f64, c: f64, w: f64| b * w + w.signum() * c;
    let cases = [
        (FaultKind::Dead, 0.0, 4e-6, 2e-3),
        (FaultKind::Gain(0.5), 0.025, 4e-6, 2e-3),
        (FaultKind::Viscous(4e-4), 0.05, 4e-4, 2e-3),
        (FaultKind::Coulomb(1e-2), 0.05, 4e-6, 1e-2),
        (FaultKind::Bias(0.02), 0.07, 4e-6, 2e-3),
    ];
    for (kind, motor, b, c) in cases {
        let (tau, mid) = measured_wheel_torque(kind);
        let expected1 = motor - friction(b, c, mid[0]);
        assert!(
            (tau[0] - expected1).abs() < 1e-9,
            "{kind:?}: wheel 1 torque {} vs {}",
            tau[0],
            expected1
        );
        // the other wheels are untouched
        let expected2 = 0.05 - friction(4e-6, 2e-3, mid[1]);
        let expected3 = -0.03 - friction(4e-6, 2e-3, mid[2]);
        assert!((tau[1] - expected2).abs() < 1e-9, "{kind:?}: wheel 2");
        assert!((tau[2] - expected3).abs() < 1e-9, "{kind:?}: wheel 3");
    }
}

#[test]
fn dead_wheel_spins_down_by_friction_alone() {
    let sc = Spacecraft::reference();
    let fault = Fault {
        wheel: 1,
        kind: FaultKind::Dead,
        onset: 0.0,
        end: None,
    };
    let mut sim = Simulator::new(sc, quiet_config(), vec![fault]).unwrap();
    sim.set_state(PlantState::new(
        memmae::math::quat_identity(),
        Vector3::zeros(),
        SVector::from([0.0, 200.0, 0.0]),
    ));
    let big = SVector::from([0.0, 0.2, 0.0]);
    let mut last = 200.0;
    for _ in 0..100 {
        sim.advance(&big); // commands are ignored by a dead wheel
        let w = sim.state().wheel_speed[1];
        assert!(w < last, "a dead wheel must only slow down");
        last = w;
    }
    // 10 s of b W + c at ~200 rad/s against Js (1 - Js/J_y) ≈ Js: about 2.8 rad/s lost.
    let lost = 200.0 - last;
    assert!(lost > 2.0 && lost < 3.5, "lost {lost} rad/s");
}

#[test]
fn intermittent_fault_is_active_only_inside_its_windows() {
    let sc = Spacecraft::reference();
    let faults = vec![
        Fault {
            wheel: 2,
            kind: FaultKind::Dead,
            onset: 1.0,
            end: Some(2.0),
        },
        Fault {
            wheel: 2,
            kind: FaultKind::Dead,
            onset: 3.0,
            end: Some(4.0),
        },
    ];
    let sim = Simulator::new(sc, quiet_config(), faults).unwrap();
    let on: Vec<bool> = [0.5, 1.0, 1.99, 2.0, 2.5, 3.2, 4.0]
        .iter()
        .map(|&t| sim.faulty_at(t)[2])
        .collect();
    assert_eq!(on, [false, true, true, false, false, true, false]);
    assert!(!sim.faulty_at(1.5)[0] && !sim.faulty_at(1.5)[1]);
}

#[test]
fn same_seed_same_bytes_other_seed_other_noise() {
    let run = |seed: u64| {
        let cfg = SimConfig {
            seed,
            ..SimConfig::default()
        };
        let faults = vec![Fault {
            wheel: 0,
            kind: FaultKind::Dead,
            onset: 5.0,
            end: Some(8.0),
        }];
        let sim = Simulator::new(Spacecraft::reference(), cfg, faults).unwrap();
        let mut lp = ClosedLoop::with_default_gains(sim, Maneuver::sinusoidal_default());
        let mut bytes = Vec::new();
        lp.run(200, |s| {
            for v in s
                .measurement
                .gyro
                .iter()
                .chain(s.measurement.wheel_speed.iter())
                .chain(s.cmd.iter())
            {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        });
        bytes
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

#[test]
fn pyramid_of_four_slews_and_conserves_momentum() {
    let sc = Spacecraft::pyramid4();
    let mut sim = Simulator::new(sc.clone(), quiet_config(), vec![]).unwrap();
    sim.set_state(PlantState::new(
        memmae::math::quat_identity(),
        Vector3::zeros(),
        SVector::from([30.0, -20.0, 10.0, 40.0]),
    ));
    let h0 = inertial_momentum(&sc, sim.state());
    let man = Maneuver::Target {
        euler_deg: [60.0, 40.0, 80.0],
    };
    let target = man.attitude(0.0);
    let mut lp = ClosedLoop::with_default_gains(sim, man);
    let mut last_err = 0.0;
    let mut drift: f64 = 0.0;
    lp.run(400, |s| {
        last_err = quat_angle_between(&s.truth.q, &target).to_degrees();
        drift = drift.max((inertial_momentum(&sc, &s.truth) - h0).norm() / h0.norm());
    });
    assert!(last_err < 0.5, "pyramid final error {last_err} deg");
    assert!(drift < 1e-9, "pyramid momentum drift {drift}");
}

#[test]
fn a_later_maneuver_takes_over_at_its_start_and_bad_starts_are_refused() {
    let first = Maneuver::Target {
        euler_deg: [30.0, 0.0, 0.0],
    };
    let second = Maneuver::Target {
        euler_deg: [0.0, 0.0, 50.0],
    };
    let build = || Simulator::new(Spacecraft::reference(), SimConfig::default(), vec![]).unwrap();
    let mut one = ClosedLoop::with_default_gains(build(), first);
    let mut two = ClosedLoop::with_default_gains(build(), first)
        .with_schedule(vec![(40.0, second)])
        .unwrap();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    one.run(801, |s| a.push(s.truth.q));
    two.run(801, |s| b.push(s.truth.q));
    // identical until the second maneuver starts (sample 400 is t = 40 s)
    assert_eq!(a[..=400], b[..=400]);
    let deg = |q, m: &Maneuver| quat_angle_between(q, &m.attitude(0.0)).to_degrees();
    assert!(deg(&a[800], &first) < 0.5 && deg(&b[800], &second) < 0.5);
    assert!(deg(&b[800], &first) > 40.0);
    for bad in [
        vec![(0.0, second)],
        vec![(10.0, second), (5.0, first)],
        vec![(f64::NAN, second)],
    ] {
        let e = ClosedLoop::with_default_gains(build(), first)
            .with_schedule(bad)
            .unwrap_err();
        assert!(e.to_string().contains("maneuvers.start"), "{e}");
    }
}

/// The true wheel speeds and body rates of a closed-loop run of 120 s
/// (wheels spun up, a dead wheel from 30 s to 60 s, disturbances on)
/// integrated in steps of `plant_dt`, and of `smooth_dt` on smooth samples.
fn trajectory(plant_dt: f64, smooth_dt: f64) -> Vec<(SVector<f64, 3>, Vector3<f64>)> {
    let cfg = SimConfig {
        plant_dt,
        smooth_dt,
        seed: 3,
        ..SimConfig::default()
    };
    let faults = vec![Fault {
        wheel: 0,
        kind: FaultKind::Dead,
        onset: 30.05,
        end: Some(60.0),
    }];
    let mut sim = Simulator::new(Spacecraft::reference(), cfg, faults).unwrap();
    // one wheel starts at rest and crosses it again under the maneuver,
    // the others spin
    sim.set_state(PlantState::new(
        memmae::math::quat_identity(),
        Vector3::zeros(),
        SVector::from([0.0, 40.0, -25.0]),
    ));
    let mut lp = ClosedLoop::with_default_gains(sim, Maneuver::sinusoidal_default());
    let mut out = Vec::new();
    lp.run(1200, |s| out.push((s.truth.wheel_speed, s.truth.w)));
    out
}

/// Largest differences in wheel speed and body rate between two trajectories.
fn largest_difference(
    a: &[(SVector<f64, 3>, Vector3<f64>)],
    b: &[(SVector<f64, 3>, Vector3<f64>)],
) -> (f64, f64) {
    a.iter().zip(b).fold((0.0, 0.0), |(dw, db), (x, y)| {
        (dw.max((x.0 - y.0).amax()), db.max((x.1 - y.1).amax()))
    })
}

#[test]
fn smooth_samples_take_longer_steps_at_no_cost_in_accuracy() {
    // the reference: 1 ms steps everywhere
    let reference = trajectory(0.001, 0.001);
    // the longer step on smooth samples alone (1 ms elsewhere) is far
    // below the sensors' noise (0.05 rad/s tachometer, 1e-5 rad/s gyro)
    let smooth_only = largest_difference(&trajectory(0.001, 0.05), &reference);
    assert!(smooth_only.0 > 0.0, "no sample was smooth");
    assert!(
        smooth_only.0 < 1e-5 && smooth_only.1 < 1e-8,
        "smooth steps alone: {smooth_only:?}"
    );
    // the default integrates as accurately as 10 ms steps on every sample
    let fixed = largest_difference(&trajectory(0.01, 0.01), &reference);
    let default = largest_difference(&trajectory(0.01, memmae::sim::SMOOTH_DT), &reference);
    assert!(
        default.0 <= fixed.0 + 1e-5 && default.1 <= fixed.1 + 1e-8,
        "default {default:?} against fixed steps {fixed:?}"
    );
    assert!(fixed.0 < 5e-3 && fixed.1 < 5e-6, "fixed steps: {fixed:?}");
}

#[test]
fn a_smooth_step_that_does_not_divide_the_sample_or_is_below_plant_dt_is_refused() {
    let sc = Spacecraft::reference;
    for (plant_dt, smooth_dt) in [(0.01, 0.03), (0.01, 0.005), (0.01, f64::NAN)] {
        let cfg = SimConfig {
            plant_dt,
            smooth_dt,
            ..SimConfig::default()
        };
        let err = Simulator::new(sc(), cfg, vec![]).unwrap_err().to_string();
        assert!(err.contains("smooth_dt"), "{err}");
    }
    // a step of the sample or longer is one step per sample
    let cfg = SimConfig {
        smooth_dt: 1.0,
        ..SimConfig::default()
    };
    assert!(Simulator::new(sc(), cfg, vec![]).is_ok());
}
