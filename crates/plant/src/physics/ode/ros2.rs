//! ROS2, the two-stage Rosenbrock-W method of Verwer, Spee, Blom and
//! Hundsdorfer (1999, "A second-order Rosenbrock method applied to
//! photochemical dispersion problems"): with W = I - gamma h A,
//! W k1 = f(t, x), W k2 = f(t + h, x + h k1) - 2 k1,
//! x_{n+1} = x_n + h (3 k1 + k2) / 2, gamma = 1 + 1/sqrt(2).
//!
//! Second order for any matrix A (a W-method), and L-stable when A is the
//! Jacobian, so a stiff mode of rate lambda decays at any h lambda. A is the
//! system's [`Arrow`] approximation of its Jacobian, solved in closed form.
//! A time-dependent f is integrated as the autonomous system with t as a
//! state (t' = 1) and the arrow's df/dt as the Jacobian's column of t:
//! W k1 = f + gamma h f_t, W k2 = f(t + h, x + h k1) - 2 k1 - gamma h f_t.
//! Without that term a stiff forced mode loses the second order.

//! The same arithmetic runs on one copy or on several lanes (`L`).

use super::system::{Arrow, OdeSystem};
use crate::physics::lanes::{self, Lane};

/// gamma = 1 + 1/sqrt(2), the L-stable choice.
const GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;

#[inline(always)]
pub fn step<L: Lane, S: OdeSystem<N, L>, const N: usize>(sys: &S, t: L, x: &[L; N], h: L) -> [L; N] {
    let arrow = sys.arrow_jacobian(t, x);
    let w = arrow.w_matrix(h * GAMMA);
    let drift: [L; N] = lanes::from_fn(|i| h * GAMMA * arrow.time_rate[i]);
    let f0 = sys.derivative(t, x);
    let k1 = w.solve(&lanes::from_fn(|i| f0[i] + drift[i]));
    let f1 = sys.derivative(t + h, &lanes::from_fn(|i| x[i] + h * k1[i]));
    let k2 = w.solve(&lanes::from_fn(|i| f1[i] - k1[i] * 2.0 - drift[i]));
    lanes::from_fn(|i| x[i] + h * (k1[i] * 1.5 + k2[i] * 0.5))
}

/// W = I - c A for an arrow-shaped A, kept as its parts.
pub(crate) struct ArrowW<const N: usize, L> {
    hub: usize,
    /// W_ii.
    diagonal: [L; N],
    /// W_i,hub (the hub's own entry is in `diagonal`).
    column: [L; N],
    /// W_hub,i.
    row: [L; N],
    /// The hub's pivot after eliminating the other rows: W_hh - sum W_hi W_ih / W_ii.
    pivot: L,
}

impl<const N: usize, L: Lane> Arrow<N, L> {
    /// W = I - c A.
    #[inline(always)]
    pub(crate) fn w_matrix(&self, c: L) -> ArrowW<N, L> {
        let hub = self.hub;
        let zero = L::splat(0.0);
        let diagonal: [L; N] = lanes::from_fn(|i| L::splat(1.0) - c * self.diagonal[i]);
        let column: [L; N] = lanes::from_fn(|i| if i == hub { zero } else { -c * self.column[i] });
        let row: [L; N] = lanes::from_fn(|i| if i == hub { zero } else { -c * self.row[i] });
        let coupling = L::sum((0..N).filter(|&i| i != hub).map(|i| row[i] * column[i] / diagonal[i]));
        ArrowW { hub, pivot: diagonal[hub] - coupling, diagonal, column, row }
    }
}

impl<const N: usize, L: Lane> ArrowW<N, L> {
    /// The solution k of W k = r: every row but the hub's gives k_i from
    /// k_hub; substituted into the hub's row, they leave one equation.
    #[inline(always)]
    pub(crate) fn solve(&self, r: &[L; N]) -> [L; N] {
        let hub = self.hub;
        let reduced = L::sum((0..N).filter(|&i| i != hub).map(|i| self.row[i] * r[i] / self.diagonal[i]));
        let k_hub = (r[hub] - reduced) / self.pivot;
        lanes::from_fn(|i| if i == hub { k_hub } else { (r[i] - self.column[i] * k_hub) / self.diagonal[i] })
    }
}
