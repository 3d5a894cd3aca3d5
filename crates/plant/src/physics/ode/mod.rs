//! Fixed-step explicit integrators for systems `dx/dt = f(t, x)`.
//!
//! One module per method; all take one step of size `h` from `(t, x)`. The
//! plant uses [`rk4`] with a fixed number of substeps per 20 us control tick,
//! chosen by the accuracy comparison in `tests/integrator_accuracy.rs`.

pub mod etd_rk4;
pub mod euler;
pub mod heun;
pub mod rk4;
pub mod ros2;
mod system;

pub use system::{Arrow, OdeSystem};

/// The methods available to the plant, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    Euler,
    Heun,
    Rk4,
    EtdRk4,
    /// The Rosenbrock-W method [`ros2`] with the system's arrow Jacobian.
    Ros2,
}

impl Method {
    #[inline]
    pub fn step<S: OdeSystem<N>, const N: usize>(self, sys: &S, t: f64, x: &[f64; N], h: f64) -> [f64; N] {
        match self {
            Method::Euler => euler::step(sys, t, x, h),
            Method::Heun => heun::step(sys, t, x, h),
            Method::Rk4 => rk4::step(sys, t, x, h),
            Method::EtdRk4 => etd_rk4::step(sys, t, x, h),
            Method::Ros2 => ros2::step(sys, t, x, h),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y' = -y + cos(t): y(t) = 0.5 (cos t + sin t) + (y0 - 0.5) e^-t.
    struct Forced;
    impl OdeSystem<1> for Forced {
        fn derivative(&self, t: f64, x: &[f64; 1]) -> [f64; 1] {
            [-x[0] + t.cos()]
        }
    }

    /// Harmonic oscillator x'' = -w^2 x, x(0) = 1, v(0) = 0.
    struct Oscillator(f64);
    impl OdeSystem<2> for Oscillator {
        fn derivative(&self, _t: f64, x: &[f64; 2]) -> [f64; 2] {
            [x[1], -self.0 * self.0 * x[0]]
        }
    }

    fn global_error<S: OdeSystem<N>, const N: usize>(
        method: Method,
        sys: &S,
        x0: [f64; N],
        t_end: f64,
        steps: usize,
        exact: impl Fn(f64) -> [f64; N],
    ) -> f64 {
        // Largest error over the whole trajectory (an endpoint alone can sit
        // near a sign change of the error and blur the observed order).
        let h = t_end / steps as f64;
        let mut x = x0;
        let mut worst: f64 = 0.0;
        for k in 0..steps {
            x = method.step(sys, k as f64 * h, &x, h);
            let e = exact((k + 1) as f64 * h);
            worst = x.iter().zip(e.iter()).map(|(a, b)| (a - b).abs()).fold(worst, f64::max);
        }
        worst
    }

    fn observed_order<S: OdeSystem<N>, const N: usize>(
        method: Method,
        sys: &S,
        x0: [f64; N],
        exact: impl Fn(f64) -> [f64; N] + Copy,
    ) -> f64 {
        let coarse = global_error(method, sys, x0, 2.0, 100, exact);
        let fine = global_error(method, sys, x0, 2.0, 200, exact);
        (coarse / fine).log2()
    }

    /// y' = -k (y - cos t) - sin t with k = 1e6: the solution y = cos t
    /// attracts at rate k. Stiff, with the stiff part on the diagonal.
    struct StiffForced(f64);
    impl OdeSystem<1> for StiffForced {
        fn derivative(&self, t: f64, x: &[f64; 1]) -> [f64; 1] {
            [-self.0 * (x[0] - t.cos()) - t.sin()]
        }
        fn stiff_diagonal(&self, _x: &[f64; 1]) -> [f64; 1] {
            [-self.0]
        }
        fn arrow_jacobian(&self, t: f64, x: &[f64; 1]) -> Arrow<1> {
            let time_rate = [-self.0 * t.sin() - t.cos()];
            Arrow { hub: 0, diagonal: self.stiff_diagonal(x), column: [0.0], row: [0.0], time_rate }
        }
    }

    #[test]
    fn etd_rk4_is_stable_far_beyond_rk4_on_a_stiff_diagonal() {
        let sys = StiffForced(1e6);
        let h = 1e-3; // h k = 1000, where RK4 needs h k < 2.785
        let exact = |t: f64| [t.cos()];
        let etd = global_error(Method::EtdRk4, &sys, [1.0], 1.0, 1000, exact);
        assert!(etd < 1e-6, "ETD-RK4 error {etd}");
        let rk4 = global_error(Method::Rk4, &sys, [1.0], 10.0 * h, 10, exact);
        assert!(rk4.is_nan() || rk4 > 1.0, "plain RK4 should blow up here, error {rk4}");
        // Without a stiff part it is classical RK4 (up to rounding).
        let osc = Oscillator(3.0);
        let e1 =
            global_error(Method::EtdRk4, &osc, [1.0, 0.0], 2.0, 100, |t| [(3.0 * t).cos(), -3.0 * (3.0 * t).sin()]);
        let e2 = global_error(Method::Rk4, &osc, [1.0, 0.0], 2.0, 100, |t| [(3.0 * t).cos(), -3.0 * (3.0 * t).sin()]);
        assert!((e1 - e2).abs() < 1e-9 * e2, "{e1} vs {e2}");
    }

    #[test]
    fn convergence_orders_match_theory() {
        let forced_exact = |t: f64| [0.5 * (t.cos() + t.sin()) + (2.0 - 0.5) * (-t).exp()];
        let w = 3.0;
        let osc_exact = move |t: f64| [(w * t).cos(), -w * (w * t).sin()];
        for (method, order) in
            [(Method::Euler, 1.0), (Method::Heun, 2.0), (Method::Rk4, 4.0), (Method::EtdRk4, 4.0), (Method::Ros2, 2.0)]
        {
            let p1 = observed_order(method, &Forced, [2.0], forced_exact);
            let p2 = observed_order(method, &Oscillator(w), [1.0, 0.0], osc_exact);
            for p in [p1, p2] {
                assert!((p - order).abs() < 0.15, "{method:?}: observed order {p}, expected {order}");
            }
        }
    }

    #[test]
    fn ros2_is_stable_on_a_stiff_diagonal_and_second_order_with_its_jacobian() {
        let sys = StiffForced(1e6);
        let exact = |t: f64| [t.cos()];
        // h k = 1000: L-stable, so the stiff mode is damped and the slow
        // solution y = cos t followed.
        let error = global_error(Method::Ros2, &sys, [1.0], 1.0, 1000, exact);
        assert!(error < 1e-5, "ROS2 error {error}");
        // Second order also off the slow manifold, with the Jacobian in W:
        // y(0) = 2 starts a transient e^(-k t) that the steps resolve.
        let mild = StiffForced(5.0);
        let transient = |t: f64| [t.cos() + (-5.0 * t).exp()];
        let p = observed_order(Method::Ros2, &mild, [2.0], transient);
        assert!((p - 2.0).abs() < 0.2, "observed order {p}");
    }

    /// A linear system with an arrow-shaped matrix: x' = A x.
    struct Linear(Arrow<4>);
    impl OdeSystem<4> for Linear {
        fn derivative(&self, _t: f64, x: &[f64; 4]) -> [f64; 4] {
            let a = &self.0;
            std::array::from_fn(|i| {
                if i == a.hub {
                    a.diagonal[i] * x[i] + (0..4).filter(|&j| j != a.hub).map(|j| a.row[j] * x[j]).sum::<f64>()
                } else {
                    a.diagonal[i] * x[i] + a.column[i] * x[a.hub]
                }
            })
        }
        fn arrow_jacobian(&self, _t: f64, _x: &[f64; 4]) -> Arrow<4> {
            self.0
        }
    }

    #[test]
    fn the_arrow_solve_inverts_w() {
        let a = Arrow {
            hub: 1,
            diagonal: [-3e5, -2.0, -7e5, 0.0],
            column: [1.0, 9.0, -4e9, 2.5],
            row: [-3e3, 0.0, 1e-4, -5.0],
            time_rate: [0.0; 4],
        };
        let c = 1.7e-6;
        let w = a.w_matrix(c);
        let r = [0.3, -1.2, 4.0e6, 7.0];
        let k = w.solve(&r);
        // W k = k - c A k must give r back.
        let ak = Linear(a).derivative(0.0, &k);
        for i in 0..4 {
            let back = k[i] - c * ak[i];
            assert!((back - r[i]).abs() <= 1e-9 * r[i].abs().max(1.0), "row {i}: {back} against {}", r[i]);
        }
    }
}
