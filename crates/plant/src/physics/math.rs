//! phi_1, the weight of the exponential Euler step, on [`exp`].

use crate::physics::exp::exp;

/// 1/(k+1)! for k = 0..18: the Taylor coefficients of phi_1.
const PHI1_SERIES: [f64; 18] = {
    let mut out = [0.0; 18];
    let mut factorial = 1.0;
    let mut k = 0;
    while k < 18 {
        factorial *= (k + 1) as f64;
        out[k] = 1.0 / factorial;
        k += 1;
    }
    out
};

/// phi_1(z) = (e^z - 1) / z, the exponential Euler weight (1 at z = 0), by its
/// Taylor series where |z| < 0.5 (the closed form cancels there; the first
/// dropped term is below 2e-19).
#[inline]
pub fn phi1(z: f64) -> f64 {
    if z.abs() < 0.5 {
        return PHI1_SERIES.iter().rev().fold(0.0, |sum, c| sum * z + c);
    }
    (exp(z) - 1.0) / z
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phi1_matches_its_closed_form_on_both_sides_of_the_series_switch() {
        for z in [-3.0f64, -0.5, -0.499, -0.1, -1e-9, 0.0, 1e-9, 0.3, 0.499, 0.5, 2.0] {
            let closed = if z == 0.0 { 1.0 } else { f64::exp_m1(z) / z };
            assert!((phi1(z) - closed).abs() <= 4.0 * f64::EPSILON * closed, "z = {z}: {} vs {closed}", phi1(z));
        }
    }
}
