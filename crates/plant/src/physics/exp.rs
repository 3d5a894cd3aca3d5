//! `exp` in plain IEEE arithmetic, inlined into the right-hand side: the
//! libm call was half the cost of a right-hand-side evaluation. One kernel
//! for `f64` and for lanes ([`crate::physics::lanes`] calls it), so that a
//! lane computes the bits of one copy alone. Table-driven:
//! x = (64 k + j) ln2/64 + r with |r| <= ln2/128, e^x = 2^k 2^(j/64) e^r, and
//! e^r by its Taylor series to r^5 (truncation below 4e-17 relative). Within
//! 1 ulp of the correctly rounded result (tested against `f64::exp`), and the
//! same bits on every platform.

use std::ops::{Add, Mul, Sub};

/// 2^(j/64), j = 0..63, correctly rounded.
const TWO_POW_J_64: [f64; 64] = [
    f64::from_bits(0x3ff0000000000000),
    f64::from_bits(0x3ff02c9a3e778061),
    f64::from_bits(0x3ff059b0d3158574),
    f64::from_bits(0x3ff0874518759bc8),
    f64::from_bits(0x3ff0b5586cf9890f),
    f64::from_bits(0x3ff0e3ec32d3d1a2),
    f64::from_bits(0x3ff11301d0125b51),
    f64::from_bits(0x3ff1429aaea92de0),
    f64::from_bits(0x3ff172b83c7d517b),
    f64::from_bits(0x3ff1a35beb6fcb75),
    f64::from_bits(0x3ff1d4873168b9aa),
    f64::from_bits(0x3ff2063b88628cd6),
    f64::from_bits(0x3ff2387a6e756238),
    f64::from_bits(0x3ff26b4565e27cdd),
    f64::from_bits(0x3ff29e9df51fdee1),
    f64::from_bits(0x3ff2d285a6e4030b),
    f64::from_bits(0x3ff306fe0a31b715),
    f64::from_bits(0x3ff33c08b26416ff),
    f64::from_bits(0x3ff371a7373aa9cb),
    f64::from_bits(0x3ff3a7db34e59ff7),
    f64::from_bits(0x3ff3dea64c123422),
    f64::from_bits(0x3ff4160a21f72e2a),
    f64::from_bits(0x3ff44e086061892d),
    f64::from_bits(0x3ff486a2b5c13cd0),
    f64::from_bits(0x3ff4bfdad5362a27),
    f64::from_bits(0x3ff4f9b2769d2ca7),
    f64::from_bits(0x3ff5342b569d4f82),
    f64::from_bits(0x3ff56f4736b527da),
    f64::from_bits(0x3ff5ab07dd485429),
    f64::from_bits(0x3ff5e76f15ad2148),
    f64::from_bits(0x3ff6247eb03a5585),
    f64::from_bits(0x3ff6623882552225),
    f64::from_bits(0x3ff6a09e667f3bcd),
    f64::from_bits(0x3ff6dfb23c651a2f),
    f64::from_bits(0x3ff71f75e8ec5f74),
    f64::from_bits(0x3ff75feb564267c9),
    f64::from_bits(0x3ff7a11473eb0187),
    f64::from_bits(0x3ff7e2f336cf4e62),
    f64::from_bits(0x3ff82589994cce13),
    f64::from_bits(0x3ff868d99b4492ed),
    f64::from_bits(0x3ff8ace5422aa0db),
    f64::from_bits(0x3ff8f1ae99157736),
    f64::from_bits(0x3ff93737b0cdc5e5),
    f64::from_bits(0x3ff97d829fde4e50),
    f64::from_bits(0x3ff9c49182a3f090),
    f64::from_bits(0x3ffa0c667b5de565),
    f64::from_bits(0x3ffa5503b23e255d),
    f64::from_bits(0x3ffa9e6b5579fdbf),
    f64::from_bits(0x3ffae89f995ad3ad),
    f64::from_bits(0x3ffb33a2b84f15fb),
    f64::from_bits(0x3ffb7f76f2fb5e47),
    f64::from_bits(0x3ffbcc1e904bc1d2),
    f64::from_bits(0x3ffc199bdd85529c),
    f64::from_bits(0x3ffc67f12e57d14b),
    f64::from_bits(0x3ffcb720dcef9069),
    f64::from_bits(0x3ffd072d4a07897c),
    f64::from_bits(0x3ffd5818dcfba487),
    f64::from_bits(0x3ffda9e603db3285),
    f64::from_bits(0x3ffdfc97337b9b5f),
    f64::from_bits(0x3ffe502ee78b3ff6),
    f64::from_bits(0x3ffea4afa2a490da),
    f64::from_bits(0x3ffefa1bee615a27),
    f64::from_bits(0x3fff50765b6e4540),
    f64::from_bits(0x3fffa7c1819e90d8),
];

