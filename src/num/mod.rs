//! The number types the closed loop is generic over: `f64` (the reference), `f32` (the
//! scalar twin of the shader) and the lane types (N f32 lanes, one genome each, stepped in
//! lock-step by the lane-parallel evaluator): explicit SSE2 / AVX2 / AVX-512 vectors on x86-64
//! (private to the crate; the lane evaluator picks one at run time) and the portable
//! [`Lanes`] arrays elsewhere.
//!
//! A project-owned trait rather than `num_traits::Float`: comparisons return a [`Mask`]
//! (a `bool` for scalars, one flag per lane for the lane types) and branches become [`Real::select`],
//! so one source serves every CPU path.

/// `[expr(0), ..., expr(N - 1)]` (N >= 1) as a loop the compiler unrolls, for code that runs
/// inside the lane evaluator's instruction-set copies. Not `array::from_fn` or `array::map`:
/// their closures are functions of their own that the compiler may leave out of line, and
/// then they are compiled without the copy's target features (every vector operation inside
/// becomes a call).
macro_rules! each {
    ($n:expr, |$i:ident| $e:expr) => {{
        let $i = 0;
        let mut out = [$e; $n];
        for $i in 1..$n {
            out[$i] = $e;
        }
        out
    }};
}
pub(crate) use each;

mod lanes;
pub mod philox;
pub(crate) mod simd;
pub mod special;

pub use lanes::{LaneMask, Lanes};
#[cfg(target_arch = "x86_64")]
pub(crate) use simd::{F32x16, F32x4, F32x8};

use std::fmt::Debug;
use std::ops::{Add, AddAssign, BitAnd, BitOr, BitXor, Div, Mul, Neg, Not, Sub};

/// Per-lane truth values: `bool` for scalars.
pub trait Mask:
    Copy
    + Debug
    + BitAnd<Output = Self>
    + BitOr<Output = Self>
    + BitXor<Output = Self>
    + Not<Output = Self>
{
    fn splat(v: bool) -> Self;
    /// True when every lane is set.
    fn all(self) -> bool;
    /// True when some lane is set.
    fn any(self) -> bool;
    /// Lane i.
    fn lane(self, i: usize) -> bool;
}

