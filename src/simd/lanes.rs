//! `W` f32 lanes and their masks, per instruction set: the few operations the packet kernels
//! use, each one IEEE operation per lane (no fusing, no reordering), so every implementation
//! computes the same bits as the scalar expression it stands for.
//!
//! Comparisons are the ordered, quiet ones (false when either side is NaN), as Rust's `<`,
//! `<=`, `==`. [`Lanes::max_or_second`] is `if a > b { a } else { b }` per lane and
//! [`Lanes::min_or_second`] `if a < b { a } else { b }`: `b` when either is NaN, which is what
//! x86's `max`/`min` instructions do.

/// `W` f32 lanes (`F`) and a `W`-lane mask (`M`).
pub trait Lanes<const W: usize>: Copy {
    type F: Copy;
    type M: Copy;

    fn splat(x: f32) -> Self::F;
    fn load(a: &[f32; W]) -> Self::F;
    fn store(v: Self::F) -> [f32; W];
    fn add(a: Self::F, b: Self::F) -> Self::F;
    fn sub(a: Self::F, b: Self::F) -> Self::F;
    fn mul(a: Self::F, b: Self::F) -> Self::F;
    fn div(a: Self::F, b: Self::F) -> Self::F;
    /// `|a|`: the sign bit cleared.
    fn abs(a: Self::F) -> Self::F;
    fn max_or_second(a: Self::F, b: Self::F) -> Self::F;
    fn min_or_second(a: Self::F, b: Self::F) -> Self::F;
    fn lt(a: Self::F, b: Self::F) -> Self::M;
    fn le(a: Self::F, b: Self::F) -> Self::M;
    fn gt(a: Self::F, b: Self::F) -> Self::M;
    fn ge(a: Self::F, b: Self::F) -> Self::M;
    fn eq(a: Self::F, b: Self::F) -> Self::M;
    fn and(a: Self::M, b: Self::M) -> Self::M;
    fn or(a: Self::M, b: Self::M) -> Self::M;
    /// `a & !b`.
    fn and_not(a: Self::M, b: Self::M) -> Self::M;
    /// `m ? a : b` per lane.
    fn select(m: Self::M, a: Self::F, b: Self::F) -> Self::F;
    /// Bit `l` set for each lane `l` of the mask.
    fn bits(m: Self::M) -> u32;
    /// Bit `l` set for each lane `l` whose sign bit is set (−0 and negative NaNs included).
    fn sign_bits(a: Self::F) -> u32;
    /// The mask of the lanes whose bit is set.
    fn mask(bits: u32) -> Self::M;

    /// `m ? a : b` per lane, on masks.
    #[inline(always)]
    fn select_mask(m: Self::M, a: Self::M, b: Self::M) -> Self::M {
        Self::or(Self::and(m, a), Self::and_not(b, m))
    }
}

/// Plain arrays: the portable implementation (CPUs without an x86 build).
#[derive(Clone, Copy, Debug)]
pub struct Portable;

macro_rules! lanewise {
    ($a:ident, $b:ident, $e:expr) => {{
        let mut r = $a;
        for l in 0..W {
            let ($a, $b) = ($a[l], $b[l]);
            r[l] = $e;
        }
        r
    }};
}

macro_rules! compare {
    ($a:ident, $b:ident, $e:expr) => {{
        let mut r = [false; W];
        for l in 0..W {
            let ($a, $b) = ($a[l], $b[l]);
            r[l] = $e;
        }
        r
    }};
}

impl<const W: usize> Lanes<W> for Portable {
    type F = [f32; W];
    type M = [bool; W];

