//! Classical Runge-Kutta: k1 = f(t, x), k2 = f(t + h/2, x + h k1/2),
//! k3 = f(t + h/2, x + h k2/2), k4 = f(t + h, x + h k3),
//! x_{n+1} = x_n + h (k1 + 2 k2 + 2 k3 + k4) / 6. Fourth order.
//!
//! The same arithmetic runs on one copy or on several lanes (`L`).

use super::system::{axpy, OdeSystem};
use crate::physics::lanes::{self, Lane};

#[inline(always)]
pub fn step<L: Lane, S: OdeSystem<N, L>, const N: usize>(sys: &S, t: L, x: &[L; N], h: L) -> [L; N] {
    let half = h * 0.5;
    let k1 = sys.derivative(t, x);
    let k2 = sys.derivative(t + half, &axpy(x, half, &k1));
    let k3 = sys.derivative(t + half, &axpy(x, half, &k2));
    let k4 = sys.derivative(t + h, &axpy(x, h, &k3));
    lanes::from_fn(|i| x[i] + h / 6.0 * (k1[i] + k2[i] * 2.0 + k3[i] * 2.0 + k4[i]))
}
