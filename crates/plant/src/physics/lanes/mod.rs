//! One arithmetic for one plant and for several at once: the plant's
//! equations are written once, generic over [`Lane`], and run on `f64` (one
//! copy) or on [`F64x4`] (four copies per SIMD instruction, `wide`).
//!
//! Every operation of [`F64x4`] is the IEEE operation of `f64` on each lane
//! (add, subtract, multiply, divide and square root round the same way, and
//! no multiply-add is fused), and a branch becomes a select of the value the
//! lane's own branch computes. So each lane of a batched step carries the
//! same bits as the step of that copy alone.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// The methods of [`Lane`] that every [`FourLanes`] type takes from
/// [`four`], inside its `impl Lane`.
macro_rules! four_lane_methods {
    () => {
        #[inline(always)]
        fn exp(self) -> Self {
            four::exp(self)
        }
        #[inline(always)]
        fn all(mask: Self::Mask) -> bool {
            four::all::<Self>(mask)
        }
        #[inline(always)]
        fn both(a: Self::Mask, b: impl FnOnce() -> Self::Mask) -> Self::Mask {
            four::both::<Self>(a, b)
        }
        #[inline(always)]
        fn either(a: Self::Mask, b: impl FnOnce() -> Self::Mask) -> Self::Mask {
            four::either::<Self>(a, b)
        }
        #[inline(always)]
        fn pick(mask: Self::Mask, yes: impl FnOnce() -> Self, no: impl FnOnce() -> Self) -> Self {
            four::pick(mask, yes, no)
        }
    };
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx;

/// A number type of the plant's equations: `f64`, or several `f64` lanes.
pub trait Lane:
    Copy
    + Add<Output = Self>
    + Add<f64, Output = Self>
    + Sub<Output = Self>
    + Sub<f64, Output = Self>
    + Mul<Output = Self>
    + Mul<f64, Output = Self>
    + Div<Output = Self>
    + Div<f64, Output = Self>
    + Neg<Output = Self>
{
    /// Per-lane truth values.
    type Mask: Copy + BitAnd<Output = Self::Mask> + BitOr<Output = Self::Mask> + Not<Output = Self::Mask>;

    fn splat(value: f64) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// The magnitude of `self` with the sign of `sign` (as `f64::copysign`).
    fn copysign(self, sign: Self) -> Self;
    /// e^x by [`crate::physics::exp::exp`] on each lane.
    fn exp(self) -> Self;
    fn lt(self, other: Self) -> Self::Mask;
    fn le(self, other: Self) -> Self::Mask;
    fn gt(self, other: Self) -> Self::Mask;
    fn ge(self, other: Self) -> Self::Mask;
    fn eq(self, other: Self) -> Self::Mask;
    /// Whether `mask` holds on every lane.
    fn all(mask: Self::Mask) -> bool;
    /// `a` and `b`, `b` evaluated only where it can matter (`&&` for `f64`).
    fn both(a: Self::Mask, b: impl FnOnce() -> Self::Mask) -> Self::Mask;
    /// `a` or `b`, `b` evaluated only where it can matter (`||` for `f64`).
    fn either(a: Self::Mask, b: impl FnOnce() -> Self::Mask) -> Self::Mask;
    /// `yes` where `mask` holds, else `no`.
    fn select(mask: Self::Mask, yes: Self, no: Self) -> Self;
    /// As [`Lane::select`], computing only the side some lane needs: a
    /// branch for `f64`, both sides only where the lanes disagree.
    fn pick(mask: Self::Mask, yes: impl FnOnce() -> Self, no: impl FnOnce() -> Self) -> Self;

    /// `f64::clamp` (NaN stays NaN).
    #[inline(always)]
    fn clamp(self, low: Self, high: Self) -> Self {
        let raised = Self::select(self.lt(low), low, self);
        Self::select(raised.gt(high), high, raised)
    }

    /// The sum of `terms` in order from -0.0, as `Iterator::sum` of `f64`.
    #[inline(always)]
    fn sum(terms: impl Iterator<Item = Self>) -> Self {
        terms.fold(Self::splat(-0.0), |total, term| total + term)
    }
}

/// `std::array::from_fn` over lanes, inlined where it is called, so that
/// the lane arithmetic of `f` compiles with the caller's target features
/// (the AVX lane step's, `closed_loop::batch`; std's `from_fn` may stay a
/// function of its own, compiled without). The same values, in index order.
#[inline(always)]
pub(crate) fn from_fn<L: Lane, const N: usize>(mut f: impl FnMut(usize) -> L) -> [L; N] {
    let mut values = [L::splat(0.0); N];
    for (i, value) in values.iter_mut().enumerate() {
        *value = f(i);
    }
    values
}

impl Lane for f64 {
    type Mask = bool;

    #[inline(always)]
    fn splat(value: f64) -> Self {
        value
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        f64::copysign(self, sign)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        crate::physics::exp::exp(self)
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
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn ge(self, other: Self) -> bool {
        self >= other
    }
    #[inline(always)]
    fn eq(self, other: Self) -> bool {
        self == other
    }
    #[inline(always)]
    fn all(mask: bool) -> bool {
        mask
    }
    #[inline(always)]
    fn both(a: bool, b: impl FnOnce() -> bool) -> bool {
        a && b()
    }
    #[inline(always)]
    fn either(a: bool, b: impl FnOnce() -> bool) -> bool {
        a || b()
    }
    #[inline(always)]
    fn select(mask: bool, yes: Self, no: Self) -> Self {
        if mask {
            yes
        } else {
            no
        }
    }
    #[inline(always)]
    fn pick(mask: bool, yes: impl FnOnce() -> Self, no: impl FnOnce() -> Self) -> Self {
        if mask {
            yes()
        } else {
            no()
        }
    }
}

/// Copies per [`F64x4`].
pub const LANES: usize = 4;

/// A type of [`LANES`] `f64` lanes (SSE2's [`F64x4`], AVX's `Avx4`): its
/// loads, stores and mask bits, from which [`four`] writes the rest of
/// [`Lane`] once for both.
pub(crate) trait FourLanes: Lane {
    fn from_array(values: [f64; LANES]) -> Self;
    fn to_array(self) -> [f64; LANES];
    /// Bit i set where lane i of `mask` holds.
    fn bits(mask: Self::Mask) -> u32;
}

/// The parts of [`Lane`] that every [`FourLanes`] type computes alike.
pub(crate) mod four {
    use super::FourLanes;

    const ALL: u32 = 0b1111;

    #[inline(always)]
    pub(crate) fn all<L: FourLanes>(mask: L::Mask) -> bool {
        L::bits(mask) == ALL
    }

    #[inline(always)]
    pub(crate) fn both<L: FourLanes>(a: L::Mask, b: impl FnOnce() -> L::Mask) -> L::Mask {
        if L::bits(a) == 0 {
            a
        } else {
            a & b()
        }
    }

    #[inline(always)]
    pub(crate) fn either<L: FourLanes>(a: L::Mask, b: impl FnOnce() -> L::Mask) -> L::Mask {
        if L::bits(a) == ALL {
            a
        } else {
            a | b()
        }
    }

    /// Each side is called from one place only, so that it inlines into its
    /// caller (and, on AVX, compiles with AVX: a side called from two would
    /// stay a function of its own, compiled without).
    #[inline(always)]
    pub(crate) fn pick<L: FourLanes>(mask: L::Mask, yes: impl FnOnce() -> L, no: impl FnOnce() -> L) -> L {
        let bits = L::bits(mask);
        let yes = (bits != 0).then(yes);
        let no = (bits != ALL).then(no);
        match (yes, no) {
            (Some(yes), Some(no)) => L::select(mask, yes, no),
            (Some(only), None) | (None, Some(only)) => only,
            (None, None) => unreachable!("a mask's bits are all set, none set, or mixed"),
        }
    }

    /// e^x per lane by [`crate::physics::exp::exp`]'s arithmetic: its table
    /// path on the lanes where every lane is in the table's range, else each
    /// lane by `exp`.
    #[inline(always)]
    pub(crate) fn exp<L: FourLanes>(x: L) -> L {
        use crate::physics::exp::{exp, exp_reduced, exp_scale, TABLE_PATH_HIGH, TABLE_PATH_LOW};
        let in_table = both::<L>(x.gt(L::splat(TABLE_PATH_LOW)), || x.lt(L::splat(TABLE_PATH_HIGH)));
        if !all::<L>(in_table) {
            return L::from_array(x.to_array().map(exp));
        }
        let (shifted, expm1) = exp_reduced(x);
        let scale = L::from_array(shifted.to_array().map(|s| exp_scale(s.to_bits())));
        scale + scale * expm1
    }
}

/// Four `f64` lanes (`wide::f64x4`: one AVX instruction where the build
/// enables AVX, two SSE2 instructions otherwise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F64x4(wide::f64x4);

/// Per-lane truth values of [`F64x4`]: all bits set where true.
#[derive(Debug, Clone, Copy)]
pub struct Mask4(wide::f64x4);

impl F64x4 {
    #[inline(always)]
    pub fn from_array(values: [f64; LANES]) -> Self {
        Self(wide::f64x4::from_array(values))
    }
    #[inline(always)]
    pub fn to_array(self) -> [f64; LANES] {
        self.0.to_array()
    }
}

/// The inherent `from_array` and `to_array` above (which these call: an
/// inherent function comes first).
impl FourLanes for F64x4 {
    #[inline(always)]
    fn from_array(values: [f64; LANES]) -> Self {
        Self::from_array(values)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; LANES] {
        Self::to_array(self)
    }
    #[inline(always)]
    fn bits(mask: Mask4) -> u32 {
        mask.0.to_bitmask()
    }
}

macro_rules! lane_operator {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for F64x4 {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                Self(self.0 $op other.0)
            }
        }
        impl $trait<f64> for F64x4 {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: f64) -> Self {
                Self(self.0 $op wide::f64x4::splat(other))
            }
        }
    };
}
lane_operator!(Add, add, +);
lane_operator!(Sub, sub, -);
lane_operator!(Mul, mul, *);
lane_operator!(Div, div, /);