/// 64/ln 2.
const INV_LN2_64: f64 = 92.33248261689366;
/// ln2/64 split so that k * LN2_64_HI is exact for |k| < 2^20.
const LN2_64_HI: f64 = 0.010830424695086549;
const LN2_64_LO: f64 = 1.162596423439437e-12;
/// 1.5 * 2^52: adding it rounds to an integer held in the low mantissa bits.
const ROUND_SHIFT: f64 = 6_755_399_441_055_744.0;

/// The arguments, exclusive, inside which [`exp`] takes its table path:
/// beyond them the result is near overflow, subnormal or special (and NaN
/// is outside), which the library's `exp` computes.
pub(crate) const TABLE_PATH_LOW: f64 = -708.0;
pub(crate) const TABLE_PATH_HIGH: f64 = 709.0;

/// e^x.
#[inline]
pub fn exp(x: f64) -> f64 {
    if !(x > TABLE_PATH_LOW && x < TABLE_PATH_HIGH) {
        return x.exp();
    }
    let (shifted, expm1) = exp_reduced(x);
    let scale = exp_scale(shifted.to_bits());
    scale + scale * expm1
}

/// The arithmetic of [`exp`]'s table path, on one value or on lanes (the
/// operations of `f64` with `f64` constants, as [`Lane`](crate::physics::lanes::Lane)
/// types have them): x 64/ln2 rounded by adding [`ROUND_SHIFT`] (`shifted`,
/// whose low bits hold the integer), and e^r - 1 of the remainder r, scaled
/// and added to 1 only after [`exp_scale`] so that the sum rounds once.
#[inline(always)]
pub(crate) fn exp_reduced<T>(x: T) -> (T, T)
where
    T: Copy + Add<f64, Output = T> + Sub<f64, Output = T> + Sub<Output = T> + Mul<f64, Output = T> + Mul<Output = T>,
{
    let shifted = x * INV_LN2_64 + ROUND_SHIFT;
    let kd = shifted - ROUND_SHIFT;
    let r = (x - kd * LN2_64_HI) - kd * LN2_64_LO;
    let series = r * (r * (r * (r * (r * (1.0 / 120.0) + 1.0 / 24.0) + 1.0 / 6.0) + 0.5) + 1.0);
    (shifted, series)
}

/// 2^k 2^(j/64) for n = 64 k + j in the low bits of `shifted_bits` (the
/// bits of [`exp_reduced`]'s `shifted`): the table entry with k added to its
/// exponent (only k's low 12 bits reach the exponent field).
#[inline(always)]
pub(crate) fn exp_scale(shifted_bits: u64) -> f64 {
    f64::from_bits(TWO_POW_J_64[(shifted_bits & 63) as usize].to_bits().wrapping_add((shifted_bits >> 6) << 52))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn within_one_ulp_of_the_standard_exp() {
        let mut worst = 0;
        let mut x = -745.0;
        while x < 710.0 {
            worst = worst.max(ulps(exp(x), x.exp()));
            x += 0.000_731;
        }
        for x in [0.0, -0.0, 1e-300, -1e-300, 1e-12, -1e-12, 0.25, -0.5, 1.0, -707.9, 708.9] {
            worst = worst.max(ulps(exp(x), x.exp()));
        }
        assert!(worst <= 1, "worst error {worst} ulp");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(800.0), f64::INFINITY);
        assert_eq!(exp(-800.0), 0.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert!(exp(f64::NAN).is_nan());
    }
}
