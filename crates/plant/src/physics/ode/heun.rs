//! Heun's method (explicit trapezoid): k1 = f(t, x), k2 = f(t + h, x + h k1),
//! x_{n+1} = x_n + h (k1 + k2) / 2. Second order.

use super::system::{axpy, OdeSystem};

#[inline]
pub fn step<S: OdeSystem<N>, const N: usize>(sys: &S, t: f64, x: &[f64; N], h: f64) -> [f64; N] {
    let k1 = sys.derivative(t, x);
    let k2 = sys.derivative(t + h, &axpy(x, h, &k1));
    std::array::from_fn(|i| x[i] + 0.5 * h * (k1[i] + k2[i]))
}
