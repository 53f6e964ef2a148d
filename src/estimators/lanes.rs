//! The filters' per-sample arithmetic, written once over a lane type: one
//! filter ([`Real`]) or a [`Pack`] of [`LANES`] filters of a bank, each in
//! its own lane.
//!
//! The filters of a bank share their sizes, their structure (`H = [I 0]`, a
//! diagonal `R`, the parameter row of `F` a unit row) and the measurement,
//! so a bank can run four of them at once: every operation of the scalar
//! code becomes the same operation on each lane, which the compiler maps
//! to the host's vector units (one AVX2 instruction for four `f64` lanes;
//! the bank runs packs only where the processor has AVX2, checked at run
//! time, as two-lane SSE2 made them slower than one filter at a time). The
//! operations and their order are the scalar code's, lane by lane, and
//! IEEE arithmetic rounds each lane as it rounds the scalar, so a bank's
//! results are the same bit for bit whichever path ran (tested).
//!
//! Matrices are column-major arrays, `m[column][row]`, the layout of
//! `nalgebra`'s fixed-size storage, so the scalar filter passes its own
//! storage in without copying.

use core::ops::{Add, Div, Mul, Sub};

use super::real::{self, Real, LN_2PI};

/// A square matrix in column-major order, `m[column][row]`.
pub(crate) type Mat<T, const S: usize> = [[T; S]; S];

/// `[f(0), f(1), ...]`, as `core::array::from_fn` but a plain loop, which
/// inlines into the functions compiled for AVX2 (`from_fn`'s closure
/// adaptor was left out of line there, one call per element).
#[inline(always)]
pub(crate) fn fill<T: Copy, const K: usize>(seed: T, mut f: impl FnMut(usize) -> T) -> [T; K] {
    let mut a = [seed; K];
    for (i, v) in a.iter_mut().enumerate() {
        *v = f(i);
    }
    a
}

/// What the arithmetic needs of a lane type.
pub(crate) trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// Every lane `v`.
    fn splat(v: Real) -> Self;
    /// Bit `l` set where lane `l` is positive and finite.
    fn positive_finite(self) -> u32;
    /// Bit `l` set where lane `l` is finite and not negative.
    fn nonnegative_finite(self) -> u32;
    /// Bit `l` set where lane `l` is finite.
    fn finite(self) -> u32;
    /// The natural logarithm of each lane (the scalar routine, lane by lane).
    fn ln(self) -> Self;
}

impl Lane for Real {
    #[inline(always)]
    fn splat(v: Real) -> Self {
        v
    }
    #[inline(always)]
    fn positive_finite(self) -> u32 {
        u32::from(self > 0.0 && self.is_finite())
    }
    #[inline(always)]
    fn nonnegative_finite(self) -> u32 {
        u32::from(self.is_finite() && self >= 0.0)
    }
    #[inline(always)]
    fn finite(self) -> u32 {
        u32::from(self.is_finite())
    }
    #[inline(always)]
    fn ln(self) -> Self {
        real::ln(self)
    }
}

/// Filters a [`Pack`] holds.
#[cfg(feature = "std")]
pub(crate) const LANES: usize = 4;

/// [`LANES`] values, one per filter (packs run where the standard
/// library is, on hosts with vector units; see `bank::Path`).
#[cfg(feature = "std")]
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct Pack(pub [Real; LANES]);

#[cfg(feature = "std")]
macro_rules! lanewise {
    ($trait:ident, $f:ident, $op:tt) => {
        impl $trait for Pack {
            type Output = Pack;
            #[inline(always)]
            fn $f(self, o: Pack) -> Pack {
                let mut p = self.0;
                for l in 0..LANES {
                    p[l] = self.0[l] $op o.0[l];
                }
                Pack(p)
            }
        }
    };
}
#[cfg(feature = "std")]
lanewise!(Add, add, +);
#[cfg(feature = "std")]
lanewise!(Sub, sub, -);
#[cfg(feature = "std")]
lanewise!(Mul, mul, *);
#[cfg(feature = "std")]
lanewise!(Div, div, /);

#[cfg(feature = "std")]
impl Pack {
    #[inline(always)]
    fn mask(self, f: impl Fn(Real) -> u32) -> u32 {
        let mut m = 0;
        for (l, v) in self.0.iter().enumerate() {
            m |= f(*v) << l;
        }
        m
    }
}

