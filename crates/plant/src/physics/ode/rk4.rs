//! Classical Runge-Kutta: k1 = f(t, x), k2 = f(t + h/2, x + h k1/2),
//! k3 = f(t + h/2, x + h k2/2), k4 = f(t + h, x + h k3),
//! x_{n+1} = x_n + h (k1 + 2 k2 + 2 k3 + k4) / 6. Fourth order.

use super::system::{axpy, OdeSystem};

#[inline]
pub fn step<S: OdeSystem<N>, const N: usize>(sys: &S, t: f64, x: &[f64; N], h: f64) -> [f64; N] {
    let half = 0.5 * h;
    let k1 = sys.derivative(t, x);
    let k2 = sys.derivative(t + half, &axpy(x, half, &k1));
    let k3 = sys.derivative(t + half, &axpy(x, half, &k2));
    let k4 = sys.derivative(t + h, &axpy(x, h, &k3));
    std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}