impl Neg for F64x4 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self(-self.0)
    }
}

impl BitAnd for Mask4 {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, other: Self) -> Self {
        Self(self.0 & other.0)
    }
}
impl BitOr for Mask4 {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }
}
impl Not for Mask4 {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        // Every bit flipped: all ones where the lane was false.
        Self(self.0 ^ wide::f64x4::splat(0.0).simd_eq(wide::f64x4::splat(0.0)))
    }
}

impl Lane for F64x4 {
    type Mask = Mask4;
    four_lane_methods!();

    #[inline(always)]
    fn splat(value: f64) -> Self {
        Self(wide::f64x4::splat(value))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Self(self.0.sqrt())
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Self(self.0.abs())
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        Self(self.0.copysign(sign.0))
    }
    #[inline(always)]
    fn lt(self, other: Self) -> Mask4 {
        Mask4(self.0.simd_lt(other.0))
    }
    #[inline(always)]
    fn le(self, other: Self) -> Mask4 {
        Mask4(self.0.simd_le(other.0))
    }
    #[inline(always)]
    fn gt(self, other: Self) -> Mask4 {
        Mask4(self.0.simd_gt(other.0))
    }
    #[inline(always)]
    fn ge(self, other: Self) -> Mask4 {
        Mask4(self.0.simd_ge(other.0))
    }
    #[inline(always)]
    fn eq(self, other: Self) -> Mask4 {
        Mask4(self.0.simd_eq(other.0))
    }
    #[inline(always)]
    fn select(mask: Mask4, yes: Self, no: Self) -> Self {
        Self(mask.0.select(yes.0, no.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values where the rounding of each operation, a sign of zero or a
    /// comparison could differ.
    const SAMPLES: [f64; 12] = [0.0, -0.0, 1.0, -1.0, 0.1, -3.7e5, 2.5e-310, 1e300, 7.0, -2.0, 1.0 / 3.0, 6.02e23];

    #[test]
    fn every_lane_computes_the_bits_of_its_scalar() {
        lanes_compute_the_bits_of_their_scalars(F64x4::from_array, F64x4::to_array);
    }

    /// Every operation of the lanes `L` (made by `from`, read by `to`) against
    /// `f64`'s on each lane, bit for bit.
    pub(super) fn lanes_compute_the_bits_of_their_scalars<L: Lane>(
        from: fn([f64; LANES]) -> L,
        to: fn(L) -> [f64; LANES],
    ) {
        for &a in &SAMPLES {
            let lanes_a = from([a, -a, a * 0.5, a + 1.0]);
            for &b in &SAMPLES {
                let lanes_b = from([b, b, -b, b * 3.0]);
                let scalar_a = to(lanes_a);
                let scalar_b = to(lanes_b);
                let check = |name: &str, lanes: L, scalar: &dyn Fn(f64, f64) -> f64| {
                    for i in 0..LANES {
                        let expected = scalar(scalar_a[i], scalar_b[i]);
                        let got = to(lanes)[i];
                        assert!(
                            got.to_bits() == expected.to_bits() || (got.is_nan() && expected.is_nan()),
                            "{name}({}, {}): lane {got:e}, scalar {expected:e}",
                            scalar_a[i],
                            scalar_b[i]
                        );
                    }
                };
                check("add", lanes_a + lanes_b, &|x, y| x + y);
                check("sub", lanes_a - lanes_b, &|x, y| x - y);
                check("mul", lanes_a * lanes_b, &|x, y| x * y);
                check("div", lanes_a / lanes_b, &|x, y| x / y);
                check("mul f64", lanes_a * b, &|x, _| x * b);
                check("sqrt", lanes_a.abs().sqrt(), &|x, _| x.abs().sqrt());
                check("copysign", lanes_a.copysign(lanes_b), &|x, y| x.copysign(y));
                check("neg", -lanes_a, &|x, _| -x);
                check("exp", (lanes_a * 1e-3).exp(), &|x, _| crate::physics::exp::exp(x * 1e-3));
                check("exp far", (lanes_a * 3.0).exp(), &|x, _| crate::physics::exp::exp(x * 3.0));
                check("clamp", lanes_a.clamp(L::splat(-2.0), L::splat(7.0)), &|x, _| x.clamp(-2.0, 7.0));
                let pick = |mask: L::Mask| L::pick(mask, || lanes_a, || lanes_b);
                check("lt", pick(lanes_a.lt(lanes_b)), &|x, y| if x < y { x } else { y });
                check("le", pick(lanes_a.le(lanes_b)), &|x, y| if x <= y { x } else { y });
                check("gt", pick(lanes_a.gt(lanes_b)), &|x, y| if x > y { x } else { y });
                check("ge", pick(lanes_a.ge(lanes_b)), &|x, y| if x >= y { x } else { y });
                check("eq", pick(lanes_a.eq(lanes_b)), &|x, y| if x == y { x } else { y });
                check("not", pick(!lanes_a.eq(lanes_b)), &|x, y| if x != y { x } else { y });
                let (positive, below_one) = (lanes_a.gt(L::splat(0.0)), lanes_b.lt(L::splat(1.0)));
                check("and", pick(positive & below_one), &|x, y| if x > 0.0 && y < 1.0 { x } else { y });
                check("both", pick(L::both(positive, || below_one)), &|x, y| {
                    if x > 0.0 && y < 1.0 {
                        x
                    } else {
                        y
                    }
                });
                check("or", pick(positive | below_one), &|x, y| if x > 0.0 || y < 1.0 { x } else { y });
                check("either", pick(L::either(positive, || below_one)), &|x, y| {
                    if x > 0.0 || y < 1.0 {
                        x
                    } else {
                        y
                    }
                });
            }
        }
    }

    #[test]
    fn the_sum_starts_where_the_standard_sum_does() {
        let terms = [-0.0, -0.0];
        let scalar: f64 = terms.iter().sum();
        assert_eq!(f64::sum(terms.into_iter()).to_bits(), scalar.to_bits());
        let lanes = F64x4::sum(terms.into_iter().map(F64x4::splat));
        assert_eq!(lanes.to_array()[0].to_bits(), scalar.to_bits());
    }
}
