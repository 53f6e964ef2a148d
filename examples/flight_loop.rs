//! MEMMAE in a flight-software-style fixed-rate loop.
//!
//! Everything inside [`FlightSoftware`] uses only the crate's `no_std` API
//! (models, controller, estimators; no heap, no simulator): this is the part
//! a flight computer links. The plant here is a bare RK4 integration of the
//! same models standing in for the real spacecraft, with RW2 losing its motor
//! at t = 20 s. Run with `cargo run --release --example flight_loop`.

use memmae::estimators::{Decision, Memmae3, MemmaeConfig};
use memmae::math::quat_identity;
use memmae::models::dynamics::{derivative, PlantState};
use memmae::models::{Spacecraft, WheelHealth};
use memmae::sim::{AttitudeController, ControllerGains, Maneuver};
use nalgebra::{SVector, Vector3};

/// The onboard part: controller + FDD, fixed size, no allocation.
struct FlightSoftware {
    sc: Spacecraft<3>,
    controller: AttitudeController<3>,
    fdd: Memmae3,
    maneuver: Maneuver,
}

impl FlightSoftware {
    fn new() -> Self {
        let sc = Spacecraft::reference();
        let gains = ControllerGains::from_bandwidth(&sc, 0.4, 1.0);
        // the reported kappa, beta estimate serves plots, not the test:
        // without it a nominal step costs a sixth less on a processor
        // without a double-precision FPU
        let mut cfg = MemmaeConfig::default();
        cfg.detector.report_estimate = false;
        Self {
            controller: AttitudeController::new(&sc, gains),
            fdd: Memmae3::new(sc.clone(), cfg).expect("valid configuration"),
            maneuver: Maneuver::sinusoidal_default(),
            sc,
        }
    }

    /// One 10 Hz cycle: sensors in, wheel commands and FDD report out.
    fn cycle(
        &mut self,
        t: f64,
        gyro: &Vector3<f64>,
        q: &memmae::math::Quat,
        wheels: &SVector<f64, 3>,
    ) -> (SVector<f64, 3>, u32, Option<Decision>) {
        let (q_ref, w_ref) = self.maneuver.reference(t);
        let cmd = self
            .controller
            .update(&self.sc, 0.1, q, gyro, &q_ref, &w_ref);
        let out = self
            .fdd
            .step(t, gyro, wheels, &cmd)
            .expect("finite sensor data");
        let decision = out
            .wheels()
            .iter()
            .find_map(|w| w.diagnosis.map(|d| d.decision));
        (cmd, out.mode, decision)
    }
}

fn main() {
    let mut fsw = FlightSoftware::new();
    let sc = Spacecraft::reference();
    let mut x = PlantState::new(quat_identity(), Vector3::zeros(), SVector::zeros());
    let mut last_mode = 0;
    for k in 0..400u32 {
        let t = f64::from(k) * 0.1;
        let (cmd, mode, decision) = fsw.cycle(t, &x.w, &x.q, &x.wheel_speed);
        if mode != last_mode {
            let names: Vec<String> = (0..3)
                .filter(|i| mode & (1 << i) != 0)
                .map(|i| format!("RW{}", i + 1))
                .collect();
            let names = if names.is_empty() {
                "none".to_string()
            } else {
                names.join("+")
            };
            println!("t = {t:5.1} s: flagged wheels {names}");
            last_mode = mode;
        }
        if let Some(Decision::Causes(set)) = decision {
            if k % 50 == 0 {
                let letters: Vec<&str> = set.iter().map(|c| c.letter()).collect();
                println!("t = {t:5.1} s: cause {}", letters.join("|"));
            }
        }
        // the "real" spacecraft: RW2's motor dies at 20 s
        let mut health: [WheelHealth; 3] =
            core::array::from_fn(|i| WheelHealth::nominal(&sc.wheels()[i]));
        health[1].dead = t >= 20.0;
        for _ in 0..10 {
            let h = 0.01;
            let f = |s: &PlantState<3>| derivative(&sc, s, &cmd, &health, &Vector3::zeros());
            let k1 = f(&x);
            let k2 = f(&x.advanced(&k1, h / 2.0));
            let k3 = f(&x.advanced(&k2, h / 2.0));
            let k4 = f(&x.advanced(&k3, h));
            x = x
                .advanced(&k1, h / 6.0)
                .advanced(&k2, h / 3.0)
                .advanced(&k3, h / 3.0)
                .advanced(&k4, h / 6.0);
            x.q /= x.q.norm();
        }
    }
}
