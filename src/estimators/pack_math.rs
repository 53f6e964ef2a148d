//! `libm`'s `exp`, `tanh` and `log` for four `f64` lanes in an AVX register, bit
//! for bit, for the filters' propagation in packs ([`super::pack_model`],
//! through [`super::lanes::Vector`]).
//!
//! Each computes every branch of the scalar routine for every lane in
//! AVX2 instructions and selects each lane's own: straight-line code, four
//! lanes per instruction. The operations and their order are `libm`'s
//! (FreeBSD's `e_exp.c`, `s_expm1.c`, `s_tanh.c` and `e_log.c`: the same reduction,
//! polynomials and reconstruction, `scalbn` as the one exact
//! multiplication it is in this range), and IEEE arithmetic rounds each
//! lane as it rounds the scalar, so each lane equals the scalar routine's
//! result exactly (tested over every branch's range and the specials).
//! Arguments of `exp` outside the straight-line range (beyond ±708, NaN),
//! and those of `log` that are not positive normal numbers, are handed to
//! the scalar routine, lane by lane. (Without AVX2 a pack
//! calls `libm` lane by lane.)

use super::lanes::{Pack, LANES};

// libm's constants, by their bits (as its sources give them)
const LN2HI: f64 = f64::from_bits(0x3fe62e42_fee00000);
const LN2LO: f64 = f64::from_bits(0x3dea39ef_35793c76);
const INVLN2: f64 = f64::from_bits(0x3ff71547_652b82fe);
const P1: f64 = f64::from_bits(0x3fc55555_5555553e);
const P2: f64 = f64::from_bits(0xbf66c16c_16bebd93);
const P3: f64 = f64::from_bits(0x3f11566a_af25de2c);
const P4: f64 = f64::from_bits(0xbebbbd41_c5d26bf1);
const P5: f64 = f64::from_bits(0x3e663769_72bea4d0);
const Q1: f64 = f64::from_bits(0xbfa11111_111110f4);
const Q2: f64 = f64::from_bits(0x3f5a01a0_19fe5585);
const Q3: f64 = f64::from_bits(0xbf14ce19_9eaadbb7);
const Q4: f64 = f64::from_bits(0x3ed0cfca_86e65239);
const Q5: f64 = f64::from_bits(0xbe8afdb7_6e09c32d);
// libm's `log` (FreeBSD's `e_log.c`)
const LG1: f64 = f64::from_bits(0x3fe55555_55555593);
const LG2: f64 = f64::from_bits(0x3fd99999_9997fa04);
const LG3: f64 = f64::from_bits(0x3fd24924_94229359);
const LG4: f64 = f64::from_bits(0x3fcc71c5_1d8e78af);
const LG5: f64 = f64::from_bits(0x3fc74664_96cb03de);
const LG6: f64 = f64::from_bits(0x3fc39a09_d078c69f);
const LG7: f64 = f64::from_bits(0x3fc2f112_df3e5244);

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
pub(crate) mod avx2 {
    //! `libm`'s `exp`, `expm1` and `tanh` in AVX2 intrinsics, every
    //! branch for every lane, each lane's own selected (`pick`).
    use core::arch::x86_64::*;

    use super::*;

    pub(crate) type V = __m256d;

    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn load(p: Pack) -> V {
        // SAFETY: a Pack is four f64, 32-byte aligned
        unsafe { _mm256_load_pd(p.0.as_ptr()) }
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn store(v: V) -> Pack {
        let mut p = Pack([0.0; LANES]);
        // SAFETY: as in `load`
        unsafe { _mm256_store_pd(p.0.as_mut_ptr(), v) };
        p
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn set(v: f64) -> V {
        _mm256_set1_pd(v)
    }

    /// The high word of `|x|`, in each 64-bit lane.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn high_word(x: V) -> __m256i {
        _mm256_and_si256(
            _mm256_srli_epi64::<32>(_mm256_castpd_si256(x)),
            _mm256_set1_epi64x(0x7fff_ffff),
        )
    }

    /// All ones where the lane of `w` is above `c`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn above(w: __m256i, c: i64) -> V {
        _mm256_castsi256_pd(_mm256_cmpgt_epi64(w, _mm256_set1_epi64x(c)))
    }

