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

use super::{Arrow, OdeSystem};

/// gamma = 1 + 1/sqrt(2), the L-stable choice.
const GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;

#[inline]
pub fn step<S: OdeSystem<N>, const N: usize>(sys: &S, t: f64, x: &[f64; N], h: f64) -> [f64; N] {
    let arrow = sys.arrow_jacobian(t, x);
    let w = arrow.w_matrix(GAMMA * h);
    let drift: [f64; N] = std::array::from_fn(|i| GAMMA * h * arrow.time_rate[i]);
    let f0 = sys.derivative(t, x);
    let k1 = w.solve(&std::array::from_fn(|i| f0[i] + drift[i]));
    let f1 = sys.derivative(t + h, &std::array::from_fn(|i| x[i] + h * k1[i]));
    let k2 = w.solve(&std::array::from_fn(|i| f1[i] - 2.0 * k1[i] - drift[i]));
    std::array::from_fn(|i| x[i] + h * (1.5 * k1[i] + 0.5 * k2[i]))
}

/// W = I - c A for an arrow-shaped A, kept as its parts.
pub(crate) struct ArrowW<const N: usize> {
    hub: usize,
    /// W_ii.
    diagonal: [f64; N],
    /// W_i,hub (the hub's own entry is in `diagonal`).
    column: [f64; N],
    /// W_hub,i.
    row: [f64; N],
    /// The hub's pivot after eliminating the other rows: W_hh - sum W_hi W_ih / W_ii.
    pivot: f64,
}

impl<const N: usize> Arrow<N> {
    /// W = I - c A.
    #[inline]
    pub(crate) fn w_matrix(&self, c: f64) -> ArrowW<N> {
        let hub = self.hub;
        let diagonal: [f64; N] = std::array::from_fn(|i| 1.0 - c * self.diagonal[i]);
        let column: [f64; N] = std::array::from_fn(|i| if i == hub { 0.0 } else { -c * self.column[i] });
        let row: [f64; N] = std::array::from_fn(|i| if i == hub { 0.0 } else { -c * self.row[i] });
        let coupling: f64 = (0..N).filter(|&i| i != hub).map(|i| row[i] * column[i] / diagonal[i]).sum();
        ArrowW { hub, pivot: diagonal[hub] - coupling, diagonal, column, row }
    }
}

impl<const N: usize> ArrowW<N> {
    /// The solution k of W k = r: every row but the hub's gives k_i from
    /// k_hub; substituted into the hub's row, they leave one equation.
    #[inline]
    pub(crate) fn solve(&self, r: &[f64; N]) -> [f64; N] {
        let hub = self.hub;
        let reduced: f64 = (0..N).filter(|&i| i != hub).map(|i| self.row[i] * r[i] / self.diagonal[i]).sum();
        let k_hub = (r[hub] - reduced) / self.pivot;
        std::array::from_fn(|i| if i == hub { k_hub } else { (r[i] - self.column[i] * k_hub) / self.diagonal[i] })
    }
}
