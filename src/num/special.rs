//! Branch-free f32 exp, exp2, ln, powers and sin/cos (Cephes' exp and sin/cos polynomials, as
//! SLEEF's u10 family and avx_mathfun use them, FreeBSD / musl's logf, and three refitted
//! polynomials for base 2 and the ln core), written once over the crate's `Simd` vector trait: the scalar f32 twin
//! and every SIMD lane type run the same operations, so a lane of the lane-parallel evaluator
//! is bit-identical to the scalar f32 run of the same genome. The polynomials are evaluated
//! with fused multiply-adds (`Simd::mul_add`, one rounding on every implementation). (The
//! standard library's f32 functions are scalar calls that no compiler spreads over SIMD
//! lanes.)
//!
//! Accuracy (measured against f64, tested in `tests/it/special.rs`):
//! - [`exp`]: relative error <= 2 ulp on [-87, 88]; 0 below -104, inf above 88.73, NaN for NaN.
//! - [`exp2`]: 2^x within 2 ulp on [0, 127] (measured 1.18), no range handling.
//! - [`ln`]: absolute error <= 1.2e-7 where |ln x| < 1, <= 2 ulp elsewhere, over all positive
//!   normal and subnormal f32; ln(0) = -inf, ln(inf) = inf, NaN for x < 0 or NaN.
//! - [`pow_pos`]: x^a = 2^(a log2 x) within 2e-6 relative for x in [1e-6, 1e3], a in
//!   [0.3, 2] (the errors' and the NLPID exponents' ranges); for any positive x, within
//!   2.5e-7 + 2 eps |a ln x| relative while the result is a normal f32 (below 2^127).
//! - [`sin_cos`]: absolute error <= 1.2e-7 on [-pi, pi] (the wrapped angles the model uses);
//!   larger arguments lose accuracy (callers wrap first).

use super::simd::Simd;

const LOG2E: f32 = std::f32::consts::LOG2_E;
// ln 2 split so that n * LN2_HI is exact for |n| < 2^9 (Cephes).
const LN2_HI: f32 = 0.693_359_4;
const LN2_LO: f32 = -2.121_944_4e-4;
/// 1.5 * 2^23: adding it rounds an f32 of magnitude below 2^22 to an integer, which then sits
/// in the low mantissa bits.
const ROUNDER: f32 = 12_582_912.0;

/// (round(x), round(x) as an integer) for |x| < 2^22, to nearest, with no float-to-int
/// conversion (Rust's saturating `as i32` does not vectorise).
#[inline(always)]
fn round_small<S: Simd>(x: S) -> (S, S::I) {
    let r = S::splat(ROUNDER);
    let t = x.add(r);
    (t.sub(r), S::isub(t.bits(), r.bits()))
}

/// |x| with the sign bit of s: f32::copysign on every lane type.
#[inline(always)]
pub fn copysign<S: Simd>(x: S, s: S) -> S {
    let sign = S::isplat(i32::MIN);
    S::from_bits(S::ior(
        S::iand(x.bits(), S::isplat(i32::MAX)),
        S::iand(s.bits(), sign),
    ))
}

/// 2^n for integral n in [-126, 127] (exponent-field construction).
#[inline(always)]
fn pow2i<S: Simd>(n: S::I) -> S {
    S::from_bits(S::ishl23(S::iadd(n, S::isplat(127))))
}

/// a * x + b, fused ([`Simd::mul_add`]: one rounding on every implementation, so that
/// every one rounds alike).
#[inline(always)]
fn mad<S: Simd>(a: S, x: S, b: f32) -> S {
    a.mul_add(x, S::splat(b))
}

