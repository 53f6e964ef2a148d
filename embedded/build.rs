//! Puts `memory.x` where the linker finds it and writes the replayed
//! telemetry with memmae's own simulator, on the host: the detection
//! scenario's first 60 s on the reference triad (`snippet3.bin`) and on
//! the 4-wheel pyramid (`snippet4.bin`), and 60 s of the pyramid with a
//! Coulomb fault on a wheel crossing zero speed (`snippet4c.bin`, the
//! filters' stiff path), as `examples/replay.rs` replays.

use std::env;
use std::fs;
use std::path::PathBuf;

use memmae::models::Spacecraft;
use memmae::replay::{coulomb_snippet, detection_snippet};

const SECONDS: f64 = 60.0;

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("memory.x is readable");
    let write = |name: &str, bytes: Vec<u8>| {
        fs::write(out.join(name), bytes).expect("OUT_DIR is writable");
    };
    write(
        "snippet3.bin",
        detection_snippet(Spacecraft::reference(), SECONDS),
    );
    write(
        "snippet4.bin",
        detection_snippet(Spacecraft::pyramid4(), SECONDS),
    );
    write(
        "snippet4c.bin",
        coulomb_snippet(Spacecraft::pyramid4(), SECONDS),
    );
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
}
