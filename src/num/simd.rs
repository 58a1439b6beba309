//! The SIMD primitives the special functions and the lane types are written in: one trait,
//! implemented by scalar `f32` (so the scalar twin runs the very same operations) and by
//! explicit x86-64 vector types: [`F32x4`] (SSE2, the x86-64 baseline), [`F32x8`] (AVX2) and
//! [`F32x16`] (AVX-512 F/DQ).
//!
//! Explicit intrinsics rather than arrays left to the auto-vectoriser: on arrays of lanes
//! nested in arrays of states, LLVM vectorised across the wrong dimension (gathers over the six
//! loops instead of one instruction over the lanes).
//!
//! Safety: a value of `F32x8` or `F32x16` may only exist on a CPU that has the instruction set
//! (the intrinsics are executed unchecked). The types are crate-private; the lane evaluator
//! creates them only inside the `#[target_feature]` copies it selects after run-time
//! detection (`evaluator::lanes`).
//!
//! `min`/`max` have the SSE semantics (`min(a, b) = a < b ? a : b`: the second operand when
//! either is NaN), on every implementation.

/// Vector (or scalar) f32 operations with an integer view of the bits.
pub trait Simd: Copy {
    /// The integer vector of the same width.
    type I: Copy;
    /// Per-lane truth values.
    type M: Copy;
    fn splat(v: f32) -> Self;
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    /// self * a + b with one rounding (fused), on every implementation: hardware FMA on
    /// the AVX2 and AVX-512 types, `f32::mul_add` (correctly rounded: the same bits) on the
    /// scalar and SSE2 ones.
    fn mul_add(self, a: Self, b: Self) -> Self;
    fn div(self, o: Self) -> Self;
    fn neg(self) -> Self;
    fn abs(self) -> Self;
    fn min(self, o: Self) -> Self;
    fn max(self, o: Self) -> Self;
    fn lt(self, o: Self) -> Self::M;
    fn le(self, o: Self) -> Self::M;
    fn eq(self, o: Self) -> Self::M;
    /// `a` where `m`, else `b`.
    fn select(m: Self::M, a: Self, b: Self) -> Self;
    fn bits(self) -> Self::I;
    fn from_bits(i: Self::I) -> Self;
    fn isplat(v: i32) -> Self::I;
    fn iadd(a: Self::I, b: Self::I) -> Self::I;
    fn isub(a: Self::I, b: Self::I) -> Self::I;
    fn iand(a: Self::I, b: Self::I) -> Self::I;
    fn ior(a: Self::I, b: Self::I) -> Self::I;
    /// Logical shift left by 23 (into the exponent field).
    fn ishl23(a: Self::I) -> Self::I;
    /// Logical shift right by 23 (the exponent field down).
    fn isrl23(a: Self::I) -> Self::I;
    /// Arithmetic shift right by 1.
    fn isra1(a: Self::I) -> Self::I;
    /// Integer to float, lane by lane.
    fn itof(a: Self::I) -> Self;
    /// Lanes whose integer is not zero.
    fn inonzero(a: Self::I) -> Self::M;
}