/// e^x.
#[inline(always)]
pub fn exp<S: Simd>(x: S) -> S {
    // Below -104 the result is 0 (f32's smallest subnormal is e^-103.3); above 88.73, inf.
    let xc = x.min(S::splat(88.8)).max(S::splat(-104.0));
    let (y, ni) = exp_reduced(xc);
    // 2^n as two factors so that n in [-150, 128] never leaves the exponent field's range.
    let n1 = S::isra1(ni);
    let v = y.mul(pow2i(n1)).mul(pow2i(S::isub(ni, n1)));
    // NaN in, NaN out (the clamp turned it into a number).
    S::select(x.eq(x), v, x)
}

/// 2^y for y in [-127, 128] from `EXP2_6` and one power-of-two factor (2^-127 is built as
/// 0, 2^128 as inf), within 2 ulp on [0, 127]; no clamp and no NaN handling, so outside that
/// range the result is unspecified. The NLPID gain's argument, mu log2(e) beta^2 clamped to
/// [0, 80 log2(e)], and [`pow_pos`]'s clamped exponent stay inside it. Base 2 needs no
/// Cody-Waite reduction (y - round(y) is exact), and Estrin's scheme shortens the polynomial's
/// chain of dependent operations from six to four for one operation more (in the log2 core,
/// Horner's scheme measured 3 % slower).
#[inline(always)]
pub fn exp2<S: Simd>(y: S) -> S {
    let (n, ni) = round_small(y);
    let r = y.sub(n);
    let r2 = r.mul(r);
    let c = EXP2_6;
    // (1 + c1 r) + r^2 ((c2 + c3 r) + r^2 (c4 + c5 r + c6 r^2))
    let lo = mad(S::splat(c[0]), r, 1.0);
    let mid = mad(S::splat(c[2]), r, c[1]);
    let hi = S::splat(c[5]).mul_add(r2, mad(S::splat(c[4]), r, c[3]));
    hi.mul_add(r2, mid).mul_add(r2, lo).mul(pow2i(ni))
}

/// 2^r = 1 + c1 r + ... + c6 r^6 for |r| <= 1/2: a relative minimax fit
/// (`scripts/fit_special_poly.py`: 1.6e-8 before rounding; within 1.2 ulp as evaluated in f32
/// by [`exp2`]; degree 5 reaches 2.4 ulp there), lowest power first.
const EXP2_6: [f32; 6] = [
    f32::from_bits(0x3f31_7218),
    f32::from_bits(0x3e75_fdee),
    f32::from_bits(0x3d63_5774),
    f32::from_bits(0x3c1d_96a7),
    f32::from_bits(0x3aaf_9f61),
    f32::from_bits(0x3920_fdb2),
];

/// (y, n) with e^x = y 2^n for |x| < 2^21 (Cody-Waite reduction by ln 2: n LN2_HI is exact,
/// so r keeps its low bits; then Cephes' degree-5 polynomial on r in [-ln2/2, ln2/2]).
#[inline(always)]
fn exp_reduced<S: Simd>(x: S) -> (S, S::I) {
    let (n, ni) = round_small(x.mul(S::splat(LOG2E)));
    let r = n.mul_add(S::splat(-LN2_HI), x);
    let r = n.mul_add(S::splat(-LN2_LO), r);
    let r2 = r.mul(r);
    let mut p = mad(S::splat(1.987_569_1e-4), r, 1.398_199_9e-3);
    p = mad(p, r, 8.333_452e-3);
    p = mad(p, r, 4.166_579_6e-2);
    p = mad(p, r, 1.666_666_5e-1);
    p = mad(p, r, 0.5); // Cephes: 5.0000001201e-1, the same f32
    (p.mul_add(r2, r).add(S::splat(1.0)), ni)
}

/// Natural logarithm.
#[inline(always)]
pub fn ln<S: Simd>(x: S) -> S {
    let zero = S::splat(0.0);
    let inf = S::splat(f32::INFINITY);
    let r = S::select(zero.lt(x), ln_finite_pos(x), S::splat(f32::NAN));
    let r = S::select(x.eq(zero), inf.neg(), r);
    S::select(x.eq(inf), inf, r)
}