#[cfg(feature = "std")]
impl Lane for Pack {
    #[inline(always)]
    fn splat(v: Real) -> Self {
        Pack([v; LANES])
    }
    #[inline(always)]
    fn positive_finite(self) -> u32 {
        self.mask(Lane::positive_finite)
    }
    #[inline(always)]
    fn nonnegative_finite(self) -> u32 {
        self.mask(Lane::nonnegative_finite)
    }
    #[inline(always)]
    fn finite(self) -> u32 {
        self.mask(Lane::finite)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        Pack(self.0.map(real::ln))
    }
}

/// A lane type of [`LANES`] lanes that can be built from and read back
/// into its lanes' values (a bank's packs: [`Pack`], or an AVX register).
#[cfg(feature = "std")]
pub(crate) trait Lanes4: Lane {
    /// The lanes given.
    fn from_lanes(v: [Real; LANES]) -> Self;
    /// Each lane's value.
    fn lanes(self) -> [Real; LANES];
}

#[cfg(feature = "std")]
impl Lanes4 for Pack {
    #[inline(always)]
    fn from_lanes(v: [Real; LANES]) -> Self {
        Pack(v)
    }
    #[inline(always)]
    fn lanes(self) -> [Real; LANES] {
        self.0
    }
}

/// What the filters' propagation in packs needs of a lane type beyond
/// [`Lanes4`] ([`super::pack_model`]): sign and magnitude,
/// comparisons into masks and selections by them, and `libm`'s `exp` and
/// `tanh` lane by lane, bit for bit.
#[cfg(all(feature = "std", not(feature = "f32-filters")))]
pub(crate) trait Vector: Lanes4 {
    /// A mask: a condition per lane.
    type Mask: Copy;
    /// `-x` (a sign flip, as the scalar's).
    fn neg(self) -> Self;
    /// `|x|`.
    fn abs(self) -> Self;
    /// `f64::max(self, o)` where `o` is not NaN (`self` where it is not
    /// NaN and larger, else `o`).
    fn max_of(self, o: Self) -> Self;
    /// Lanes where `self > o`.
    fn gt(self, o: Self) -> Self::Mask;
    /// Lanes where `self >= o`.
    fn ge(self, o: Self) -> Self::Mask;
    /// The lanes where `m` holds.
    fn mask(m: [bool; LANES]) -> Self::Mask;
    /// Both masks.
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Either mask.
    fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// `a` where `m`, else `b`.
    fn pick(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Whether `m` holds in every lane.
    fn all(m: Self::Mask) -> bool;
    /// `libm::exp` of each lane.
    fn exp(self) -> Self;
    /// `libm::tanh` of each lane.
    fn tanh(self) -> Self;
}

#[cfg(all(feature = "std", not(feature = "f32-filters")))]
impl Vector for Pack {
    type Mask = [bool; LANES];
    #[inline(always)]
    fn neg(self) -> Self {
        Pack(fill(0.0, |l| -self.0[l]))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Pack(fill(0.0, |l| self.0[l].abs()))
    }
    #[inline(always)]
    fn max_of(self, o: Self) -> Self {
        Pack(fill(0.0, |l| o.0[l].max(self.0[l])))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self::Mask {
        fill(false, |l| self.0[l] > o.0[l])
    }
    #[inline(always)]
    fn ge(self, o: Self) -> Self::Mask {
        fill(false, |l| self.0[l] >= o.0[l])
    }
    #[inline(always)]
    fn mask(m: [bool; LANES]) -> Self::Mask {
        m
    }
    #[inline(always)]
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask {
        fill(false, |l| a[l] && b[l])
    }
    #[inline(always)]
    fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask {
        fill(false, |l| a[l] || b[l])
    }
    #[inline(always)]
    fn pick(m: Self::Mask, a: Self, b: Self) -> Self {
        Pack(fill(0.0, |l| if m[l] { a.0[l] } else { b.0[l] }))
    }
    #[inline(always)]
    fn all(m: Self::Mask) -> bool {
        m.iter().all(|&v| v)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        Pack(fill(0.0, |l| libm::exp(self.0[l])))
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        Pack(fill(0.0, |l| libm::tanh(self.0[l])))
    }
}

/// Four `f64` lanes in an AVX register: the lane type of the functions
/// compiled for AVX2 (`bank::group_avx2`, `bank::pack_run_avx2`),
/// each operation one AVX instruction. Used only there, which run only
/// where the processor has been found to support AVX2.
#[cfg(all(feature = "std", not(feature = "f32-filters"), target_arch = "x86_64"))]
#[derive(Clone, Copy)]
#[repr(transparent)]
pub(crate) struct Avx(core::arch::x86_64::__m256d);

#[cfg(all(feature = "std", not(feature = "f32-filters"), target_arch = "x86_64"))]
#[allow(unsafe_code)]
mod avx {
    // SAFETY (every block below): an `Avx` exists only inside the functions
    // compiled for AVX2, entered after the processor was found to support it.
    use core::arch::x86_64::*;
    use core::ops::{Add, Div, Mul, Sub};