    #[inline(always)]
    fn splat(x: f32) -> [f32; W] {
        [x; W]
    }
    #[inline(always)]
    fn load(a: &[f32; W]) -> [f32; W] {
        *a
    }
    #[inline(always)]
    fn store(v: [f32; W]) -> [f32; W] {
        v
    }
    #[inline(always)]
    fn add(a: [f32; W], b: [f32; W]) -> [f32; W] {
        lanewise!(a, b, a + b)
    }
    #[inline(always)]
    fn sub(a: [f32; W], b: [f32; W]) -> [f32; W] {
        lanewise!(a, b, a - b)
    }
    #[inline(always)]
    fn mul(a: [f32; W], b: [f32; W]) -> [f32; W] {
        lanewise!(a, b, a * b)
    }
    #[inline(always)]
    fn div(a: [f32; W], b: [f32; W]) -> [f32; W] {
        lanewise!(a, b, a / b)
    }
    #[inline(always)]
    fn abs(a: [f32; W]) -> [f32; W] {
        a.map(f32::abs)
    }
    #[inline(always)]
    fn max_or_second(a: [f32; W], b: [f32; W]) -> [f32; W] {
        lanewise!(a, b, if a > b { a } else { b })
    }
    #[inline(always)]
    fn min_or_second(a: [f32; W], b: [f32; W]) -> [f32; W] {
        lanewise!(a, b, if a < b { a } else { b })
    }
    #[inline(always)]
    fn lt(a: [f32; W], b: [f32; W]) -> [bool; W] {
        compare!(a, b, a < b)
    }
    #[inline(always)]
    fn le(a: [f32; W], b: [f32; W]) -> [bool; W] {
        compare!(a, b, a <= b)
    }
    #[inline(always)]
    fn gt(a: [f32; W], b: [f32; W]) -> [bool; W] {
        compare!(a, b, a > b)
    }
    #[inline(always)]
    fn ge(a: [f32; W], b: [f32; W]) -> [bool; W] {
        compare!(a, b, a >= b)
    }
    #[inline(always)]
    fn eq(a: [f32; W], b: [f32; W]) -> [bool; W] {
        compare!(a, b, a == b)
    }
    #[inline(always)]
    fn and(a: [bool; W], b: [bool; W]) -> [bool; W] {
        lanewise!(a, b, a & b)
    }
    #[inline(always)]
    fn or(a: [bool; W], b: [bool; W]) -> [bool; W] {
        lanewise!(a, b, a | b)
    }
    #[inline(always)]
    fn and_not(a: [bool; W], b: [bool; W]) -> [bool; W] {
        lanewise!(a, b, a & !b)
    }
    #[inline(always)]
    fn select(m: [bool; W], a: [f32; W], b: [f32; W]) -> [f32; W] {
        let mut r = b;
        for l in 0..W {
            if m[l] {
                r[l] = a[l];
            }
        }
        r
    }
    #[inline(always)]
    fn bits(m: [bool; W]) -> u32 {
        (0..W).fold(0, |acc, l| acc | (u32::from(m[l]) << l))
    }
    #[inline(always)]
    fn sign_bits(a: [f32; W]) -> u32 {
        (0..W).fold(0, |acc, l| acc | (u32::from(a[l].is_sign_negative()) << l))
    }
    #[inline(always)]
    fn mask(bits: u32) -> [bool; W] {
        std::array::from_fn(|l| bits & (1 << l) != 0)
    }
}

/// `W` lanes of `S` with the operators of one f32 (`+`, `−`, `×`), so that a formula written
/// once over a number type (the watertight test's, in `shape`) runs on a packet's lanes as on
/// one value. Each operator is the lane operation of the same name.
pub struct V<const W: usize, S: Lanes<W>>(pub S::F);

/// `W` lanes of `S`'s masks with `&`, `|` and `!`, the comparisons of [`V`].
pub struct VMask<const W: usize, S: Lanes<W>>(pub S::M);

impl<const W: usize, S: Lanes<W>> Clone for V<W, S> {
    #[inline(always)]
    fn clone(&self) -> Self {
        *self
    }
}
impl<const W: usize, S: Lanes<W>> Copy for V<W, S> {}
impl<const W: usize, S: Lanes<W>> Clone for VMask<W, S> {
    #[inline(always)]
    fn clone(&self) -> Self {
        *self
    }
}
impl<const W: usize, S: Lanes<W>> Copy for VMask<W, S> {}
impl<const W: usize, S: Lanes<W>> std::fmt::Debug for V<W, S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(S::store(self.0)).finish()
    }
}
impl<const W: usize, S: Lanes<W>> std::fmt::Debug for VMask<W, S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#x}", S::bits(self.0))
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $lane:ident, $ty:ident) => {
        impl<const W: usize, S: Lanes<W>> std::ops::$tr for $ty<W, S> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                $ty(S::$lane(self.0, o.0))
            }
        }
    };
}
lane_op!(Add, add, add, V);
lane_op!(Sub, sub, sub, V);
lane_op!(Mul, mul, mul, V);
lane_op!(BitAnd, bitand, and, VMask);
lane_op!(BitOr, bitor, or, VMask);