// FreeBSD / musl logf's ln 2 split (k * LOGF_LN2_HI is exact for |k| < 2^8), and its R refitted
// with three terms: |s (R(s^2) - R_true)| < 2.2e-10 for |s| < 0.1716
// (`scripts/fit_special_poly.py`; musl's four terms reach 2^-34 there, beyond what f32 keeps).
const LOGF_LN2_HI: f32 = f32::from_bits(0x3f31_7180);
const LOGF_LN2_LO: f32 = f32::from_bits(0x3717_f7d1);
const LG1: f32 = f32::from_bits(0x3f2a_aac4);
const LG2: f32 = f32::from_bits(0x3ecc_aa30);
const LG3: f32 = f32::from_bits(0x3e99_6727);
/// The bits of sqrt(1/2): the reduced mantissa 1 + f lies in [sqrt(1/2), sqrt(2)).
const SQRT_HALF_BITS: i32 = 0x3f35_04f3;

/// (f, s, k) with x = 2^k (1 + f), 1 + f in [sqrt(1/2), sqrt(2)), and s = f / (2 + f), for
/// positive finite x, normal or subnormal (other inputs give unspecified finite values): the
/// reduction by integer operations alone, then the one division (correctly rounded
/// everywhere, so every implementation rounds alike) that the ln and log2 cores share. 2 + f
/// is formed as m + 1 beside f = m - 1 (exact), not after it: the same value, one dependent
/// operation fewer.
#[inline(always)]
fn split_mantissa<S: Simd>(x: S) -> (S, S, S) {
    // Subnormals: scale by 2^25 first.
    let tiny = x.lt(S::splat(f32::MIN_POSITIVE));
    let xs = S::select(tiny, x.mul(S::splat(33_554_432.0)), x);
    // Moving the mantissa's [sqrt(1/2), 1) part up a binade is one integer add.
    let ix = S::iadd(xs.bits(), S::isplat(0x3f80_0000 - SQRT_HALF_BITS));
    let k = S::isub(S::isrl23(ix), S::isplat(0x7f));
    let m = S::from_bits(S::iadd(
        S::iand(ix, S::isplat(0x007f_ffff)),
        S::isplat(SQRT_HALF_BITS),
    ));
    let dk = S::itof(k).sub(S::select(tiny, S::splat(25.0), S::splat(0.0)));
    let f = m.sub(S::splat(1.0));
    (f, f.div(m.add(S::splat(1.0))), dk)
}

/// ln x for positive finite x, normal or subnormal (other inputs give unspecified finite
/// values): FreeBSD / musl's logf. x = 2^k (1 + f), s = f / (2 + f) ([`split_mantissa`]);
/// ln(1 + f) = f - f^2/2 + s (f^2/2 + R(s^2)). The division buys a degree-3 polynomial in s^2
/// in place of Cephes' degree 9 in f.
#[inline(always)]
fn ln_finite_pos<S: Simd>(x: S) -> S {
    let (f, s, dk) = split_mantissa(x);
    let z = s.mul(s);
    let r = mad(mad(S::splat(LG3), z, LG2), z, LG1).mul(z);
    let hfsq = f.mul(f).mul(S::splat(0.5));
    let y = s.mul_add(hfsq.add(r), dk.mul(S::splat(LOGF_LN2_LO)));
    dk.mul_add(S::splat(LOGF_LN2_HI), y.sub(hfsq).add(f))
}

/// log2(1 + f) = s P(s^2), s = f / (2 + f), |s| < 0.1716: a minimax fit of 2 atanh(s) / ln 2
/// (`scripts/fit_special_poly.py`: |s P - log2(1 + f)| < 5.3e-9), lowest power first.
const LOG2P: [f32; 4] = [
    f32::from_bits(0x4038_aa3b),
    f32::from_bits(0x3f76_3893),
    f32::from_bits(0x3f13_9b08),
    f32::from_bits(0x3ede_5753),
];

