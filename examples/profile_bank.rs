//! Profiling driver: an estimator over 3000 samples of the sinusoidal
//! maneuver with RW1 dead from the start, `reps` times:
//! `cargo build --release --example profile_bank`, then
//! `valgrind --tool=callgrind target/release/examples/profile_bank REPS KIND`
//! (or `perf record`), KIND `emmae` (4 filters, default), `full` (13) or
//! `memmae` (RW1 flagged: one 5-filter bank) or `nominal` (MEMMAE, no fault). `REPS = 0` runs the
//! simulation only, to subtract.
#[path = "../tests/support/mod.rs"]
mod support;
use memmae::estimators::{Diagnoser, Emmae3, EmmaeConfig, EmmaeFull3, Memmae3, MemmaeConfig};
use memmae::models::Spacecraft;

fn main() {
    let mut args = std::env::args().skip(1);
    let reps: usize = args.next().map_or(60, |a| a.parse().unwrap());
    let kind = args.next().unwrap_or_else(|| "emmae".into());
    let dead: &[usize] = if kind == "nominal" { &[] } else { &[0] };
    let s = support::samples::<3>(dead, 3000);
    let mut total = 0u32;
    for _ in 0..reps {
        let sc = Spacecraft::reference();
        let mut d: Box<dyn Diagnoser> = match kind.as_str() {
            "full" => Box::new(EmmaeFull3::new(sc, EmmaeConfig::default()).unwrap()),
            "memmae" | "nominal" => Box::new(Memmae3::new(sc, MemmaeConfig::default()).unwrap()),
            _ => Box::new(Emmae3::new(sc, EmmaeConfig::default()).unwrap()),
        };
        for x in &s {
            total += support::step(d.as_mut(), x).ekf_steps;
        }
    }
    println!("{total}");
}
