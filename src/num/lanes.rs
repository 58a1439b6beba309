//! The lane types: N f32 values stepped together, one genome per lane.
//!
//! [`Lanes`] is the portable one (plain arrays, lane by lane; used where no explicit SIMD type
//! exists); on x86-64 the evaluator uses the explicit SSE2 / AVX2 / AVX-512 types of
//! [`super::simd`] through the same [`Real`] implementation below. Every operation is the
//! scalar f32 operation lane by lane, so a lane reproduces the scalar f32 run bit for bit.

// Index loops on purpose: each is one vector instruction once the compiler has unrolled it.
#![allow(clippy::needless_range_loop)]

use super::simd::Simd;
use super::{special, Mask, Real};
use std::ops::{Add, AddAssign, BitAnd, BitOr, BitXor, Div, Mul, Neg, Not, Sub};

/// N f32 lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct Lanes<const N: usize>(pub [f32; N]);

/// One flag per lane: all bits set (true) or clear, as SIMD compares produce them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C, align(64))]
pub struct LaneMask<const N: usize>(pub [u32; N]);

#[inline(always)]
fn map<const N: usize>(a: [f32; N], f: impl Fn(f32) -> f32) -> [f32; N] {
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = f(a[i]);
    }
    out
}

#[inline(always)]
fn zip<const N: usize>(a: [f32; N], b: [f32; N], f: impl Fn(f32, f32) -> f32) -> [f32; N] {
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = f(a[i], b[i]);
    }
    out
}

#[inline(always)]
fn cmp<const N: usize>(a: [f32; N], b: [f32; N], f: impl Fn(f32, f32) -> bool) -> LaneMask<N> {
    let mut out = [0u32; N];
    for i in 0..N {
        out[i] = if f(a[i], b[i]) { !0 } else { 0 };
    }
    LaneMask(out)
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $tr for Lanes<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Lanes(zip(self.0, o.0, |a, b| a $op b))
            }
        }
    };
}
binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);
binop!(Div, div, /);

impl<const N: usize> Neg for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Lanes(map(self.0, |a| -a))
    }
}

impl<const N: usize> AddAssign for Lanes<N> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

macro_rules! maskop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $tr for LaneMask<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut out = [0u32; N];
                for i in 0..N {
                    out[i] = self.0[i] $op o.0[i];
                }
                LaneMask(out)
            }
        }
    };
}
maskop!(BitAnd, bitand, &);
maskop!(BitOr, bitor, |);
maskop!(BitXor, bitxor, ^);

impl<const N: usize> Not for LaneMask<N> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        let mut out = [0u32; N];
        for i in 0..N {
            out[i] = !self.0[i];
        }
        LaneMask(out)
    }
}

impl<const N: usize> Mask for LaneMask<N> {
    #[inline(always)]
    fn splat(v: bool) -> Self {
        LaneMask([if v { !0 } else { 0 }; N])
    }
    #[inline(always)]
    fn all(self) -> bool {
        let mut acc = !0u32;
        for i in 0..N {
            acc &= self.0[i];
        }
        acc != 0
    }
    #[inline(always)]
    fn any(self) -> bool {
        let mut acc = 0u32;
        for i in 0..N {
            acc |= self.0[i];
        }
        acc != 0
    }
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        self.0[i] != 0
    }
}

impl<const N: usize> Real for Lanes<N> {
    type Mask = LaneMask<N>;
    const LANES: usize = N;

