//! Branch-free f32 exp, ln and sin/cos (Cephes polynomials, as SLEEF's u10 family and
//! avx_mathfun use), written once over [`Simd`]: the scalar f32 twin and every SIMD lane type
//! run the same operations, so a lane of the lane-parallel evaluator is bit-identical to the
//! scalar f32 run of the same genome. The polynomials are evaluated with fused multiply-adds
//! ([`Simd::mul_add`], one rounding on every implementation). (The standard library's f32
//! functions are scalar calls that no compiler spreads over SIMD lanes.)
//!
//! Accuracy (measured against f64, tested in `tests/special.rs`):
//! - [`exp`]: relative error <= 2 ulp on [-87, 88]; 0 below -104, inf above 88.73, NaN for NaN.
//!   [`exp_nonneg`] is the same function on [0, 88] without the range handling.
//! - [`ln`]: absolute error <= 1.2e-7 where |ln x| < 1, <= 2 ulp elsewhere, over all positive
//!   normal and subnormal f32; ln(0) = -inf, ln(inf) = inf, NaN for x < 0 or NaN.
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

/// [`exp`] for x in [0, 88], bit for bit, with no clamp, no NaN handling and one power-of-two
/// factor (2^n with n <= 127 is a normal f32, and scaling by it is exact). The NLPID gain's
/// argument, mu beta^2 clamped to [0, 80], never leaves that range. Outside it the result
/// is unspecified.
#[inline(always)]
pub fn exp_nonneg<S: Simd>(x: S) -> S {
    let (y, ni) = exp_reduced(x);
    y.mul(pow2i(ni))
}

/// (y, n) with e^x = y 2^n for |x| < 2^21 (Cody-Waite reduction by ln 2, then Cephes'
/// degree-5 polynomial on r in [-ln2/2, ln2/2]).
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
    let one = S::splat(1.0);
    // Subnormals (and the invalid inputs, fixed at the end): scale by 2^25 first.
    let tiny = x.lt(S::splat(f32::MIN_POSITIVE));
    let xs = S::select(tiny, x.mul(S::splat(33_554_432.0)), x);
    let bits = xs.bits();
    let e = S::isub(S::iand(S::isrl23(bits), S::isplat(0xff)), S::isplat(126));
    // Mantissa in [0.5, 1), then into [sqrt(1/2), sqrt(2)) - 1: keeps the polynomial's
    // argument small.
    let m0 = S::from_bits(S::ior(
        S::iand(bits, S::isplat(0x007f_ffff)),
        S::isplat(0x3f00_0000),
    ));
    let small = m0.lt(S::splat(std::f32::consts::FRAC_1_SQRT_2));
    let m = S::select(small, m0.add(m0).sub(one), m0.sub(one));
    let z = m.mul(m);
    let mut p = mad(S::splat(7.037_683_6e-2), m, -1.151_461e-1);
    p = mad(p, m, 1.167_699_9e-1);
    p = mad(p, m, -1.242_014_1e-1);
    p = mad(p, m, 1.424_932_3e-1);
    p = mad(p, m, -1.666_805_8e-1);
    p = mad(p, m, 2.000_071_5e-1);
    p = mad(p, m, -2.499_999_4e-1);
    p = mad(p, m, 3.333_333e-1);
    let p = p.mul(m).mul(z);
    let zero = S::splat(0.0);
    let ef = S::itof(e)
        .sub(S::select(small, one, zero))
        .sub(S::select(tiny, S::splat(25.0), zero));
    let y = ef.mul_add(S::splat(LN2_LO), p);
    let y = z.mul_add(S::splat(-0.5), y).add(m);
    let y = ef.mul_add(S::splat(LN2_HI), y);
    let inf = S::splat(f32::INFINITY);
    let r = S::select(zero.lt(x), y, S::splat(f32::NAN));
    let r = S::select(x.eq(zero), inf.neg(), r);
    S::select(x.eq(inf), inf, r)
}

// pi/2 in three parts for the Cody-Waite reduction (Cephes' DP1-DP3; each product with
// |q| <= 2 exact).
const PIO2_1: f32 = 1.570_312_5;
#[allow(clippy::excessive_precision)]
const PIO2_2: f32 = 4.837_512_969_970_703_125e-4;
#[allow(clippy::excessive_precision)]
const PIO2_3: f32 = 7.549_789_954_891_882_16e-8;

/// (sin x, cos x) for x in [-pi, pi] (wrapped angles).
#[inline(always)]
pub fn sin_cos<S: Simd>(x: S) -> (S, S) {
    // Quadrant q = round(x / (pi/2)) in {-2, ..., 2}; r = x - q pi/2 in [-pi/4, pi/4].
    let (q, qi) = round_small(x.mul(S::splat(std::f32::consts::FRAC_2_PI)));
    let r = q.mul_add(S::splat(-PIO2_1), x);
    let r = q.mul_add(S::splat(-PIO2_2), r);
    let r = q.mul_add(S::splat(-PIO2_3), r);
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
