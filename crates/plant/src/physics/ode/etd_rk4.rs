//! Fourth-order exponential time differencing RK (Cox & Matthews, 2002) for
//! x' = L x + N(t, x) with L diagonal: the stiff linear part is integrated
//! exactly, the rest N = f - L x by an RK4-like combination. With L = 0 it is
//! exactly classical RK4. L is frozen at the step's start
//! ([`super::OdeSystem::stiff_diagonal`]); it only needs to capture the stiff
//! decay rates.
//!
//! With z = L h and E = e^{z/2}:
//! a = E x + h/2 phi1(z/2) N(t, x)
//! b = E x + h/2 phi1(z/2) N(t + h/2, a)
//! c = E a + h/2 phi1(z/2) (2 N(t + h/2, b) - N(t, x))
//! x_{n+1} = E^2 x + h [f1 N(x) + 2 f2 (N(a) + N(b)) + f3 N(t + h, c)]
//! phi1(w) = (e^w - 1)/w, f1 = (-4 - z + e^z (4 - 3z + z^2))/z^3,
//! f2 = (2 + z + e^z (z - 2))/z^3, f3 = (-4 - 3z - z^2 + e^z (4 - z))/z^3,
//! each by its Taylor series where |z| < 1 (the closed forms cancel there).

use super::system::OdeSystem;

/// Coefficients (E, h/2 phi1(z/2), f1, f2, f3) for one component.
#[derive(Clone, Copy)]
struct Coefficients {
    e_half: f64,
    half_phi1: f64,
    f1: f64,
    f2: f64,
    f3: f64,
}

const RK4: Coefficients = Coefficients { e_half: 1.0, half_phi1: 1.0, f1: 1.0 / 6.0, f2: 1.0 / 6.0, f3: 1.0 / 6.0 };

/// Series length where |z| < 1: the first dropped term is below 1e-18.
const TERMS: usize = 16;

/// Taylor coefficients, index j: [1/(j+1)!, (j+1)^2/(j+3)!, (j+1)/(j+3)!, (1-j)/(j+3)!]
/// for phi1 and f1, f2, f3.
const SERIES: [[f64; 4]; TERMS] = {
    let mut out = [[0.0; 4]; TERMS];
    let (mut fact1, mut fact3) = (1.0, 6.0); // (j+1)!, (j+3)!
    let mut j = 0;
    while j < TERMS {
        let jf = j as f64;
        out[j] = [1.0 / fact1, (jf + 1.0) * (jf + 1.0) / fact3, (jf + 1.0) / fact3, (1.0 - jf) / fact3];
        fact1 *= jf + 2.0;
        fact3 *= jf + 4.0;
        j += 1;
    }
    out
};

fn coefficients(z: f64) -> Coefficients {
    if z == 0.0 {
        return RK4;
    }
    let w = 0.5 * z;
    let e_half = crate::physics::exp::exp(w);
    if z.abs() < 1.0 {
        let horner = |k: usize, x: f64| SERIES.iter().rev().fold(0.0, |acc, c| acc * x + c[k]);
        return Coefficients { e_half, half_phi1: horner(0, w), f1: horner(1, z), f2: horner(2, z), f3: horner(3, z) };
    }
    let e = e_half * e_half;
    let inv_z3 = 1.0 / (z * z * z);
    Coefficients {
        e_half,
        half_phi1: (e_half - 1.0) / w,
        f1: (-4.0 - z + e * (4.0 - 3.0 * z + z * z)) * inv_z3,
        f2: (2.0 + z + e * (z - 2.0)) * inv_z3,
        f3: (-4.0 - 3.0 * z - z * z + e * (4.0 - z)) * inv_z3,
    }
}

#[inline]
pub fn step<S: OdeSystem<N>, const N: usize>(sys: &S, t: f64, x: &[f64; N], h: f64) -> [f64; N] {
    let half = 0.5 * h;
    let l = sys.stiff_diagonal(x);
    let c: [Coefficients; N] = std::array::from_fn(|i| coefficients(l[i] * h));
    let rest = |t: f64, u: &[f64; N]| -> [f64; N] {
        let f = sys.derivative(t, u);
        std::array::from_fn(|i| f[i] - l[i] * u[i])
    };
    let nx = rest(t, x);
    let a = std::array::from_fn(|i| c[i].e_half * x[i] + half * c[i].half_phi1 * nx[i]);
    let na = rest(t + half, &a);
    let b = std::array::from_fn(|i| c[i].e_half * x[i] + half * c[i].half_phi1 * na[i]);
    let nb = rest(t + half, &b);
    let cc = std::array::from_fn(|i| c[i].e_half * a[i] + half * c[i].half_phi1 * (2.0 * nb[i] - nx[i]));
    let nc = rest(t + h, &cc);
    std::array::from_fn(|i| {
        let k = &c[i];
        k.e_half * k.e_half * x[i] + h * (k.f1 * nx[i] + 2.0 * k.f2 * (na[i] + nb[i]) + k.f3 * nc[i])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The series and the closed forms agree where both are accurate.
    #[test]
    fn series_and_closed_forms_meet_at_the_switch() {
        let closed = |z: f64| {
            let e = z.exp();
            let z3 = z * z * z;
            [
                ((0.5 * z).exp() - 1.0) / (0.5 * z),
                (-4.0 - z + e * (4.0 - 3.0 * z + z * z)) / z3,
                (2.0 + z + e * (z - 2.0)) / z3,
                (-4.0 - 3.0 * z - z * z + e * (4.0 - z)) / z3,
            ]
        };
        for z in [-0.999, -0.9, 0.9, 0.999] {
            let c = coefficients(z);
            let got = [c.half_phi1, c.f1, c.f2, c.f3];
            for (g, want) in got.iter().zip(closed(z)) {
                assert!((g - want).abs() < 1e-12, "z = {z}: {g} vs {want}");
            }
        }
        let tiny = coefficients(1e-9);
        assert!((tiny.f1 - 1.0 / 6.0).abs() < 1e-9 && (tiny.half_phi1 - 1.0).abs() < 1e-9);
    }
}
