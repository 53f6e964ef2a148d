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
    soft_float();
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
}

/// Links libgcc's double-precision routines (object files in the
/// directory `MEMMAE_SOFTFLOAT` names, from `softfloat.sh`) in place of
/// compiler_builtins' generic Rust ones; object files on the command line
/// are linked whole, so their symbols are the ones the image uses. Both
/// are IEEE 754 correctly rounded, so every result is the same bit for
/// bit; only the instructions per operation change. The firmware prints
/// which routines it holds (`MEMMAE_SOFTFLOAT_ROUTINES`).
fn soft_float() {
    println!("cargo:rerun-if-env-changed=MEMMAE_SOFTFLOAT");
    let dir = env::var_os("MEMMAE_SOFTFLOAT").filter(|d| !d.is_empty());
    let mut routines = String::from("compiler_builtins");
    if let Some(dir) = dir {
        let dir = PathBuf::from(dir);
        let mut objects: Vec<PathBuf> = fs::read_dir(&dir)
            .expect("MEMMAE_SOFTFLOAT is a directory")
            .map(|e| e.expect("MEMMAE_SOFTFLOAT is readable").path())
            .filter(|p| p.extension().is_some_and(|x| x == "o"))
            .collect();
        objects.sort();
        for o in &objects {
            println!("cargo:rustc-link-arg-bins={}", o.display());
            println!("cargo:rerun-if-changed={}", o.display());
        }
        routines = fs::read_to_string(dir.join("version"))
            .map(|v| format!("libgcc {}", v.trim()))
            .unwrap_or_else(|_| "libgcc".into());
    }
    println!("cargo:rustc-env=MEMMAE_SOFTFLOAT_ROUTINES={routines}");
}
