//! The host half of the embedded check (`make embedded`): replays the
//! detection scenario's first 60 s through MEMMAE on the reference triad
//! and on the 4-wheel pyramid (and on the triad without the reported
//! `κ, β`, `report_estimate = 0`), and 60 s of the pyramid with a Coulomb
//! fault on a wheel crossing zero speed (the filters' stiff path), and
//! prints every event and the checksum of
//! every report, in the lines the firmware in `embedded/` prints on the
//! emulated Cortex-M4F. Run with `cargo run --release --example replay`.

use memmae::estimators::{Memmae, MemmaeConfig};
use memmae::models::Spacecraft;
use memmae::replay::{coulomb_snippet, detection_snippet, row, rows, Checksum, EventLine};

/// Seconds of the detection scenario replayed (RW1, then RW1 + RW2 dead).
const SECONDS: f64 = 60.0;

fn replay<const N: usize, const SS: usize, const OS: usize>(
    name: &str,
    sc: Spacecraft<N>,
    cfg: MemmaeConfig,
    snippet: &[u8],
) {
    let mut fdd = Memmae::<N, SS, OS>::new(sc, cfg).expect("the preset's configuration is valid");
    let mut sum = Checksum::new();
    let n = rows(snippet, N);
    println!("replay {name}");
    for k in 0..n {
        let (t, gyro, speeds, cmds) = row::<N>(snippet, k);
        let report = fdd.step(t, &gyro, &speeds, &cmds).expect("finite data");
        sum.report(report);
        for e in report.events() {
            println!("{}", EventLine { t, event: e });
        }
    }
    println!("steps {n}");
    println!("checksum {:016x}", sum.value());
}

fn main() {
    let default = MemmaeConfig::default();
    let three = detection_snippet(Spacecraft::reference(), SECONDS);
    let four = detection_snippet(Spacecraft::pyramid4(), SECONDS);
    replay::<3, 7, 6>("reference", Spacecraft::reference(), default, &three);
    replay::<4, 8, 7>("pyramid4", Spacecraft::pyramid4(), default, &four);
    // a flight build's choice: no reported kappa, beta estimate
    let mut lean = default;
    lean.detector.report_estimate = false;
    replay::<3, 7, 6>("reference_lean", Spacecraft::reference(), lean, &three);
    // a Coulomb fault on a wheel crossing zero speed: the stiff path
    let coulomb = coulomb_snippet(Spacecraft::pyramid4(), SECONDS);
    replay::<4, 8, 7>(
        "pyramid4_coulomb",
        Spacecraft::pyramid4(),
        default,
        &coulomb,
    );
}