    /// All ones where the lane's sign bit is set.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn negative(x: V) -> V {
        _mm256_castsi256_pd(_mm256_cmpgt_epi64(
            _mm256_setzero_si256(),
            _mm256_castpd_si256(x),
        ))
    }

    /// `a` where `m`, else `b`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn pick(m: V, a: V, b: V) -> V {
        _mm256_blendv_pd(b, a, m)
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn add(a: V, b: V) -> V {
        _mm256_add_pd(a, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn sub(a: V, b: V) -> V {
        _mm256_sub_pd(a, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn mul(a: V, b: V) -> V {
        _mm256_mul_pd(a, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn div(a: V, b: V) -> V {
        _mm256_div_pd(a, b)
    }
    #[inline]
    #[target_feature(enable = "avx2")]
    fn flip(a: V) -> V {
        _mm256_xor_pd(a, set(-0.0))
    }

    /// `(v as i32) as f64` for `|v| < 2^31`: truncation toward zero, `+0`
    /// for a result of zero.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn trunc(v: V) -> V {
        add(
            _mm256_round_pd::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(v),
            _mm256_setzero_pd(),
        )
    }

    /// `2^k` for integers `k` in `-1022..=1023` held in `f64`: `k + 1023 +
    /// 2^52` holds `k + 1023` in its low mantissa bits, which the shift
    /// moves into the exponent.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn two_to(k: V) -> V {
        let b = _mm256_castpd_si256(add(k, set(1023.0 + 4_503_599_627_370_496.0)));
        _mm256_castsi256_pd(_mm256_slli_epi64::<52>(b))
    }

    /// `libm::exp` of each lane.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn exp(x: V) -> V {
        let xp = store(x);
        let hx = high_word(x);
        let neg = negative(x);
        let rounded = trunc(add(mul(set(INVLN2), x), pick(neg, set(-0.5), set(0.5))));
        let one = pick(neg, set(-1.0), set(1.0));
        let k = pick(
            above(hx, 0x3ff0_a2b2 - 1),
            rounded,
            pick(above(hx, 0x3fd6_2e42), one, _mm256_setzero_pd()),
        );
        let hi = sub(x, mul(k, set(LN2HI)));
        let lo = mul(k, set(LN2LO));
        let r = sub(hi, lo);
        let xx = mul(r, r);
        let poly = add(
            set(P1),
            mul(
                xx,
                add(
                    set(P2),
                    mul(xx, add(set(P3), mul(xx, add(set(P4), mul(xx, set(P5)))))),
                ),
            ),
        );
        let c = sub(r, mul(xx, poly));
        let y = add(set(1.0), add(sub(div(mul(r, c), sub(set(2.0), c)), lo), hi));
        let reduced = mul(y, two_to(k));
        let y = pick(above(hx, 0x3e30_0000), reduced, add(set(1.0), x));
        let outside = _mm256_movemask_pd(above(hx, 0x4086_232b - 1));
        if outside == 0 {
            return y;
        }
        let mut out = store(y);
        for l in 0..LANES {
            if outside & (1 << l) != 0 {
                out.0[l] = libm::exp(xp.0[l]);
            }
        }
        load(out)
    }

    /// `libm::log` of each lane. Positive normal arguments take the
    /// straight-line path (libm's reduction to `[√2/2, √2]` on the high
    /// word, its polynomial, `k` held in `f64`: an integer, exact); zero,
    /// subnormals, negatives, infinity and NaN are handed to the scalar
    /// routine, lane by lane.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn log(x: V) -> V {
        let bits = _mm256_castpd_si256(x);
        // the high word with its sign: normal positive is 0x0010_0000 to
        // 0x7fef_ffff (a negative lane's word is above 0x7fff_ffff)
        let hx = _mm256_srli_epi64::<32>(bits);
        let lo_ok = _mm256_cmpgt_epi64(hx, _mm256_set1_epi64x(0x000f_ffff));
        let hi_ok = _mm256_cmpgt_epi64(_mm256_set1_epi64x(0x7ff0_0000), hx);
        let normal = _mm256_castsi256_pd(_mm256_and_si256(lo_ok, hi_ok));
        // hx += 0x3ff00000 - 0x3fe6a09e; k = (hx >> 20) - 0x3ff
        let hx = _mm256_add_epi64(hx, _mm256_set1_epi64x(0x3ff0_0000 - 0x3fe6_a09e));
        let biased = _mm256_srli_epi64::<20>(hx);
        // (hx >> 20) as f64 through 2^52's mantissa, then less 0x3ff: exact
        let two52 = 4_503_599_627_370_496.0;
        let e = _mm256_castsi256_pd(_mm256_or_si256(biased, _mm256_castpd_si256(set(two52))));
        let dk = sub(sub(e, set(two52)), set(1023.0));
        // hx = (hx & 0x000fffff) + 0x3fe6a09e, the low word kept
        let hx = _mm256_add_epi64(
            _mm256_and_si256(hx, _mm256_set1_epi64x(0x000f_ffff)),
            _mm256_set1_epi64x(0x3fe6_a09e),
        );
        let low = _mm256_and_si256(bits, _mm256_set1_epi64x(0xffff_ffff));
        let x = _mm256_castsi256_pd(_mm256_or_si256(_mm256_slli_epi64::<32>(hx), low));
        let f = sub(x, set(1.0));
        let hfsq = mul(mul(set(0.5), f), f);
        let s = div(f, add(set(2.0), f));
        let z = mul(s, s);
        let w = mul(z, z);
        let t1 = mul(w, add(set(LG2), mul(w, add(set(LG4), mul(w, set(LG6))))));
        let t2 = mul(
            z,
            add(
                set(LG1),
                mul(w, add(set(LG3), mul(w, add(set(LG5), mul(w, set(LG7)))))),
            ),
        );
        let r = add(t2, t1);
        let y = add(
            add(sub(add(mul(s, add(hfsq, r)), mul(dk, set(LN2LO))), hfsq), f),
            mul(dk, set(LN2HI)),
        );
        let special = !_mm256_movemask_pd(normal) & 0b1111;
        if special == 0 {
            return y;
        }
        let xp = store(_mm256_castsi256_pd(bits));
        let mut out = store(y);
        for l in 0..LANES {
            if special & (1 << l) != 0 {
                out.0[l] = libm::log(xp.0[l]);
            }
        }
        load(out)
    }

    /// `libm::expm1` of each lane for `|a| ≤ 40` (what `tanh` asks of it:
    /// `2|x|` up to 40, or `−2|x|` down to −0.51), `k` held in `f64`
    /// (small integers, exact).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn expm1_small(a: V) -> V {
        let hx = high_word(a);
        let neg = negative(a);
        let rounded = trunc(add(mul(set(INVLN2), a), pick(neg, set(-0.5), set(0.5))));
        let one = pick(neg, set(-1.0), set(1.0));
        let near = _mm256_castsi256_pd(_mm256_cmpgt_epi64(_mm256_set1_epi64x(0x3ff0_a2b2), hx));
        let k = pick(
            above(hx, 0x3fd6_2e42),
            pick(near, one, rounded),
            _mm256_setzero_pd(),
        );
        let hi = sub(a, mul(k, set(LN2HI)));
        let lo = mul(k, set(LN2LO));
        let x = sub(hi, lo);
        let c = sub(sub(hi, x), lo);
        let hfx = mul(set(0.5), x);
        let hxs = mul(x, hfx);
        let q = add(
            set(Q1),
            mul(
                hxs,
                add(
                    set(Q2),
                    mul(hxs, add(set(Q3), mul(hxs, add(set(Q4), mul(hxs, set(Q5)))))),
                ),
            ),
        );
        let r1 = add(set(1.0), mul(hxs, q));
        let t3 = sub(set(3.0), mul(r1, hfx));
        let e0 = mul(hxs, div(sub(r1, t3), sub(set(6.0), mul(x, t3))));
        let at_zero = sub(x, sub(mul(x, e0), hxs));
        let e = sub(sub(mul(x, sub(e0, c)), c), hxs);
        let at_minus_one = sub(mul(set(0.5), sub(x, e)), set(0.5));
        let at_one = pick(
            _mm256_cmp_pd::<_CMP_LT_OQ>(x, set(-0.25)),
            mul(set(-2.0), sub(e, add(x, set(0.5)))),
            add(set(1.0), mul(set(2.0), sub(x, e))),
        );
        let twopk = two_to(k);
        let far = sub(mul(add(sub(x, e), set(1.0)), twopk), set(1.0));
        let uf = two_to(flip(k));
        let below_20 = mul(add(sub(x, e), sub(set(1.0), uf)), twopk);
        let from_20 = mul(add(sub(x, add(e, uf)), set(1.0)), twopk);
        let outer = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_LT_OQ>(k, _mm256_setzero_pd()),
            _mm256_cmp_pd::<_CMP_GT_OQ>(k, set(56.0)),
        );
        let general = pick(
            outer,
            far,
            pick(_mm256_cmp_pd::<_CMP_LT_OQ>(k, set(20.0)), below_20, from_20),
        );
        let reduced = pick(
            _mm256_cmp_pd::<_CMP_EQ_OQ>(k, _mm256_setzero_pd()),
            at_zero,
            pick(
                _mm256_cmp_pd::<_CMP_EQ_OQ>(k, set(-1.0)),
                at_minus_one,
                pick(_mm256_cmp_pd::<_CMP_EQ_OQ>(k, set(1.0)), at_one, general),
            ),
        );
        let tiny = _mm256_castsi256_pd(_mm256_cmpgt_epi64(_mm256_set1_epi64x(0x3c90_0000), hx));
        pick(tiny, a, reduced)
    }

    /// [`expm1_small`] of a pack (for the tests).
    #[cfg(test)]
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn expm1_pack(a: Pack) -> Pack {
        store(expm1_small(load(a)))
    }

    /// `libm::tanh` of each lane (NaN included).
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn tanh(x: V) -> V {
        let sign = negative(x);
        let ax = _mm256_andnot_pd(set(-0.0), x);
        let w = high_word(ax);
        let saturated = above(w, 0x4034_0000);
        let large = above(w, 0x3fe1_93ea);
        let middle = above(w, 0x3fd0_58ae);
        let normal = above(w, 0x0010_0000 - 1);
        let at_saturation = sub(set(1.0), div(_mm256_setzero_pd(), ax));
        // the common case, every lane beyond 20 (a spinning wheel's smooth
        // sign): no expm1 to compute
        if _mm256_movemask_pd(saturated) == 0b1111 {
            return pick(sign, flip(at_saturation), at_saturation);
        }
        let a = pick(
            saturated,
            _mm256_setzero_pd(),
            pick(middle, mul(set(2.0), ax), mul(set(-2.0), ax)),
        );
        let e = expm1_small(a);
        let e2 = add(e, set(2.0));
        // (−e)/(e + 2) is −(e/(e + 2)) exactly: one division for both
        let q = div(e, e2);
        let t = pick(
            saturated,
            at_saturation,
            pick(
                large,
                sub(set(1.0), div(set(2.0), e2)),
                pick(middle, q, pick(normal, flip(q), ax)),
            ),
        );
        pick(sign, flip(t), t)
    }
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
        let words: [u32; 14] = [
            0x3fe6_a09e,
            0x7fe0_0000,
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
        let mut xs = arguments(400_000);
        // and packs whose lanes share a branch (the straight-line code's
        // shortcuts where every lane is saturated or beyond the cutoff)
        let (big, small): (Vec<f64>, Vec<f64>) = xs.iter().partition(|x| x.abs() > 20.0);
        xs.extend(big);
        xs.extend(small);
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
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor supports AVX2
            #[allow(unsafe_code)]
            unsafe {
                check(
                    "avx2 exp",
                    |x| avx2::store(avx2::exp(avx2::load(x))),
                    libm::exp,
                );
                check(
                    "avx2 tanh",
                    |x| avx2::store(avx2::tanh(avx2::load(x))),
                    libm::tanh,
                );
                check(
                    "avx2 log",
                    |x| avx2::store(avx2::log(avx2::load(x))),
                    libm::log,
                );
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn expm1_equals_libm_where_tanh_uses_it() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..100_000 {
            let a: [f64; LANES] = core::array::from_fn(|_| {
                if rng.random::<bool>() {
                    rng.random_range(-0.52..40.0)
                } else {
                    rng.random_range(-0.52..0.52) * 2f64.powi(-rng.random_range(0..60))
                }
            });
            // SAFETY: the processor supports AVX2
            #[allow(unsafe_code)]
            let got = unsafe { avx2::expm1_pack(Pack(a)) };
            for l in 0..LANES {
                assert_eq!(
                    got.0[l].to_bits(),
                    libm::expm1(a[l]).to_bits(),
                    "expm1({:e})",
                    a[l]
                );
            }
        }
    }
}