    use super::{Avx, Lane, Lanes4, Real, Vector, LANES};
    use crate::estimators::pack_math::avx2;

    macro_rules! op {
        ($trait:ident, $f:ident, $i:ident) => {
            impl $trait for Avx {
                type Output = Avx;
                #[inline(always)]
                fn $f(self, o: Avx) -> Avx {
                    Avx(unsafe { $i(self.0, o.0) })
                }
            }
        };
    }
    op!(Add, add, _mm256_add_pd);
    op!(Sub, sub, _mm256_sub_pd);
    op!(Mul, mul, _mm256_mul_pd);
    op!(Div, div, _mm256_div_pd);

    impl Avx {
        #[inline(always)]
        fn bits(m: __m256d) -> u32 {
            unsafe { _mm256_movemask_pd(m) as u32 }
        }
    }

    impl Lane for Avx {
        #[inline(always)]
        fn splat(v: Real) -> Self {
            Avx(unsafe { _mm256_set1_pd(v) })
        }
        #[inline(always)]
        fn positive_finite(self) -> u32 {
            // 0 < x < inf (NaN fails both)
            unsafe {
                let lo = _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, _mm256_setzero_pd());
                let hi = _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, _mm256_set1_pd(Real::INFINITY));
                Self::bits(_mm256_and_pd(lo, hi))
            }
        }
        #[inline(always)]
        fn nonnegative_finite(self) -> u32 {
            unsafe {
                let lo = _mm256_cmp_pd::<_CMP_GE_OQ>(self.0, _mm256_setzero_pd());
                let hi = _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, _mm256_set1_pd(Real::INFINITY));
                Self::bits(_mm256_and_pd(lo, hi))
            }
        }
        #[inline(always)]
        fn finite(self) -> u32 {
            // |x| < inf
            unsafe {
                let a = _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0);
                Self::bits(_mm256_cmp_pd::<_CMP_LT_OQ>(
                    a,
                    _mm256_set1_pd(Real::INFINITY),
                ))
            }
        }
        #[inline(always)]
        fn ln(self) -> Self {
            Avx(unsafe { avx2::log(self.0) })
        }
    }

    impl Lanes4 for Avx {
        #[inline(always)]
        fn from_lanes(v: [Real; LANES]) -> Self {
            Avx(unsafe { _mm256_loadu_pd(v.as_ptr()) })
        }
        #[inline(always)]
        fn lanes(self) -> [Real; LANES] {
            let mut v = [0.0; LANES];
            unsafe { _mm256_storeu_pd(v.as_mut_ptr(), self.0) };
            v
        }
    }

    impl Vector for Avx {
        type Mask = Avx;
        #[inline(always)]
        fn neg(self) -> Self {
            Avx(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            Avx(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
        }
        #[inline(always)]
        fn max_of(self, o: Self) -> Self {
            // vmaxpd returns its second operand where either is NaN
            Avx(unsafe { _mm256_max_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Avx {
            Avx(unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn ge(self, o: Self) -> Avx {
            Avx(unsafe { _mm256_cmp_pd::<_CMP_GE_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn mask(m: [bool; LANES]) -> Avx {
            let b = m.map(|v| if v { -1i64 } else { 0 });
            Avx(unsafe { _mm256_castsi256_pd(_mm256_set_epi64x(b[3], b[2], b[1], b[0])) })
        }
        #[inline(always)]
        fn and(a: Avx, b: Avx) -> Avx {
            Avx(unsafe { _mm256_and_pd(a.0, b.0) })
        }
        #[inline(always)]
        fn or(a: Avx, b: Avx) -> Avx {
            Avx(unsafe { _mm256_or_pd(a.0, b.0) })
        }
        #[inline(always)]
        fn pick(m: Avx, a: Self, b: Self) -> Self {
            Avx(unsafe { _mm256_blendv_pd(b.0, a.0, m.0) })
        }
        #[inline(always)]
        fn all(m: Avx) -> bool {
            Avx::bits(m.0) == 0b1111
        }
        #[inline(always)]
        fn exp(self) -> Self {
            Avx(unsafe { avx2::exp(self.0) })
        }
        #[inline(always)]
        fn tanh(self) -> Self {
            Avx(unsafe { avx2::tanh(self.0) })
        }
    }
}

/// Every lane of `T` valid.
#[inline(always)]
pub(crate) fn all_lanes<T: Lane>() -> u32 {
    T::splat(1.0).positive_finite()
}

/// `Σ term(m)` over `m` in `0..n` (`n ≥ 1`), summed in order from the
/// first term: a sum started from zero costs one more addition, which on a
/// processor without an `f64` unit is one more software routine (the two
/// differ only in the sign of a sum that is exactly zero).
#[inline(always)]
fn dot<T: Lane>(n: usize, mut term: impl FnMut(usize) -> T) -> T {
    let mut v = term(0);
    for m in 1..n {
        v = v + term(m);
    }
    v
}

/// `F = I + Ac + Ac²/2`, the second-order transition over a sample, for an
/// `Ac = A dt` whose last row (the constant parameter's) is zero.
#[inline(always)]
pub(crate) fn transition<T: Lane, const SS: usize>(ac: &Mat<T, SS>) -> Mat<T, SS> {
    let (one, half) = (T::splat(1.0), T::splat(0.5));
    let mut f = *ac;
    for (d, col) in f.iter_mut().enumerate() {
        col[d] = one + col[d];
    }
    for j in 0..SS {
        for i in 0..SS - 1 {
            let v = dot(SS - 1, |m| ac[m][i] * ac[j][m]);
            f[j][i] = f[j][i] + half * v;
        }
    }
    f
}

/// The linearized model's step from `x` with `g = f(x) dt`:
/// `x + φ₁(Ac) g`, `φ₁(Z) = I + Z/2 + Z²/6` (`Ac`'s last row and `g`'s last
/// entry are zero).
#[inline(always)]
pub(crate) fn linear_step<T: Lane, const SS: usize>(
    x: &[T; SS],
    ac: &Mat<T, SS>,
    g: &[T; SS],
) -> [T; SS] {
    let (zero, half, sixth) = (T::splat(0.0), T::splat(0.5), T::splat(1.0 / 6.0));
    let mut w = [zero; SS];
    for (i, w) in w.iter_mut().enumerate().take(SS - 1) {
        let ag = dot(SS - 1, |m| ac[m][i] * g[m]);
        *w = g[i] * half + ag * sixth;
    }
    let mut y: [T; SS] = fill(x[0], |i| x[i] + g[i]);
    for (i, y) in y.iter_mut().enumerate().take(SS - 1) {
        *y = *y + dot(SS - 1, |m| ac[m][i] * w[m]);
    }
    y
}

/// The prediction `P ← F P Fᵀ + diag(q)` ([`predict_augmented`]) and,
/// where there is a measurement `z` (noise variances `r`), the update
/// ([`update_leading`]); without one, every lane valid and no likelihood.
#[cfg(feature = "std")]
#[inline(always)]
pub(crate) fn predict_update<T: Lane, const SS: usize, const OS: usize>(
    x: &mut [T; SS],
    p: &mut Mat<T, SS>,
    f: &Mat<T, SS>,
    q: &[T; SS],
    z: Option<&[T; OS]>,
    r: &[T; OS],
) -> Update<T> {
    predict_augmented(p, f, q);
    match z {
        Some(z) => update_leading(x, p, z, r),
        None => Update {
            log_likelihood: T::splat(0.0),
            innovation_ok: all_lanes::<T>(),
            state_ok: all_lanes::<T>(),
        },
    }
}

/// `P ← F P Fᵀ + diag(q)` for an `F` whose last row is `e_last`: `F P`'s
/// last row is `P`'s and `(F P) Fᵀ`'s last column is `F P`'s.
#[inline(always)]
pub(crate) fn predict_augmented<T: Lane, const SS: usize>(
    p: &mut Mat<T, SS>,
    f: &Mat<T, SS>,
    q: &[T; SS],
) {
    let zero = T::splat(0.0);
    let mut fp = [[zero; SS]; SS];
    for j in 0..SS {
        for i in 0..SS - 1 {
            fp[j][i] = dot(SS, |k| f[k][i] * p[j][k]);
        }
        fp[j][SS - 1] = p[j][SS - 1];
    }
    set_fpft(p, &fp, f, q, true);
}

/// `P ← (F P) Fᵀ + diag(q)` from `fp = F P`: only the upper triangle
/// (symmetric by construction), mirrored. `last_row_unit`: `F`'s last row
/// is `e_last`, so the last column is `fp`'s.
#[inline(always)]
pub(crate) fn set_fpft<T: Lane, const SS: usize>(
    p: &mut Mat<T, SS>,
    fp: &Mat<T, SS>,
    f: &Mat<T, SS>,
    q: &[T; SS],
    last_row_unit: bool,
) {
    for i in 0..SS {
        for j in i..SS {
            let mut v = if last_row_unit && j == SS - 1 {
                fp[SS - 1][i]
            } else {
                dot(SS, |k| fp[k][i] * f[k][j])
            };
            if i == j {
                v = v + q[i];
            }
            p[j][i] = v;
            p[i][j] = v;
        }
    }
}

/// What [`update_leading`] returns: the log-likelihood of each lane and
/// which lanes are valid.
#[derive(Clone, Copy)]
pub(crate) struct Update<T> {
    /// `ln N(r; 0, S)`.
    pub log_likelihood: T,
    /// Bit `l` set where every innovation variance of lane `l` was
    /// positive and finite.
    pub innovation_ok: u32,
    /// Bit `l` set where lane `l`'s state and covariance diagonal came out
    /// finite (and the diagonal not negative).
    pub state_ok: u32,
}

/// The sequential measurement update of the first `OS` states with
/// independent noise `diag(r)` (see `Ekf::update_leading`). A scalar
/// filter stops at its first measurement whose innovation variance is not
/// positive and finite (`innovation_ok == 0`, the state updated by the
/// measurements before it); a pack stops only when every lane has.
#[inline(always)]
pub(crate) fn update_leading<T: Lane, const SS: usize, const OS: usize>(
    x: &mut [T; SS],
    p: &mut Mat<T, SS>,
    z: &[T; OS],
    r: &[T; OS],
) -> Update<T> {
    let zero = T::splat(0.0);
    let mut innovation_ok = all_lanes::<T>();
    let mut quadratic = zero;
    let mut det = LogDet::<T>::start();
    for i in 0..OS {
        let nu = z[i] - x[i];
        let s = p[i][i] + r[i];
        innovation_ok &= s.positive_finite();
        if innovation_ok == 0 {
            return Update {
                log_likelihood: zero,
                innovation_ok,
                state_ok: 0,
            };
        }
        let inv = T::splat(1.0) / s;
        let col = p[i];
        let gain: [T; SS] = fill(col[0], |a| col[a] * inv);
        for a in 0..SS {
            x[a] = x[a] + gain[a] * nu;
        }
        for a in 0..SS {
            for b in a..SS {
                let v = p[b][a] - gain[a] * col[b];
                p[b][a] = v;
                p[a][b] = v;
            }
        }
        quadratic = quadratic + nu * nu * inv;
        det = det.push(s);
    }
    Update {
        log_likelihood: T::splat(-0.5) * (quadratic + det.ln() + T::splat(OS as Real * LN_2PI)),
        innovation_ok,
        state_ok: state_ok(x, p),
    }
}

/// Bit `l` set where lane `l`'s state is finite and its covariance's
/// diagonal finite and not negative.
#[inline(always)]
pub(crate) fn state_ok<T: Lane, const SS: usize>(x: &[T; SS], p: &Mat<T, SS>) -> u32 {
    let mut ok = all_lanes::<T>();
    for (d, col) in p.iter().enumerate() {
        ok &= col[d].nonnegative_finite();
    }
    for v in x.iter() {
        ok &= v.finite();
    }
    ok
}

/// `ln Π sᵢ` of the scalar updates' variances: in `f64` one `log` of the
/// product; in `f32` the product of a gyro triad's variances (1e-10 each)
/// and a few tachometers' would leave the normal range, so each is logged.
#[derive(Clone, Copy)]
struct LogDet<T>(T);

impl<T: Lane> LogDet<T> {
    #[inline(always)]
    fn start() -> Self {
        #[cfg(not(feature = "f32-filters"))]
        return Self(T::splat(1.0));
        #[cfg(feature = "f32-filters")]
        return Self(T::splat(0.0));
    }
    #[inline(always)]
    fn push(self, s: T) -> Self {
        #[cfg(not(feature = "f32-filters"))]
        return Self(self.0 * s);
        #[cfg(feature = "f32-filters")]
        return Self(self.0 + s.ln());
    }
    #[inline(always)]
    fn ln(self) -> T {
        #[cfg(not(feature = "f32-filters"))]
        return self.0.ln();
        #[cfg(feature = "f32-filters")]
        return self.0;
    }
}