    #[inline(always)]
    fn c(v: f64) -> Self {
        Lanes([v as f32; N])
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i] as f64
    }
    #[inline(always)]
    fn from_lanes(f: impl FnMut(usize) -> f64) -> Self {
        let mut f = f;
        Lanes(std::array::from_fn(|i| f(i) as f32))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Lanes(map(self.0, f32::abs))
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        Lanes(zip(self.0, sign.0, f32::copysign))
    }
    #[inline(always)]
    fn floor(self) -> Self {
        Lanes(map(self.0, f32::floor))
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Lanes(zip(self.0, o.0, <f32 as Simd>::min))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Lanes(zip(self.0, o.0, <f32 as Simd>::max))
    }
    #[inline(always)]
    fn exp(self) -> Self {
        Lanes(map(self.0, special::exp::<f32>))
    }
    #[inline(always)]
    fn ln(self) -> Self {
        Lanes(map(self.0, special::ln::<f32>))
    }
    const LN_BASE: f64 = std::f64::consts::LN_2;
    #[inline(always)]
    fn exp_base(self) -> Self {
        Lanes(map(self.0, special::exp2::<f32>))
    }
    #[inline(always)]
    fn powf_pos(self, alpha: Self) -> Self {
        Lanes(zip(self.0, alpha.0, special::pow_pos::<f32>))
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let mut s = [0.0; N];
        let mut c = [0.0; N];
        for i in 0..N {
            (s[i], c[i]) = special::sin_cos(self.0[i]);
        }
        (Lanes(s), Lanes(c))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> LaneMask<N> {
        cmp(self.0, o.0, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, o: Self) -> LaneMask<N> {
        cmp(self.0, o.0, |a, b| a <= b)
    }
    #[inline(always)]
    fn eq(self, o: Self) -> LaneMask<N> {
        cmp(self.0, o.0, |a, b| a == b)
    }
    #[inline(always)]
    fn finite(self) -> LaneMask<N> {
        cmp(self.0, self.0, |a, _| a.is_finite())
    }
    #[inline(always)]
    fn select(m: LaneMask<N>, a: Self, b: Self) -> Self {
        let mut out = [0.0f32; N];
        for i in 0..N {
            let bits = (a.0[i].to_bits() & m.0[i]) | (b.0[i].to_bits() & !m.0[i]);
            out[i] = f32::from_bits(bits);
        }
        Lanes(out)
    }
}

/// The [`Real`] implementation of an explicit SIMD type, through its [`Simd`] operations.
#[cfg(target_arch = "x86_64")]
macro_rules! simd_real {
    ($t:ty, $m:ty, $n:expr, $floor:expr, $all:expr, $any:expr, $mlane:expr, $mand:expr, $mor:expr, $mnot:expr, $msplat:expr) => {
        impl Add for $t {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                Simd::add(self, o)
            }
        }
        impl Sub for $t {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                Simd::sub(self, o)
            }
        }
        impl Mul for $t {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                Simd::mul(self, o)
            }
        }
        impl Div for $t {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                Simd::div(self, o)
            }
        }
        impl Neg for $t {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                Simd::neg(self)
            }
        }
        impl AddAssign for $t {
            #[inline(always)]
            fn add_assign(&mut self, o: Self) {
                *self = Simd::add(*self, o);
            }
        }
        impl BitAnd for $m {
            type Output = Self;
            #[inline(always)]
            fn bitand(self, o: Self) -> Self {
                $mand(self, o)
            }
        }
        impl BitOr for $m {
            type Output = Self;
            #[inline(always)]
            fn bitor(self, o: Self) -> Self {
                $mor(self, o)
            }
        }
        impl BitXor for $m {
            type Output = Self;
            #[inline(always)]
            fn bitxor(self, o: Self) -> Self {
                $mand($mor(self, o), $mnot($mand(self, o)))
            }
        }
        impl Not for $m {
            type Output = Self;
            #[inline(always)]
            fn not(self) -> Self {
                $mnot(self)
            }
        }
        impl Mask for $m {
            #[inline(always)]
            fn splat(v: bool) -> Self {
                $msplat(v)
            }
            #[inline(always)]
            fn all(self) -> bool {
                $all(self)
            }
            #[inline(always)]
            fn any(self) -> bool {
                $any(self)
            }
            #[inline(always)]
            fn lane(self, i: usize) -> bool {
                $mlane(self, i)
            }
        }
        // Send/Sync: plain register values.
        unsafe impl Send for $t {}
        unsafe impl Sync for $t {}
        impl Real for $t {
            type Mask = $m;
            const LANES: usize = $n;
            #[inline(always)]
            fn c(v: f64) -> Self {
                <$t as Simd>::splat(v as f32)
            }
            #[inline(always)]
            fn lane(self, i: usize) -> f64 {
                // SAFETY: the same size, every bit pattern a valid f32.
                let a: [f32; $n] = unsafe { std::mem::transmute(self) };
                a[i] as f64
            }
            #[inline(always)]
            fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
                let a: [f32; $n] = std::array::from_fn(|i| f(i) as f32);
                // SAFETY: as above.
                unsafe { std::mem::transmute(a) }
            }
            #[inline(always)]
            fn abs(self) -> Self {
                Simd::abs(self)
            }
            #[inline(always)]
            fn copysign(self, sign: Self) -> Self {
                special::copysign(self, sign)
            }
            #[inline(always)]
            fn floor(self) -> Self {
                $floor(self)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                Simd::min(self, o)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                Simd::max(self, o)
            }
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
            #[inline(always)]
            fn lt(self, o: Self) -> $m {
                Simd::lt(self, o)
            }
            #[inline(always)]
            fn le(self, o: Self) -> $m {
                Simd::le(self, o)
            }
            #[inline(always)]
            fn eq(self, o: Self) -> $m {
                Simd::eq(self, o)
            }
            #[inline(always)]
            fn finite(self) -> $m {
                Simd::lt(Simd::abs(self), <$t as Simd>::splat(f32::INFINITY))
            }
            #[inline(always)]
            fn select(m: $m, a: Self, b: Self) -> Self {
                <$t as Simd>::select(m, a, b)
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
mod x86_real {
    use super::super::simd::{F32x16, F32x4, F32x8, Simd, Two, TwoMask, M16, M4, M8};
    use super::super::{special, Mask, Real};
    use std::arch::x86_64::*;
    use std::ops::{Add, AddAssign, BitAnd, BitOr, BitXor, Div, Mul, Neg, Not, Sub};

    // SAFETY (all blocks): SSE2 is baseline on x86-64; F32x8 / F32x16 values exist only on
    // CPUs with AVX2 / AVX-512 (see `simd`).
    simd_real!(
        F32x4,
        M4,
        4,
        // SSE2 has no floor instruction; this runs only where an angle needs wrapping.
        |x: F32x4| F32x4::from_lanes(|i| x.lane(i).floor()),
        |m: M4| unsafe { _mm_movemask_ps(m.0) } == 0xf,
        |m: M4| unsafe { _mm_movemask_ps(m.0) } != 0,
        |m: M4, i: usize| unsafe { _mm_movemask_ps(m.0) } >> i & 1 != 0,
        |a: M4, b: M4| M4(unsafe { _mm_and_ps(a.0, b.0) }),
        |a: M4, b: M4| M4(unsafe { _mm_or_ps(a.0, b.0) }),
        |a: M4| M4(unsafe { _mm_xor_ps(a.0, _mm_castsi128_ps(_mm_set1_epi32(-1))) }),
        |v: bool| M4(unsafe { _mm_castsi128_ps(_mm_set1_epi32(if v { -1 } else { 0 })) })
    );
    simd_real!(
        F32x8,
        M8,
        8,
        |x: F32x8| F32x8(unsafe { _mm256_floor_ps(x.0) }),
        |m: M8| unsafe { _mm256_movemask_ps(m.0) } == 0xff,
        |m: M8| unsafe { _mm256_movemask_ps(m.0) } != 0,
        |m: M8, i: usize| unsafe { _mm256_movemask_ps(m.0) } >> i & 1 != 0,
        |a: M8, b: M8| M8(unsafe { _mm256_and_ps(a.0, b.0) }),
        |a: M8, b: M8| M8(unsafe { _mm256_or_ps(a.0, b.0) }),
        |a: M8| M8(unsafe { _mm256_xor_ps(a.0, _mm256_castsi256_ps(_mm256_set1_epi32(-1))) }),
        |v: bool| M8(unsafe { _mm256_castsi256_ps(_mm256_set1_epi32(if v { -1 } else { 0 })) })
    );
    simd_real!(
        F32x16,
        M16,
        16,
        |x: F32x16| F32x16(unsafe {
            _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(x.0)
        }),
        |m: M16| m.0 == 0xffff,
        |m: M16| m.0 != 0,
        |m: M16, i: usize| m.0 >> i & 1 != 0,
        |a: M16, b: M16| M16(a.0 & b.0),
        |a: M16, b: M16| M16(a.0 | b.0),
        |a: M16| M16(!a.0),
        |v: bool| M16(if v { 0xffff } else { 0 })
    );
    simd_real!(
        Two<F32x16>,
        TwoMask<M16>,
        32,
        |x: Two<F32x16>| Two(x.0.floor(), x.1.floor()),
        |m: TwoMask<M16>| m.0.all() && m.1.all(),
        |m: TwoMask<M16>| m.0.any() || m.1.any(),
        |m: TwoMask<M16>, i: usize| if i < 16 {
            m.0.lane(i)
        } else {
            m.1.lane(i - 16)
        },
        |a: TwoMask<M16>, b: TwoMask<M16>| TwoMask(a.0 & b.0, a.1 & b.1),
        |a: TwoMask<M16>, b: TwoMask<M16>| TwoMask(a.0 | b.0, a.1 | b.1),
        |a: TwoMask<M16>| TwoMask(!a.0, !a.1),
        |v: bool| TwoMask(M16::splat(v), M16::splat(v))
    );
    simd_real!(
        Two<F32x8>,
        TwoMask<M8>,
        16,
        |x: Two<F32x8>| Two(x.0.floor(), x.1.floor()),
        |m: TwoMask<M8>| m.0.all() && m.1.all(),
        |m: TwoMask<M8>| m.0.any() || m.1.any(),
        |m: TwoMask<M8>, i: usize| if i < 8 { m.0.lane(i) } else { m.1.lane(i - 8) },
        |a: TwoMask<M8>, b: TwoMask<M8>| TwoMask(a.0 & b.0, a.1 & b.1),
        |a: TwoMask<M8>, b: TwoMask<M8>| TwoMask(a.0 | b.0, a.1 | b.1),
        |a: TwoMask<M8>| TwoMask(!a.0, !a.1),
        |v: bool| TwoMask(M8::splat(v), M8::splat(v))
    );
    // Silence "unused" for the items the macro brings in scope but a type does not need.
    #[allow(unused_imports)]
    use Simd as _;
}
