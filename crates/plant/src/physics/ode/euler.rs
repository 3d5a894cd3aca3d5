//! Forward Euler: x_{n+1} = x_n + h f(t_n, x_n). First order.

use super::system::{axpy, OdeSystem};

#[inline]
pub fn step<S: OdeSystem<N>, const N: usize>(sys: &S, t: f64, x: &[f64; N], h: f64) -> [f64; N] {
    axpy(x, h, &sys.derivative(t, x))
}