impl<const W: usize, S: Lanes<W>> std::ops::Not for VMask<W, S> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        VMask(S::and_not(S::mask(u32::MAX), self.0))
    }
}

#[cfg(target_arch = "x86_64")]
pub use x86::{Avx2, Avx512, Sse2};

/// The x86-64 implementations. Their functions call `std::arch` intrinsics of the level's
/// features; they are only ever compiled into, and called from, the `#[target_feature]`
/// builds of `super::run`, which run only on CPUs detected to have those features.
#[cfg(target_arch = "x86_64")]
#[allow(clippy::undocumented_unsafe_blocks)]
mod x86 {
    use super::Lanes;
    use std::arch::x86_64::*;

    /// SSE2, 8 lanes as two 4-lane halves.
    #[derive(Clone, Copy, Debug)]
    pub struct Sse2;
    /// AVX2, 8 lanes.
    #[derive(Clone, Copy, Debug)]
    pub struct Avx2;
    /// AVX-512 (F, VL, BW, DQ), 16 lanes.
    #[derive(Clone, Copy, Debug)]
    pub struct Avx512;

    macro_rules! halves {
        ($f:ident, $a:ident, $b:ident) => {
            unsafe { [$f($a[0], $b[0]), $f($a[1], $b[1])] }
        };
    }

    // SAFETY (every `unsafe` block of this module): SSE2 is part of x86-64; the AVX2 and
    // AVX-512 intrinsics run only inside `run_avx2` / `run_avx512`, entered after feature
    // detection; the loads and stores are of whole, properly sized arrays.
    impl Lanes<8> for Sse2 {
        type F = [__m128; 2];
        type M = [__m128; 2];

        #[inline(always)]
        fn splat(x: f32) -> Self::F {
            unsafe { [_mm_set1_ps(x); 2] }
        }
        #[inline(always)]
        fn load(a: &[f32; 8]) -> Self::F {
            unsafe { [_mm_loadu_ps(a.as_ptr()), _mm_loadu_ps(a.as_ptr().add(4))] }
        }
        #[inline(always)]
        fn store(v: Self::F) -> [f32; 8] {
            let mut r = [0.0; 8];
            unsafe {
                _mm_storeu_ps(r.as_mut_ptr(), v[0]);
                _mm_storeu_ps(r.as_mut_ptr().add(4), v[1]);
            }
            r
        }
        #[inline(always)]
        fn add(a: Self::F, b: Self::F) -> Self::F {
            halves!(_mm_add_ps, a, b)
        }
        #[inline(always)]
        fn sub(a: Self::F, b: Self::F) -> Self::F {
            halves!(_mm_sub_ps, a, b)
        }
        #[inline(always)]
        fn mul(a: Self::F, b: Self::F) -> Self::F {
            halves!(_mm_mul_ps, a, b)
        }
        #[inline(always)]
        fn div(a: Self::F, b: Self::F) -> Self::F {
            halves!(_mm_div_ps, a, b)
        }
        #[inline(always)]
        fn abs(a: Self::F) -> Self::F {
            let m = Self::splat(f32::from_bits(0x7fff_ffff));
            halves!(_mm_and_ps, a, m)
        }
        #[inline(always)]
        fn max_or_second(a: Self::F, b: Self::F) -> Self::F {
            halves!(_mm_max_ps, a, b)
        }
        #[inline(always)]
        fn min_or_second(a: Self::F, b: Self::F) -> Self::F {
            halves!(_mm_min_ps, a, b)
        }
        #[inline(always)]
        fn lt(a: Self::F, b: Self::F) -> Self::M {
            halves!(_mm_cmplt_ps, a, b)
        }
        #[inline(always)]
        fn le(a: Self::F, b: Self::F) -> Self::M {
            halves!(_mm_cmple_ps, a, b)
        }
        #[inline(always)]
        fn gt(a: Self::F, b: Self::F) -> Self::M {
            halves!(_mm_cmpgt_ps, a, b)
        }
        #[inline(always)]
        fn ge(a: Self::F, b: Self::F) -> Self::M {
            halves!(_mm_cmpge_ps, a, b)
        }
        #[inline(always)]
        fn eq(a: Self::F, b: Self::F) -> Self::M {
            halves!(_mm_cmpeq_ps, a, b)
        }
        #[inline(always)]
        fn and(a: Self::M, b: Self::M) -> Self::M {
            halves!(_mm_and_ps, a, b)
        }
        #[inline(always)]
        fn or(a: Self::M, b: Self::M) -> Self::M {
            halves!(_mm_or_ps, a, b)
        }
        #[inline(always)]
        fn and_not(a: Self::M, b: Self::M) -> Self::M {
            // `_mm_andnot_ps(x, y)` is `!x & y`.
            halves!(_mm_andnot_ps, b, a)
        }
        #[inline(always)]
        fn select(m: Self::M, a: Self::F, b: Self::F) -> Self::F {
            unsafe { [0, 1].map(|h| _mm_or_ps(_mm_and_ps(m[h], a[h]), _mm_andnot_ps(m[h], b[h]))) }
        }
        #[inline(always)]
        fn bits(m: Self::M) -> u32 {
            unsafe { (_mm_movemask_ps(m[0]) | _mm_movemask_ps(m[1]) << 4) as u32 }
        }
        #[inline(always)]
        fn sign_bits(a: Self::F) -> u32 {
            Self::bits(a)
        }
        #[inline(always)]
        fn mask(bits: u32) -> Self::M {
            let lane = |l: u32| if bits & (1 << l) != 0 { -1 } else { 0 };
            unsafe {
                [
                    _mm_castsi128_ps(_mm_setr_epi32(lane(0), lane(1), lane(2), lane(3))),
                    _mm_castsi128_ps(_mm_setr_epi32(lane(4), lane(5), lane(6), lane(7))),
                ]
            }
        }
    }

