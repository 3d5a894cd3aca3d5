//! What the integrators step: the system's right-hand side and its
//! Jacobian's shape, shared by every method's module.

use crate::physics::lanes::{self, Lane};

/// The right-hand side of an ODE with an `N`-dimensional state, on one copy
/// (`L = f64`) or on several at once (a [`Lane`] type; [`ros2`](super::ros2) only).
pub trait OdeSystem<const N: usize, L: Lane = f64> {
    fn derivative(&self, t: L, x: &[L; N]) -> [L; N];

    /// A diagonal estimate L of the Jacobian's stiff part at `x` (0 where
    /// there is none), for the exponential integrator [`etd_rk4`](super::etd_rk4).
    fn stiff_diagonal(&self, _x: &[L; N]) -> [L; N] {
        [L::splat(0.0); N]
    }

    /// An arrow-shaped approximation of the Jacobian df/dx at `(t, x)`, for
    /// the Rosenbrock-W method [`ros2`](super::ros2) (default: the stiff diagonal alone).
    fn arrow_jacobian(&self, _t: L, x: &[L; N]) -> Arrow<N, L> {
        let zero = [L::splat(0.0); N];
        Arrow { hub: 0, diagonal: self.stiff_diagonal(x), column: zero, row: zero, time_rate: zero }
    }
}

/// A matrix that is zero but for its diagonal, the row and the column of one
/// state variable (the hub): a Jacobian whose variables all couple to one
/// (the plant's velocity) but hardly to each other.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arrow<const N: usize, L = f64> {
    /// The index of the hub.
    pub hub: usize,
    /// A_ii, the hub's own included.
    pub diagonal: [L; N],
    /// A_i,hub: how each variable's rate depends on the hub (the hub's entry unused).
    pub column: [L; N],
    /// A_hub,i: how the hub's rate depends on each variable (the hub's entry unused).
    pub row: [L; N],
    /// df/dt at fixed x, for a time-dependent right-hand side (0 if none).
    pub time_rate: [L; N],
}

/// `x + h * k`, element-wise.
#[inline(always)]
pub(crate) fn axpy<L: Lane, const N: usize>(x: &[L; N], h: L, k: &[L; N]) -> [L; N] {
    lanes::from_fn(|i| x[i] + h * k[i])
}
