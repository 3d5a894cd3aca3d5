//! Four `f64` lanes in one 256-bit AVX register ([`Avx4`]), for the
//! processors that have AVX: the default x86-64 build has SSE2 only, where
//! [`F64x4`] takes two instructions per operation. Each operation is the
//! IEEE operation of `f64` on every lane, as [`F64x4`]'s is (AVX without
//! FMA: no multiply-add can be fused), so both compute the same bits.
//!
//! Its operations are AVX instructions: an [`Avx4`] may only be made in code
//! that runs after `is_x86_feature_detected!("avx")` (the batched tick's
//! lane step, `closed_loop::batch`), compiled with AVX enabled so that each
//! operation inlines to one instruction.

use std::arch::x86_64::{
    __m256d, _mm256_add_pd, _mm256_and_pd, _mm256_andnot_pd, _mm256_blendv_pd, _mm256_castsi256_pd, _mm256_cmp_pd,
    _mm256_div_pd, _mm256_loadu_pd, _mm256_movemask_pd, _mm256_mul_pd, _mm256_or_pd, _mm256_set1_epi64x,
    _mm256_set1_pd, _mm256_sqrt_pd, _mm256_storeu_pd, _mm256_sub_pd, _mm256_xor_pd, _CMP_EQ_OQ, _CMP_GE_OQ, _CMP_GT_OQ,
    _CMP_LE_OQ, _CMP_LT_OQ,
};
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use super::{four, F64x4, FourLanes, Lane, LANES};

/// Four `f64` lanes in one AVX register.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Avx4(__m256d);

/// Per-lane truth values of [`Avx4`]: all bits set where true.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AvxMask(__m256d);

// SAFETY (every `unsafe` block below): an `Avx4` or `AvxMask` is only made
// and used where the processor was found to have AVX (module doc), the
// only feature these intrinsics need; the loads and stores read and write
// whole `[f64; LANES]` arrays.

impl Avx4 {
    #[inline(always)]
    pub(crate) fn from_lanes(lanes: F64x4) -> Self {
        Self::from_array(lanes.to_array())
    }
    #[inline(always)]
    pub(crate) fn to_lanes(self) -> F64x4 {
        F64x4::from_array(self.to_array())
    }
}

impl FourLanes for Avx4 {
    #[inline(always)]
    fn from_array(values: [f64; LANES]) -> Self {
        Self(unsafe { _mm256_loadu_pd(values.as_ptr()) })
    }
    #[inline(always)]
    fn to_array(self) -> [f64; LANES] {
        let mut values = [0.0; LANES];
        unsafe { _mm256_storeu_pd(values.as_mut_ptr(), self.0) };
        values
    }
    #[inline(always)]
    fn bits(mask: AvxMask) -> u32 {
        // movemask sets the low four bits only.
        unsafe { _mm256_movemask_pd(mask.0) as u32 }
    }
}

macro_rules! avx_operator {
    ($trait:ident, $method:ident, $intrinsic:ident) => {
        impl $trait for Avx4 {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                Self(unsafe { $intrinsic(self.0, other.0) })
            }
        }
        impl $trait<f64> for Avx4 {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: f64) -> Self {
                self.$method(Self::splat(other))
            }
        }
    };
}
avx_operator!(Add, add, _mm256_add_pd);
avx_operator!(Sub, sub, _mm256_sub_pd);
avx_operator!(Mul, mul, _mm256_mul_pd);
avx_operator!(Div, div, _mm256_div_pd);

impl Neg for Avx4 {
    type Output = Self;
    /// The sign bit flipped, as `f64`'s negation (not 0 - x, which loses -0).
    #[inline(always)]
    fn neg(self) -> Self {
        Self(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
    }
}

impl BitAnd for AvxMask {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, other: Self) -> Self {
        Self(unsafe { _mm256_and_pd(self.0, other.0) })
    }
}
impl BitOr for AvxMask {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, other: Self) -> Self {
        Self(unsafe { _mm256_or_pd(self.0, other.0) })
    }
}
impl Not for AvxMask {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        Self(unsafe { _mm256_xor_pd(self.0, _mm256_castsi256_pd(_mm256_set1_epi64x(-1))) })
    }
}

/// A comparison of every lane, false where either side is NaN (ordered,
/// as `f64`'s operators are).
macro_rules! avx_compare {
    ($method:ident, $predicate:ident) => {
        #[inline(always)]
        fn $method(self, other: Self) -> AvxMask {
            AvxMask(unsafe { _mm256_cmp_pd::<$predicate>(self.0, other.0) })
        }
    };
}

impl Lane for Avx4 {
    type Mask = AvxMask;
    four_lane_methods!();

    #[inline(always)]
    fn splat(value: f64) -> Self {
        Self(unsafe { _mm256_set1_pd(value) })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Self(unsafe { _mm256_sqrt_pd(self.0) })
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Self(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        unsafe {
            let sign_bit = _mm256_set1_pd(-0.0);
            Self(_mm256_or_pd(_mm256_andnot_pd(sign_bit, self.0), _mm256_and_pd(sign_bit, sign.0)))
        }
    }
    avx_compare!(lt, _CMP_LT_OQ);
    avx_compare!(le, _CMP_LE_OQ);
    avx_compare!(gt, _CMP_GT_OQ);
    avx_compare!(ge, _CMP_GE_OQ);
    avx_compare!(eq, _CMP_EQ_OQ);
    #[inline(always)]
    fn select(mask: AvxMask, yes: Self, no: Self) -> Self {
        Self(unsafe { _mm256_blendv_pd(no.0, yes.0, mask.0) })
    }
}

#[cfg(test)]
mod tests {
    use super::Avx4;
    use crate::physics::lanes::FourLanes;

    /// Every operation against `f64`'s, as the SSE2 lanes are tested, where
    /// the processor has AVX.
    #[test]
    fn every_avx_lane_computes_the_bits_of_its_scalar() {
        if !std::arch::is_x86_feature_detected!("avx") {
            eprintln!("no AVX on this processor: its lanes are not used, nor tested");
            return;
        }
        super::super::tests::lanes_compute_the_bits_of_their_scalars(Avx4::from_array, Avx4::to_array);
    }
}