impl Mask for bool {
    #[inline(always)]
    fn splat(v: bool) -> Self {
        v
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn lane(self, _: usize) -> bool {
        self
    }
}

/// A floating-point number, or a pack of them, usable by the model, controllers and integrator.
pub trait Real:
    Copy
    + Send
    + Sync
    + Debug
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
{
    type Mask: Mask;
    /// Values carried (1 for scalars).
    const LANES: usize;

    /// An `f64` constant in every lane.
    fn c(v: f64) -> Self;
    /// Lane i widened to `f64` (for reporting).
    fn lane(self, i: usize) -> f64;
    /// Builds a value lane by lane.
    fn from_lanes(f: impl FnMut(usize) -> f64) -> Self;

    fn abs(self) -> Self;
    /// |self| with the sign bit of `sign` (-0 counts as negative): bit operations, no compare.
    fn copysign(self, sign: Self) -> Self;
    fn floor(self) -> Self;
    /// The smaller value; `other` where `self` is NaN (as `f32::min`).
    fn min(self, other: Self) -> Self;
    /// The larger value; `other` where `self` is NaN (as `f32::max`).
    fn max(self, other: Self) -> Self;
    fn exp(self) -> Self;
    fn ln(self) -> Self;
    /// (sin, cos). The model only passes wrapped angles in [-pi, pi].
    fn sin_cos(self) -> (Self, Self);
    /// ln of the base of [`Real::exp_base`]: 1 (base e) unless a type overrides it.
    const LN_BASE: f64 = 1.0;
    /// b^self, b = e^LN_BASE, for self in [0, 88 / LN_BASE] (the NLPID gain's clamped argument:
    /// e^(mu beta^2) is b^((mu / LN_BASE) beta^2)); unspecified elsewhere. The reference
    /// keeps base e (eq. 6 as written); the f32 types take base 2, which needs no reduction
    /// by ln 2, and skip the range handling.
    #[inline(always)]
    fn exp_base(self) -> Self {
        self.exp()
    }
    /// self^alpha for self > 0: exp(alpha ln self), the form that vectorises.
    #[inline(always)]
    fn powf_pos(self, alpha: Self) -> Self {
        (alpha * self.ln()).exp()
    }

    fn lt(self, other: Self) -> Self::Mask;
    fn le(self, other: Self) -> Self::Mask;
    fn eq(self, other: Self) -> Self::Mask;
    /// Finite (neither infinite nor NaN).
    fn finite(self) -> Self::Mask;
    /// `a` where `m` is set, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;

    #[inline(always)]
    fn zero() -> Self {
        Self::c(0.0)
    }
    #[inline(always)]
    fn one() -> Self {
        Self::c(1.0)
    }
    #[inline(always)]
    fn ge(self, other: Self) -> Self::Mask {
        other.le(self)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> Self::Mask {
        other.lt(self)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        self.sin_cos().0
    }
    #[inline(always)]
    fn cos(self) -> Self {
        self.sin_cos().1
    }
    /// Lane 0 widened to `f64` (the value, for scalars).
    #[inline(always)]
    fn f64(self) -> f64 {
        self.lane(0)
    }
}

macro_rules! scalar_common {
    ($t:ty) => {
        type Mask = bool;
        const LANES: usize = 1;
        #[inline(always)]
        fn c(v: f64) -> Self {
            v as $t
        }
        #[inline(always)]
        fn lane(self, _: usize) -> f64 {
            self as f64
        }
        #[inline(always)]
        fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
            f(0) as $t
        }
        #[inline(always)]
        fn abs(self) -> Self {
            <$t>::abs(self)
        }
        #[inline(always)]
        fn copysign(self, sign: Self) -> Self {
            <$t>::copysign(self, sign)
        }
        #[inline(always)]
        fn floor(self) -> Self {
            <$t>::floor(self)
        }
        #[inline(always)]
        fn lt(self, other: Self) -> bool {
            self < other
        }
        #[inline(always)]
        fn le(self, other: Self) -> bool {
            self <= other
        }
        #[inline(always)]
        fn eq(self, other: Self) -> bool {
            self == other
        }
        #[inline(always)]
        fn finite(self) -> bool {
            <$t>::is_finite(self)
        }
        #[inline(always)]
        fn select(m: bool, a: Self, b: Self) -> Self {
            if m {
                a
            } else {
                b
            }
        }
    };
}

/// The reference: the standard library's correctly rounded-ish libm functions.
impl Real for f64 {
    scalar_common!(f64);
    #[inline(always)]
    fn exp(self) -> Self {
        f64::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        f64::ln(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
    #[inline(always)]
    fn powf_pos(self, alpha: Self) -> Self {
        f64::powf(self, alpha)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        f64::min(self, other)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
}

/// The scalar f32 twin: the same polynomial special functions and min/max as the lane types,
/// so that each lane reproduces the scalar f32 run bit for bit.
impl Real for f32 {
    scalar_common!(f32);
    #[inline(always)]
    fn exp(self) -> Self {
        special::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        special::ln(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        special::sin_cos(self)
    }
    const LN_BASE: f64 = std::f64::consts::LN_2;
    #[inline(always)]
    fn exp_base(self) -> Self {
        special::exp2(self)
    }
    #[inline(always)]
    fn powf_pos(self, alpha: Self) -> Self {
        special::pow_pos(self, alpha)
    }
    // The SIMD min/max semantics (`a < b ? a : b`), as every lane type has them.
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        simd::Simd::min(self, other)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        simd::Simd::max(self, other)
    }
}

/// `*dst = v` in the lanes of `m`, the others unchanged. Where every lane is set it stores
/// plainly: a select stored back in place compiles to a masked store (`vmaskmovps`), which
/// is microcoded and slow on AMD cores (the hottest instructions of the lanes' cost sums on
/// a Zen EPYC).
#[inline(always)]
pub fn set_where<T: Real>(m: T::Mask, dst: &mut T, v: T) {
    *dst = if m.all() { v } else { T::select(m, v, *dst) };
}

/// Wraps an angle into [-pi, pi) before it reaches sin/cos, so f32 trigonometry keeps its
/// precision. (The state itself is not wrapped: yaw errors are taken on the unwrapped angle.)
#[inline(always)]
pub fn wrap_angle<T: Real>(a: T) -> T {
    let pi = T::c(std::f64::consts::PI);
    let two_pi = T::c(std::f64::consts::TAU);
    let inside = a.ge(-pi) & a.lt(pi);
    // The common case costs one test; the wrap is computed only when some lane needs it.
    if inside.all() {
        a
    } else {
        T::select(inside, a, a - two_pi * ((a + pi) / two_pi).floor())
    }
}