impl Simd for f32 {
    type I = i32;
    type M = bool;
    #[inline(always)]
    fn splat(v: f32) -> Self {
        v
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self + o
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self - o
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self * o
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f32::mul_add(self, a, b)
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        self / o
    }
    #[inline(always)]
    fn neg(self) -> Self {
        -self
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f32::abs(self)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        if self < o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        if self > o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn eq(self, o: Self) -> bool {
        self == o
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn bits(self) -> i32 {
        self.to_bits() as i32
    }
    #[inline(always)]
    fn from_bits(i: i32) -> Self {
        f32::from_bits(i as u32)
    }
    #[inline(always)]
    fn isplat(v: i32) -> i32 {
        v
    }
    #[inline(always)]
    fn iadd(a: i32, b: i32) -> i32 {
        a.wrapping_add(b)
    }
    #[inline(always)]
    fn isub(a: i32, b: i32) -> i32 {
        a.wrapping_sub(b)
    }
    #[inline(always)]
    fn iand(a: i32, b: i32) -> i32 {
        a & b
    }
    #[inline(always)]
    fn ior(a: i32, b: i32) -> i32 {
        a | b
    }
    #[inline(always)]
    fn ishl23(a: i32) -> i32 {
        ((a as u32) << 23) as i32
    }
    #[inline(always)]
    fn isrl23(a: i32) -> i32 {
        ((a as u32) >> 23) as i32
    }
    #[inline(always)]
    fn isra1(a: i32) -> i32 {
        a >> 1
    }
    #[inline(always)]
    fn itof(a: i32) -> Self {
        a as f32
    }
    #[inline(always)]
    fn inonzero(a: i32) -> bool {
        a != 0
    }
}

/// Two vectors stepped as one wider lane type: each operation runs on both halves, so the two
/// independent dependency chains interleave in the out-of-order core (the controller's
/// exp -> ln -> exp chains are latency-bound on one vector).
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub struct Two<S>(pub S, pub S);

/// The masks of [`Two`]: one per half.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TwoMask<M>(pub M, pub M);

impl<S: Simd> Simd for Two<S> {
    type I = Two<S::I>;
    type M = TwoMask<S::M>;
    #[inline(always)]
    fn splat(v: f32) -> Self {
        Two(S::splat(v), S::splat(v))
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Two(self.0.add(o.0), self.1.add(o.1))
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Two(self.0.sub(o.0), self.1.sub(o.1))
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Two(self.0.mul(o.0), self.1.mul(o.1))
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Two(self.0.mul_add(a.0, b.0), self.1.mul_add(a.1, b.1))
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        Two(self.0.div(o.0), self.1.div(o.1))
    }
    #[inline(always)]
    fn neg(self) -> Self {
        Two(self.0.neg(), self.1.neg())
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Two(self.0.abs(), self.1.abs())
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Two(self.0.min(o.0), self.1.min(o.1))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Two(self.0.max(o.0), self.1.max(o.1))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self::M {
        TwoMask(self.0.lt(o.0), self.1.lt(o.1))
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self::M {
        TwoMask(self.0.le(o.0), self.1.le(o.1))
    }
    #[inline(always)]
    fn eq(self, o: Self) -> Self::M {
        TwoMask(self.0.eq(o.0), self.1.eq(o.1))
    }
    #[inline(always)]
    fn select(m: Self::M, a: Self, b: Self) -> Self {
        Two(S::select(m.0, a.0, b.0), S::select(m.1, a.1, b.1))
    }
    #[inline(always)]
    fn bits(self) -> Self::I {
        Two(self.0.bits(), self.1.bits())
    }
    #[inline(always)]
    fn from_bits(i: Self::I) -> Self {
        Two(S::from_bits(i.0), S::from_bits(i.1))
    }
    #[inline(always)]
    fn isplat(v: i32) -> Self::I {
        Two(S::isplat(v), S::isplat(v))
    }
    #[inline(always)]
    fn iadd(a: Self::I, b: Self::I) -> Self::I {
        Two(S::iadd(a.0, b.0), S::iadd(a.1, b.1))
    }
    #[inline(always)]
    fn isub(a: Self::I, b: Self::I) -> Self::I {
        Two(S::isub(a.0, b.0), S::isub(a.1, b.1))
    }
    #[inline(always)]
    fn iand(a: Self::I, b: Self::I) -> Self::I {
        Two(S::iand(a.0, b.0), S::iand(a.1, b.1))
    }
    #[inline(always)]
    fn ior(a: Self::I, b: Self::I) -> Self::I {
        Two(S::ior(a.0, b.0), S::ior(a.1, b.1))
    }
    #[inline(always)]
    fn ishl23(a: Self::I) -> Self::I {
        Two(S::ishl23(a.0), S::ishl23(a.1))
    }
    #[inline(always)]
    fn isrl23(a: Self::I) -> Self::I {
        Two(S::isrl23(a.0), S::isrl23(a.1))
    }
    #[inline(always)]
    fn isra1(a: Self::I) -> Self::I {
        Two(S::isra1(a.0), S::isra1(a.1))
    }
    #[inline(always)]
    fn itof(a: Self::I) -> Self {
        Two(S::itof(a.0), S::itof(a.1))
    }
    #[inline(always)]
    fn inonzero(a: Self::I) -> Self::M {
        TwoMask(S::inonzero(a.0), S::inonzero(a.1))
    }
}

#[cfg(target_arch = "x86_64")]
pub use x86::{F32x16, F32x4, F32x8, M16, M4, M8};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::Simd;
    use std::arch::x86_64::*;

    /// 4 f32 lanes in an SSE register (SSE2: every x86-64 CPU).
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub struct F32x4(pub(crate) __m128);
    /// An SSE lane mask (all bits set or clear per lane).
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub struct M4(pub(crate) __m128);

    /// 8 f32 lanes in an AVX register. Only on CPUs with AVX2 (see the module's safety note).
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub struct F32x8(pub(crate) __m256);
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub struct M8(pub(crate) __m256);

    /// 16 f32 lanes in an AVX-512 register. Only on CPUs with AVX-512 F and DQ.
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub struct F32x16(pub(crate) __m512);
    /// An AVX-512 mask register.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    #[repr(transparent)]
    pub struct M16(pub(crate) u16);

    // SAFETY (every `unsafe` block below): SSE2 is part of x86-64; the AVX2 and AVX-512 types
    // exist only on CPUs with those features (module note).

    impl Simd for F32x4 {
        type I = __m128i;
        type M = M4;
        #[inline(always)]
        fn splat(v: f32) -> Self {
            F32x4(unsafe { _mm_set1_ps(v) })
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            F32x4(unsafe { _mm_add_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            F32x4(unsafe { _mm_sub_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            F32x4(unsafe { _mm_mul_ps(self.0, o.0) })
        }
        /// SSE2 has no FMA: lane by lane through `f32::mul_add` (the same bits as the
        /// hardware's fused operation; slow, but this copy runs only where AVX2 is missing).
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            // SAFETY: __m128 and [f32; 4] have the same size; every bit pattern is valid.
            let (x, a, b) = unsafe {
                (
                    std::mem::transmute::<__m128, [f32; 4]>(self.0),
                    std::mem::transmute::<__m128, [f32; 4]>(a.0),
                    std::mem::transmute::<__m128, [f32; 4]>(b.0),
                )
            };
            let mut r = x;
            for i in 0..4 {
                r[i] = x[i].mul_add(a[i], b[i]);
            }
            F32x4(unsafe { std::mem::transmute::<[f32; 4], __m128>(r) })
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            F32x4(unsafe { _mm_div_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn neg(self) -> Self {
            F32x4(unsafe { _mm_xor_ps(self.0, _mm_set1_ps(-0.0)) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            F32x4(unsafe { _mm_andnot_ps(_mm_set1_ps(-0.0), self.0) })
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            F32x4(unsafe { _mm_min_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            F32x4(unsafe { _mm_max_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn lt(self, o: Self) -> M4 {
            M4(unsafe { _mm_cmplt_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn le(self, o: Self) -> M4 {
            M4(unsafe { _mm_cmple_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn eq(self, o: Self) -> M4 {
            M4(unsafe { _mm_cmpeq_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn select(m: M4, a: Self, b: Self) -> Self {
            F32x4(unsafe { _mm_or_ps(_mm_and_ps(m.0, a.0), _mm_andnot_ps(m.0, b.0)) })
        }
        #[inline(always)]
        fn bits(self) -> __m128i {
            unsafe { _mm_castps_si128(self.0) }
        }
        #[inline(always)]
        fn from_bits(i: __m128i) -> Self {
            F32x4(unsafe { _mm_castsi128_ps(i) })
        }
        #[inline(always)]
        fn isplat(v: i32) -> __m128i {
            unsafe { _mm_set1_epi32(v) }
        }
        #[inline(always)]
        fn iadd(a: __m128i, b: __m128i) -> __m128i {
            unsafe { _mm_add_epi32(a, b) }
        }
        #[inline(always)]
        fn isub(a: __m128i, b: __m128i) -> __m128i {
            unsafe { _mm_sub_epi32(a, b) }
        }
        #[inline(always)]
        fn iand(a: __m128i, b: __m128i) -> __m128i {
            unsafe { _mm_and_si128(a, b) }
        }
        #[inline(always)]
        fn ior(a: __m128i, b: __m128i) -> __m128i {
            unsafe { _mm_or_si128(a, b) }
        }
        #[inline(always)]
        fn ishl23(a: __m128i) -> __m128i {
            unsafe { _mm_slli_epi32::<23>(a) }
        }
        #[inline(always)]
        fn isrl23(a: __m128i) -> __m128i {
            unsafe { _mm_srli_epi32::<23>(a) }
        }
        #[inline(always)]
        fn isra1(a: __m128i) -> __m128i {
            unsafe { _mm_srai_epi32::<1>(a) }
        }
        #[inline(always)]
        fn itof(a: __m128i) -> Self {
            F32x4(unsafe { _mm_cvtepi32_ps(a) })
        }
        #[inline(always)]
        fn inonzero(a: __m128i) -> M4 {
            unsafe {
                let zero = _mm_castsi128_ps(_mm_cmpeq_epi32(a, _mm_setzero_si128()));
                M4(_mm_xor_ps(zero, _mm_castsi128_ps(_mm_set1_epi32(-1))))
            }
        }
    }

    impl Simd for F32x8 {
        type I = __m256i;
        type M = M8;
        #[inline(always)]
        fn splat(v: f32) -> Self {
            F32x8(unsafe { _mm256_set1_ps(v) })
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            F32x8(unsafe { _mm256_add_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            F32x8(unsafe { _mm256_sub_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            F32x8(unsafe { _mm256_mul_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            // AVX2 copies require FMA as well (`Isa::detect`).
            F32x8(unsafe { _mm256_fmadd_ps(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            F32x8(unsafe { _mm256_div_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn neg(self) -> Self {
            F32x8(unsafe { _mm256_xor_ps(self.0, _mm256_set1_ps(-0.0)) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            F32x8(unsafe { _mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0) })
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            F32x8(unsafe { _mm256_min_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            F32x8(unsafe { _mm256_max_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn lt(self, o: Self) -> M8 {
            M8(unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn le(self, o: Self) -> M8 {
            M8(unsafe { _mm256_cmp_ps::<_CMP_LE_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn eq(self, o: Self) -> M8 {
            M8(unsafe { _mm256_cmp_ps::<_CMP_EQ_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn select(m: M8, a: Self, b: Self) -> Self {
            F32x8(unsafe { _mm256_blendv_ps(b.0, a.0, m.0) })
        }
        #[inline(always)]
        fn bits(self) -> __m256i {
            unsafe { _mm256_castps_si256(self.0) }
        }
        #[inline(always)]
        fn from_bits(i: __m256i) -> Self {
            F32x8(unsafe { _mm256_castsi256_ps(i) })
        }
        #[inline(always)]
        fn isplat(v: i32) -> __m256i {
            unsafe { _mm256_set1_epi32(v) }
        }
        #[inline(always)]
        fn iadd(a: __m256i, b: __m256i) -> __m256i {
            unsafe { _mm256_add_epi32(a, b) }
        }
        #[inline(always)]
        fn isub(a: __m256i, b: __m256i) -> __m256i {
            unsafe { _mm256_sub_epi32(a, b) }
        }
        #[inline(always)]
        fn iand(a: __m256i, b: __m256i) -> __m256i {
            unsafe { _mm256_and_si256(a, b) }
        }
        #[inline(always)]
        fn ior(a: __m256i, b: __m256i) -> __m256i {
            unsafe { _mm256_or_si256(a, b) }
        }
        #[inline(always)]
        fn ishl23(a: __m256i) -> __m256i {
            unsafe { _mm256_slli_epi32::<23>(a) }
        }
        #[inline(always)]
        fn isrl23(a: __m256i) -> __m256i {
            unsafe { _mm256_srli_epi32::<23>(a) }
        }
        #[inline(always)]
        fn isra1(a: __m256i) -> __m256i {
            unsafe { _mm256_srai_epi32::<1>(a) }
        }
        #[inline(always)]
        fn itof(a: __m256i) -> Self {
            F32x8(unsafe { _mm256_cvtepi32_ps(a) })
        }
        #[inline(always)]
        fn inonzero(a: __m256i) -> M8 {
            unsafe {
                let zero = _mm256_castsi256_ps(_mm256_cmpeq_epi32(a, _mm256_setzero_si256()));
                M8(_mm256_xor_ps(
                    zero,
                    _mm256_castsi256_ps(_mm256_set1_epi32(-1)),
                ))
            }
        }
    }

    impl Simd for F32x16 {
        type I = __m512i;
        type M = M16;
        #[inline(always)]
        fn splat(v: f32) -> Self {
            F32x16(unsafe { _mm512_set1_ps(v) })
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            F32x16(unsafe { _mm512_add_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            F32x16(unsafe { _mm512_sub_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            F32x16(unsafe { _mm512_mul_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            F32x16(unsafe { _mm512_fmadd_ps(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            F32x16(unsafe { _mm512_div_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn neg(self) -> Self {
            Self::from_bits(unsafe { _mm512_xor_si512(self.bits(), _mm512_set1_epi32(i32::MIN)) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            Self::from_bits(unsafe { _mm512_and_si512(self.bits(), _mm512_set1_epi32(i32::MAX)) })
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            F32x16(unsafe { _mm512_min_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            F32x16(unsafe { _mm512_max_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn lt(self, o: Self) -> M16 {
            M16(unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn le(self, o: Self) -> M16 {
            M16(unsafe { _mm512_cmp_ps_mask::<_CMP_LE_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn eq(self, o: Self) -> M16 {
            M16(unsafe { _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn select(m: M16, a: Self, b: Self) -> Self {
            F32x16(unsafe { _mm512_mask_blend_ps(m.0, b.0, a.0) })
        }
        #[inline(always)]
        fn bits(self) -> __m512i {
            unsafe { _mm512_castps_si512(self.0) }
        }
        #[inline(always)]
        fn from_bits(i: __m512i) -> Self {
            F32x16(unsafe { _mm512_castsi512_ps(i) })
        }
        #[inline(always)]
        fn isplat(v: i32) -> __m512i {
            unsafe { _mm512_set1_epi32(v) }
        }
        #[inline(always)]
        fn iadd(a: __m512i, b: __m512i) -> __m512i {
            unsafe { _mm512_add_epi32(a, b) }
        }
        #[inline(always)]
        fn isub(a: __m512i, b: __m512i) -> __m512i {
            unsafe { _mm512_sub_epi32(a, b) }
        }
        #[inline(always)]
        fn iand(a: __m512i, b: __m512i) -> __m512i {
            unsafe { _mm512_and_si512(a, b) }
        }
        #[inline(always)]
        fn ior(a: __m512i, b: __m512i) -> __m512i {
            unsafe { _mm512_or_si512(a, b) }
        }
        #[inline(always)]
        fn ishl23(a: __m512i) -> __m512i {
            unsafe { _mm512_slli_epi32::<23>(a) }
        }
        #[inline(always)]
        fn isrl23(a: __m512i) -> __m512i {
            unsafe { _mm512_srli_epi32::<23>(a) }
        }
        #[inline(always)]
        fn isra1(a: __m512i) -> __m512i {
            unsafe { _mm512_srai_epi32::<1>(a) }
        }
        #[inline(always)]
        fn itof(a: __m512i) -> Self {
            F32x16(unsafe { _mm512_cvtepi32_ps(a) })
        }
        #[inline(always)]
        fn inonzero(a: __m512i) -> M16 {
            M16(unsafe { _mm512_test_epi32_mask(a, a) })
        }
    }
}
