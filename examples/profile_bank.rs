//! Profiling driver: EMMAE (4 filters) over 3000 samples with RW1 dead,
//! `reps` times (`cargo build --release --example profile_bank`, then
//! `valgrind --tool=callgrind target/release/examples/profile_bank 3` or
//! `perf record`); `reps = 0` runs the simulation only, to subtract.
#[path = "../tests/support/mod.rs"]
mod support;
use memmae::estimators::{Diagnoser, Emmae3, EmmaeConfig};
use memmae::models::Spacecraft;
fn main() {
    let s = support::samples::<3>(&[0], 3000);
    let mut total = 0u32;
    let reps: usize = std::env::args().nth(1).map_or(60, |a| a.parse().unwrap());
    for _ in 0..reps {
        let mut e = Emmae3::new(Spacecraft::reference(), EmmaeConfig::default()).unwrap();
        for x in &s {
            total += support::step(&mut e as &mut dyn Diagnoser, x).ekf_steps;
        }
    }
    println!("{total}");
}
