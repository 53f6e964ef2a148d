//! Candidate `exp` and `tanh` measured against libm's (issue 14: "an
//! `exp`/`tanh` that is both fast and accurate"). The library does not use
//! them: this probe says what they would be worth.
//!
//! `cargo run --release --example transcendentals`: for each function, the
//! largest and mean distance in units in the last place from libm's result
//! over dense grids of the arguments the wheel law evaluates (the Stribeck
//! `exp(-x²)`, `x²` up to its cut-off of 40, and the smooth sign
//! `tanh(W / W_eps)`), the share of results equal to libm's bit for bit,
//! and the time per call of each in a loop over those arguments (best of
//! seven passes, the two interleaved). The candidates are branch-free on
//! that range (no table: the Cortex-M4F's flash has no room for one):
//!
//! - `exp`: `x = k ln 2 + r` with `k` rounded by the 1.5 · 2⁵² trick and
//!   `ln 2` split in two (Cody-Waite), `e^r` by its Taylor polynomial to
//!   degree 13 (|r| <= ln 2 / 2: truncation below 5e-18), `2^k` from bits;
//! - `tanh`: `1 - 2 / (e^{2|x|} + 1)` from that `exp` for |x| >= ln 2 / 4,
//!   its odd Taylor polynomial to degree 17 below, the sign restored.

use std::hint::black_box;
use std::time::Instant;

// ln 2 in two parts, the first with trailing zero bits (k ln2_hi exact)
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
const LOG2_E: f64 = core::f64::consts::LOG2_E;
const ROUND: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52

/// `e^x` for |x| <= 700.
#[inline(always)]
fn exp_candidate(x: f64) -> f64 {
    let kf = (x * LOG2_E + ROUND) - ROUND;
    let r = (x - kf * LN2_HI) - kf * LN2_LO;
    // Taylor to degree 13, Estrin's scheme (independent products)
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let c = |a: f64, b: f64| a + b * r;
    let p01 = c(1.0, 1.0);
    let p23 = c(1.0 / 2.0, 1.0 / 6.0);
    let p45 = c(1.0 / 24.0, 1.0 / 120.0);
    let p67 = c(1.0 / 720.0, 1.0 / 5040.0);
    let p89 = c(1.0 / 40_320.0, 1.0 / 362_880.0);
    let p1011 = c(1.0 / 3_628_800.0, 1.0 / 39_916_800.0);
    let p1213 = c(1.0 / 479_001_600.0, 1.0 / 6_227_020_800.0);
    let lo = (p01 + p23 * r2) + (p45 + p67 * r2) * r4;
    let hi = (p89 + p1011 * r2) + p1213 * r4;
    let p = lo + hi * r8;
    let k = kf as i64;
    p * f64::from_bits(((1023 + k) as u64) << 52)
}

/// `tanh(x)`.
#[inline(always)]
fn tanh_candidate(x: f64) -> f64 {
    let a = x.abs();
    let t = if a >= 0.25 * core::f64::consts::LN_2 {
        if a > 20.0 {
            1.0
        } else {
            1.0 - 2.0 / (exp_candidate(2.0 * a) + 1.0)
        }
    } else {
        // odd Taylor series: x (1 + x² (c3 + x² (c5 + ...)))
        let z = a * a;
        let c = [
            -1.0 / 3.0,
            2.0 / 15.0,
            -17.0 / 315.0,
            62.0 / 2835.0,
            -1382.0 / 155_925.0,
            21_844.0 / 6_081_075.0,
            -929_569.0 / 638_512_875.0,
            6_404_582.0 / 10_854_718_875.0,
        ];
        let mut p = c[7];
        for &ci in c[..7].iter().rev() {
            p = ci + z * p;
        }
        a + a * z * p
    };
    t.copysign(x)
}

/// Distance in units in the last place between two finite values of one
/// sign.
fn ulps(a: f64, b: f64) -> u64 {
    (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
}

fn accuracy(name: &str, args: &[f64], f: fn(f64) -> f64, reference: fn(f64) -> f64) {
    let (mut worst, mut sum, mut same, mut at) = (0u64, 0u64, 0usize, 0.0);
    for &x in args {
        let d = ulps(f(x), reference(x));
        sum += d;
        same += usize::from(d == 0);
        if d > worst {
            (worst, at) = (d, x);
        }
    }
    println!(
        "{name}: largest {worst} ulp (at {at:.6e}), mean {:.3} ulp, {:.1} % equal to libm's bits",
        sum as f64 / args.len() as f64,
        100.0 * same as f64 / args.len() as f64
    );
}

fn time_per_call(args: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let t = Instant::now();
    let mut acc = 0.0;
    for &x in args {
        acc += f(black_box(x));
    }
    black_box(acc);
    t.elapsed().as_secs_f64() / args.len() as f64 * 1e9
}

fn main() {
    let n = 2_000_000;
    // the Stribeck term's arguments -x², x² in [0, 40]
    let exp_args: Vec<f64> = (0..n).map(|i| -40.0 * i as f64 / n as f64).collect();
    // smooth-sign arguments W / W_eps, |W| < 2 rad/s at W_eps = 0.05 (and a
    // dense grid near zero, where tanh's small-argument branch runs)
    let tanh_args: Vec<f64> = (0..n)
        .map(|i| {
            let u = 2.0 * i as f64 / n as f64 - 1.0;
            if i % 2 == 0 {
                40.0 * u
            } else {
                0.3 * u
            }
        })
        .collect();
    accuracy("exp, x in [-40, 0]", &exp_args, exp_candidate, libm::exp);
    accuracy(
        "tanh, x in [-40, 40]",
        &tanh_args,
        tanh_candidate,
        libm::tanh,
    );
    for (name, args, candidate, reference) in [
        (
            "exp",
            &exp_args,
            exp_candidate as fn(f64) -> f64,
            libm::exp as fn(f64) -> f64,
        ),
        ("tanh", &tanh_args, tanh_candidate, libm::tanh),
    ] {
        let (mut best_c, mut best_l) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..7 {
            best_l = best_l.min(time_per_call(args, reference));
            best_c = best_c.min(time_per_call(args, candidate));
        }
        println!(
            "{name}: libm {best_l:.2} ns a call, candidate {best_c:.2} ns ({:.2}x)",
            best_l / best_c
        );
    }
}
