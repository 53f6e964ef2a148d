//! `libm`'s `exp` and `tanh` for a [`Pack`] of four `f64` lanes, bit for
//! bit: every branch of the scalar routine is computed for every lane and
//! the lane's own branch selected, so the code is straight-line and maps
//! to the host's vector units (four lanes per AVX2 instruction where a
//! caller is compiled for it, [`super::pack_model`]). The operations and
//! their order are `libm`'s (FreeBSD's `e_exp.c`, `s_expm1.c` and
//! `s_tanh.c`), and IEEE arithmetic rounds each lane as it rounds the
//! scalar, so each lane equals the scalar routine's result exactly
//! (tested over the whole range of arguments). Arguments outside the range
//! the straight-line code covers (`exp` beyond ±708, NaN) are handed to
//! the scalar routine, lane by lane.

use super::lanes::{Pack, LANES};

const LN2HI: f64 = 6.931_471_803_691_238_164_90e-01;
const LN2LO: f64 = 1.908_214_929_270_587_700_02e-10;
const INVLN2: f64 = 1.442_695_040_888_963_387_00e+00;
const P1: f64 = 1.666_666_666_666_660_190_37e-01;
const P2: f64 = -2.777_777_777_701_559_338_42e-03;
const P3: f64 = 6.613_756_321_437_934_361_17e-05;
const P4: f64 = -1.653_390_220_546_525_153_90e-06;
const P5: f64 = 4.138_136_797_057_238_460_39e-08;
const Q1: f64 = -3.333_333_333_333_313_164_28e-02;
const Q2: f64 = 1.587_301_587_254_814_601_65e-03;
const Q3: f64 = -7.936_507_578_674_879_424_73e-05;
const Q4: f64 = 4.008_217_827_329_362_395_52e-06;
const Q5: f64 = -2.010_992_181_836_243_713_26e-07;

/// The high word of `|x|` and the sign of `x`.
#[inline(always)]
fn high_word(x: f64) -> (u32, bool) {
    let bits = x.to_bits();
    (((bits >> 32) as u32) & 0x7fff_ffff, (bits >> 63) != 0)
}

/// `2^k` for `k` in `-1022..=1023`.
#[inline(always)]
fn two_to(k: i32) -> f64 {
    f64::from_bits(((0x3ff + k) as u64) << 52)
}

/// `libm::exp(x)` for `|x| < 708.39` (high word below `0x4086232b`),
/// straight-line.
#[inline(always)]
fn exp_in_range(x: f64) -> f64 {
    let (hx, neg) = high_word(x);
    let rounded = (INVLN2 * x + if neg { -0.5 } else { 0.5 }) as i32;
    let one = if neg { -1 } else { 1 };
    let k = if hx >= 0x3ff0_a2b2 {
        rounded
    } else if hx > 0x3fd6_2e42 {
        one
    } else {
        0
    };
    // with k = 0 these are `hi = x`, `lo = 0`, `x - lo = x` exactly
    let kf = k as f64;
    let hi = x - kf * LN2HI;
    let lo = kf * LN2LO;
    let r = hi - lo;
    let xx = r * r;
    let c = r - xx * (P1 + xx * (P2 + xx * (P3 + xx * (P4 + xx * P5))));
    let y = 1. + (r * c / (2. - c) - lo + hi);
    // scalbn(y, k) is one exact multiplication in this range; y·2⁰ = y
    let reduced = y * two_to(k);
    if hx > 0x3e30_0000 {
        reduced
    } else {
        1. + x
    }
}

/// `libm::expm1(a)` for `|a| ≤ 40`, straight-line (what `tanh` asks of
/// it: `2|x|` up to 40, or `−2|x|` down to −0.51).
#[inline(always)]
fn expm1_small(a: f64) -> f64 {
    let (hx, neg) = high_word(a);
    let rounded = (INVLN2 * a + if neg { -0.5 } else { 0.5 }) as i32;
    let one = if neg { -1 } else { 1 };
    let k = if hx > 0x3fd6_2e42 {
        if hx < 0x3ff0_a2b2 {
            one
        } else {
            rounded
        }
    } else {
        0
    };
    // k = ±1: `a ∓ LN2_HI`, `±LN2_LO`, as the scalar's own branch; k = 0:
    // `x = a` and `c = 0` exactly
    let t = k as f64;
    let hi = a - t * LN2HI;
    let lo = t * LN2LO;
    let x = hi - lo;
    let c = (hi - x) - lo;
    let hfx = 0.5 * x;
    let hxs = x * hfx;
    let r1 = 1.0 + hxs * (Q1 + hxs * (Q2 + hxs * (Q3 + hxs * (Q4 + hxs * Q5))));
    let t3 = 3.0 - r1 * hfx;
    let e0 = hxs * ((r1 - t3) / (6.0 - x * t3));
    let at_zero = x - (x * e0 - hxs);
    let e = x * (e0 - c) - c - hxs;
    let at_minus_one = 0.5 * (x - e) - 0.5;
    let at_one = if x < -0.25 {
        -2.0 * (e - (x + 0.5))
    } else {
        1.0 + 2.0 * (x - e)
    };
    let twopk = two_to(k);
    let far = (x - e + 1.0) * twopk - 1.0;
    let uf = two_to(-k);
    let below_20 = (x - e + (1.0 - uf)) * twopk;
    let from_20 = (x - (e + uf) + 1.0) * twopk;
    let general = if !(0..=56).contains(&k) {
        far
    } else if k < 20 {
        below_20
    } else {
        from_20
    };
    let reduced = match k {
        0 => at_zero,
        -1 => at_minus_one,
        1 => at_one,
        _ => general,
    };
    if hx < 0x3c90_0000 {
        a
    } else {
        reduced
    }
}