/// log2 x for positive finite x, normal or subnormal (other inputs give unspecified finite
/// values), for [`pow_pos`]: k + s P(s^2), P by Estrin's scheme. Absolute error about 5e-8
/// in the fraction, then one rounding of the sum: no f - f^2/2 split (which [`ln`] needs near
/// x = 1 for its relative accuracy), since a power only needs the logarithm to an absolute
/// accuracy.
#[inline(always)]
fn log2_finite_pos<S: Simd>(x: S) -> S {
    let (_, s, dk) = split_mantissa(x);
    let z = s.mul(s);
    let lo = mad(S::splat(LOG2P[1]), z, LOG2P[0]);
    let hi = mad(S::splat(LOG2P[3]), z, LOG2P[2]);
    s.mul_add(hi.mul_add(z.mul(z), lo), dk)
}

/// x^a for x > 0: 2^(a log2 x) without [`ln`]'s special values. Infinite and NaN x come back
/// unchanged; a result above 2^127.5 is inf and one below about 2^-126.5 is 0 (within 2^-126
/// of the true value); 0 and negative x are unspecified (the callers select 0^a = 0
/// themselves).
#[inline(always)]
pub fn pow_pos<S: Simd>(x: S, a: S) -> S {
    // Past -127 the power of two would leave the exponent field; past 128 it is inf anyway.
    let y = a
        .mul(log2_finite_pos(x))
        .max(S::splat(-127.0))
        .min(S::splat(128.0));
    S::select(x.lt(S::splat(f32::INFINITY)), exp2(y), x)
}

// pi/2 in two parts for the reduction: PIO2_HI = f32(pi/2), |q| <= 2. With the fused
// multiply-add, x - q PIO2_HI is exact (q PIO2_HI is an f32 within a factor 2 of x: Sterbenz;
// at most one rounding at a quadrant's edge), so the second part leaves only its own
// rounding; the third part of Cephes' unfused reduction (1.8e-15 here) is below f32.
const PIO2_HI: f32 = f32::from_bits(0x3fc9_0fdb);
const PIO2_LO: f32 = f32::from_bits(0xb33b_bd2e);

/// (sin x, cos x) for x in [-pi, pi] (wrapped angles).
#[inline(always)]
pub fn sin_cos<S: Simd>(x: S) -> (S, S) {
    // Quadrant q = round(x / (pi/2)) in {-2, ..., 2}; r = x - q pi/2 in [-pi/4, pi/4].
    let (q, qi) = round_small(x.mul(S::splat(std::f32::consts::FRAC_2_PI)));
    let r = q.mul_add(S::splat(-PIO2_HI), x);
    let r = q.mul_add(S::splat(-PIO2_LO), r);
    let z = r.mul(r);
    let mut s = mad(S::splat(-1.951_529_6e-4), z, 8.332_161e-3);
    s = mad(s, z, -1.666_665_5e-1);
    let s = s.mul(z).mul_add(r, r);
    let mut c = mad(S::splat(2.443_315_7e-5), z, -1.388_731_6e-3);
    c = mad(c, z, 4.166_664_6e-2);
    let c = c
        .mul(z)
        .mul_add(z, z.mul_add(S::splat(-0.5), S::splat(1.0)));
    // sin(r + q pi/2): q = 1 -> cos r, 2 -> -sin r, -1 -> -cos r; cos likewise shifted.
    let swap = S::inonzero(S::iand(qi, S::isplat(1)));
    let sin_neg = S::inonzero(S::iand(qi, S::isplat(2)));
    let cos_neg = S::inonzero(S::iand(S::iadd(qi, S::isplat(1)), S::isplat(2)));
    let sv = S::select(swap, c, s);
    let cv = S::select(swap, s, c);
    (
        S::select(sin_neg, sv.neg(), sv),
        S::select(cos_neg, cv.neg(), cv),
    )
}