    impl Lanes<8> for Avx2 {
        type F = __m256;
        type M = __m256;

        #[inline(always)]
        fn splat(x: f32) -> __m256 {
            unsafe { _mm256_set1_ps(x) }
        }
        #[inline(always)]
        fn load(a: &[f32; 8]) -> __m256 {
            unsafe { _mm256_loadu_ps(a.as_ptr()) }
        }
        #[inline(always)]
        fn store(v: __m256) -> [f32; 8] {
            let mut r = [0.0; 8];
            unsafe { _mm256_storeu_ps(r.as_mut_ptr(), v) };
            r
        }
        #[inline(always)]
        fn add(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_add_ps(a, b) }
        }
        #[inline(always)]
        fn sub(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_sub_ps(a, b) }
        }
        #[inline(always)]
        fn mul(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_mul_ps(a, b) }
        }
        #[inline(always)]
        fn div(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_div_ps(a, b) }
        }
        #[inline(always)]
        fn abs(a: __m256) -> __m256 {
            unsafe { _mm256_and_ps(a, _mm256_set1_ps(f32::from_bits(0x7fff_ffff))) }
        }
        #[inline(always)]
        fn max_or_second(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_max_ps(a, b) }
        }
        #[inline(always)]
        fn min_or_second(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_min_ps(a, b) }
        }
        #[inline(always)]
        fn lt(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(a, b) }
        }
        #[inline(always)]
        fn le(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_LE_OQ>(a, b) }
        }
        #[inline(always)]
        fn gt(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(a, b) }
        }
        #[inline(always)]
        fn ge(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_GE_OQ>(a, b) }
        }
        #[inline(always)]
        fn eq(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_EQ_OQ>(a, b) }
        }
        #[inline(always)]
        fn and(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_and_ps(a, b) }
        }
        #[inline(always)]
        fn or(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_or_ps(a, b) }
        }
        #[inline(always)]
        fn and_not(a: __m256, b: __m256) -> __m256 {
            unsafe { _mm256_andnot_ps(b, a) }
        }
        #[inline(always)]
        fn select(m: __m256, a: __m256, b: __m256) -> __m256 {
            // `blendv` takes its second operand where the mask's sign bit is set.
            unsafe { _mm256_blendv_ps(b, a, m) }
        }
        #[inline(always)]
        fn bits(m: __m256) -> u32 {
            unsafe { _mm256_movemask_ps(m) as u32 }
        }
        #[inline(always)]
        fn sign_bits(a: __m256) -> u32 {
            Self::bits(a)
        }
        #[inline(always)]
        fn mask(bits: u32) -> __m256 {
            let lane = |l: u32| if bits & (1 << l) != 0 { -1 } else { 0 };
            unsafe {
                _mm256_castsi256_ps(_mm256_setr_epi32(
                    lane(0),
                    lane(1),
                    lane(2),
                    lane(3),
                    lane(4),
                    lane(5),
                    lane(6),
                    lane(7),
                ))
            }
        }
    }

    impl Lanes<16> for Avx512 {
        type F = __m512;
        type M = __mmask16;

        #[inline(always)]
        fn splat(x: f32) -> __m512 {
            unsafe { _mm512_set1_ps(x) }
        }
        #[inline(always)]
        fn load(a: &[f32; 16]) -> __m512 {
            unsafe { _mm512_loadu_ps(a.as_ptr()) }
        }
        #[inline(always)]
        fn store(v: __m512) -> [f32; 16] {
            let mut r = [0.0; 16];
            unsafe { _mm512_storeu_ps(r.as_mut_ptr(), v) };
            r
        }
        #[inline(always)]
        fn add(a: __m512, b: __m512) -> __m512 {
            unsafe { _mm512_add_ps(a, b) }
        }
        #[inline(always)]
        fn sub(a: __m512, b: __m512) -> __m512 {
            unsafe { _mm512_sub_ps(a, b) }
        }
        #[inline(always)]
        fn mul(a: __m512, b: __m512) -> __m512 {
            unsafe { _mm512_mul_ps(a, b) }
        }
        #[inline(always)]
        fn div(a: __m512, b: __m512) -> __m512 {
            unsafe { _mm512_div_ps(a, b) }
        }
        #[inline(always)]
        fn abs(a: __m512) -> __m512 {
            unsafe {
                _mm512_castsi512_ps(_mm512_and_si512(
                    _mm512_castps_si512(a),
                    _mm512_set1_epi32(0x7fff_ffff),
                ))
            }
        }
        #[inline(always)]
        fn max_or_second(a: __m512, b: __m512) -> __m512 {
            // `_mm512_max_ps` returns its second operand where either is NaN, as SSE's does.
            unsafe { _mm512_max_ps(a, b) }
        }
        #[inline(always)]
        fn min_or_second(a: __m512, b: __m512) -> __m512 {
            unsafe { _mm512_min_ps(a, b) }
        }
        #[inline(always)]
        fn lt(a: __m512, b: __m512) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a, b) }
        }
        #[inline(always)]
        fn le(a: __m512, b: __m512) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_LE_OQ>(a, b) }
        }
        #[inline(always)]
        fn gt(a: __m512, b: __m512) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_GT_OQ>(a, b) }
        }
        #[inline(always)]
        fn ge(a: __m512, b: __m512) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_GE_OQ>(a, b) }
        }
        #[inline(always)]
        fn eq(a: __m512, b: __m512) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(a, b) }
        }
        #[inline(always)]
        fn and(a: __mmask16, b: __mmask16) -> __mmask16 {
            a & b
        }
        #[inline(always)]
        fn or(a: __mmask16, b: __mmask16) -> __mmask16 {
            a | b
        }
        #[inline(always)]
        fn and_not(a: __mmask16, b: __mmask16) -> __mmask16 {
            a & !b
        }
        #[inline(always)]
        fn select(m: __mmask16, a: __m512, b: __m512) -> __m512 {
            // `mask_blend` takes its third operand where the mask bit is set.
            unsafe { _mm512_mask_blend_ps(m, b, a) }
        }
        #[inline(always)]
        fn bits(m: __mmask16) -> u32 {
            u32::from(m)
        }
        #[inline(always)]
        fn sign_bits(a: __m512) -> u32 {
            unsafe { u32::from(_mm512_movepi32_mask(_mm512_castps_si512(a))) }
        }
        #[inline(always)]
        fn mask(bits: u32) -> __mmask16 {
            bits as __mmask16
        }
    }
}