/// `libm::tanh(x)`, straight-line for every `x` (NaN included).
#[inline(always)]
fn tanh_one(x: f64) -> f64 {
    let bits = x.to_bits();
    let sign = bits >> 63 != 0;
    let ax = f64::from_bits(bits & !(1 << 63));
    let w = (bits >> 32) as u32 & 0x7fff_ffff;
    let saturated = w > 0x4034_0000;
    let large = w > 0x3fe1_93ea;
    let middle = w > 0x3fd0_58ae;
    // the argument of expm1 in the branch taken (0 where none is: the
    // saturated and subnormal lanes)
    let a = if saturated {
        0.0
    } else if middle {
        2.0 * ax
    } else {
        -2.0 * ax
    };
    let e = expm1_small(a);
    let t = if saturated {
        1.0 - 0.0 / ax
    } else if large {
        1.0 - 2.0 / (e + 2.0)
    } else if middle {
        e / (e + 2.0)
    } else if w >= 0x0010_0000 {
        -e / (e + 2.0)
    } else {
        ax
    };
    if sign {
        -t
    } else {
        t
    }
}

/// `libm::exp` of each lane.
#[inline(always)]
pub(crate) fn exp(x: Pack) -> Pack {
    let mut y = Pack(x.0.map(exp_in_range));
    let mut outside = false;
    for v in x.0 {
        // beyond ±708.39 or NaN (the high word compares NaN as large)
        outside |= high_word(v).0 >= 0x4086_232b;
    }
    if outside {
        for l in 0..LANES {
            if high_word(x.0[l]).0 >= 0x4086_232b {
                y.0[l] = libm::exp(x.0[l]);
            }
        }
    }
    y
}

/// `libm::tanh` of each lane.
#[inline(always)]
pub(crate) fn tanh(x: Pack) -> Pack {
    Pack(x.0.map(tanh_one))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Arguments spread over every branch's range: uniform in each binade
    /// from 2^-1074 to 2^10, both signs, and the branch boundaries' high
    /// words with random low words, and the specials.
    fn arguments(n: usize) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let mut v = vec![
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            5e-324,
            708.39,
            -708.39,
            709.8,
            -745.2,
            20.0,
            -20.0,
            40.0,
        ];
        let words: [u32; 12] = [
            0x3ff0_a2b2,
            0x3fd6_2e42,
            0x3e30_0000,
            0x3c90_0000,
            0x4034_0000,
            0x3fe1_93ea,
            0x3fd0_58ae,
            0x0010_0000,
            0x4043_687a,
            0x4086_232b,
            0x3fd0_0000,
            0x3ff0_0000,
        ];
        for &w in &words {
            for d in [-1i64, 0, 1] {
                for _ in 0..200 {
                    let hi = (i64::from(w) + d) as u64;
                    let bits = (hi << 32) | u64::from(rng.random::<u32>());
                    v.push(f64::from_bits(bits));
                    v.push(-f64::from_bits(bits));
                }
            }
        }
        while v.len() < n {
            let e: i32 = rng.random_range(-1074..10);
            let m: f64 = rng.random_range(1.0..2.0);
            let x = m * 2f64.powi(e);
            v.push(if rng.random::<bool>() { x } else { -x });
        }
        v
    }

    fn check(name: &str, lanes: impl Fn(Pack) -> Pack, scalar: impl Fn(f64) -> f64) {
        let xs = arguments(400_000);
        for chunk in xs.chunks_exact(LANES) {
            let got = lanes(Pack(core::array::from_fn(|l| chunk[l])));
            for l in 0..LANES {
                let want = scalar(chunk[l]);
                assert!(
                    got.0[l].to_bits() == want.to_bits() || (got.0[l].is_nan() && want.is_nan()),
                    "{name}({:e}) = {:e}, libm {:e}",
                    chunk[l],
                    got.0[l],
                    want
                );
            }
        }
    }

    #[test]
    fn lanes_equal_libm_bit_for_bit() {
        check("exp", exp, libm::exp);
        check("tanh", tanh, libm::tanh);
    }

    #[test]
    fn expm1_equals_libm_where_tanh_uses_it() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..400_000 {
            let a: f64 = if rng.random::<bool>() {
                rng.random_range(-0.52..40.0)
            } else {
                rng.random_range(-0.52..0.52) * 2f64.powi(-rng.random_range(0..60))
            };
            assert_eq!(expm1_small(a).to_bits(), libm::expm1(a).to_bits(), "expm1({a:e})");
        }
    }
}
