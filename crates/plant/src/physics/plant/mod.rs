//! FVVHA plant dynamics: eqs. (1)-(11), (14)-(17) and (22) of the paper.
//!
//! State (eq. 21): lift y, velocity v, pressures P_B, P_C, P_D and the LuGre
//! bristle deflection z. The right-hand side [`plant_rhs`] is a pure,
//! allocation-free function of the state, the real valve opening x_v and the
//! parameters. Where the printed equations cannot be used literally the
//! choice taken is named next to the code and explained in docs/physics.md.
//! `state.rs` and `model.rs` hold the state and the prepared parameters
//! that `equations.rs` (the laws, on one plant or on lanes) and `substep.rs`
//! (the plant over one integration substep: the moving spool, the held-valve
//! shortcut, the stops, as the integrators see it) read.

mod equations;
mod model;
mod state;
mod substep;

pub(crate) use equations::{Coefficients, ModelLanes};
pub use model::Model;
pub use state::{PlantState, STATE_DIM};
pub(crate) use substep::{project_onto_stops, HeldSubsteps, PlantOverSubstep, SpoolOverSubstep, MAX_PIECE_BOUNDS};

use crate::physics::ode::Arrow;

impl Model {
    /// Signed orifice velocity term sgn(dP) sqrt(2/rho |dP|) of eqs. (5)-(7) \[m/s\].
    ///
    /// Below |dP| = dP_lam the square root (infinite slope at 0) is replaced by
    /// the cubic sqrt(2/rho dP_lam) (5 s - s^3)/4 with s = dP/dP_lam, which
    /// matches the turbulent law's value and slope at |dP| = dP_lam (C1, so
    /// fixed-step integrators do not chatter at 0; a straight line through 0
    /// could match the value but not the slope).
    #[inline]
    pub fn orifice(&self, dp: f64) -> f64 {
        equations::orifice(self, dp)
    }

    /// d orifice(dP) / d dP \[m/s per Pa\].
    #[inline]
    pub fn orifice_slope(&self, dp: f64) -> f64 {
        equations::orifice_slope(self, dp)
    }

    /// The stiff decay rates of chambers B and D, d(dP/dt)/dP through their
    /// ports to P_l and the leakage from C \[1/s, negative\]: up to 1e6 1/s in
    /// the laminar region, far faster than anything else in the plant.
    #[inline]
    pub fn port_rates(&self, s: &PlantState) -> (f64, f64) {
        equations::port_rates(self, s)
    }

    /// Flow through a fully open orifice per valve unit of opening, C_dC omega
    /// sqrt(2/rho dP), with the drop floored at dP_lam \[m^3/s per valve
    /// unit\] (used by the controller's inversion of eq. 6).
    #[inline]
    pub fn valve_flow_per_opening(&self, drop: f64) -> f64 {
        self.valve_gain * self.orifice(drop.max(self.params.laminar_dp))
    }

    /// Flow into chamber C through the proportional valve, eq. (6) \[m^3/s\].
    ///
    /// x_v >= 0 connects C to the supply P_h, x_v < 0 to the drain P_l (s(x_v),
    /// eq. 11). The signed root lets oil flow backwards when the pressure drop
    /// reverses, which eq. (6) as printed leaves undefined.
    #[inline]
    pub fn valve_flow(&self, x_v: f64, p_c: f64) -> f64 {
        equations::valve_flow(self, x_v, p_c)
    }

    /// Spring force, eq. (17) \[N\]: beta_1 (y + x_0)^2 + beta_2 (y + x_0) + beta_3.
    #[inline]
    pub fn spring_force(&self, lift: f64) -> f64 {
        equations::spring_force(self, lift)
    }

    /// d F_s / d y \[N/m\].
    #[inline]
    pub fn spring_stiffness(&self, lift: f64) -> f64 {
        equations::spring_stiffness(self, lift)
    }

    /// LuGre steady-state function g(v) = alpha_0 + alpha_1 exp(-(v/v_s)^2) of eq. (22) \[m\].
    #[inline]
    pub fn bristle_limit(&self, velocity: f64) -> f64 {
        equations::bristle_limit(self, velocity)
    }

    /// Bristle rate dz/dt = v - |v| z / g(v), eq. (22) \[m/s\].
    #[inline]
    pub fn bristle_rate(&self, velocity: f64, bristle: f64) -> f64 {
        equations::bristle_rate(self, velocity, bristle)
    }

    /// Direction and seal deformation coefficients mu_d(v) delta(y), eqs. (15)-(16).
    #[inline]
    pub fn friction_coefficient(&self, lift: f64, velocity: f64) -> f64 {
        equations::friction_coefficient(self, lift, velocity)
    }

    /// d delta / d y divided by delta, eq. (16) \[1/m\].
    pub fn seal_deformation_gradient(&self) -> f64 {
        self.inv_four_x_max
    }

    /// Improved LuGre friction, eq. (14) \[N\], given dz/dt:
    /// F_f = mu_d(v) delta(y) (sigma_0 z + sigma_1 dz/dt + sigma_2 v).
    #[inline]
    pub fn friction_force(&self, lift: f64, velocity: f64, bristle: f64, bristle_rate: f64) -> f64 {
        equations::friction_force(self, lift, velocity, bristle, bristle_rate)
    }

    /// Forces other than the chamber-C pressure force, eq. (1) without d \[N\]:
    /// P_B A_B - P_D A_D + m g - F_f - F_s.
    #[inline]
    pub fn other_forces(&self, lift: f64, p_b: f64, p_d: f64, friction: f64) -> f64 {
        equations::other_forces(self, lift, p_b, p_d, friction)
    }

    /// Net force on the moving parts without the seat reaction, eq. (1) without d \[N\].
    #[inline]
    pub fn net_force(&self, s: &PlantState, friction: f64) -> f64 {
        equations::net_force(self, s, friction)
    }

    /// The seat (lift 0) and the stroke end hold the valve while the net force
    /// pushes it into them; otherwise it moves freely.
    #[inline]
    pub fn held_by_stop(&self, s: &PlantState, force: f64) -> bool {
        equations::held_by_stop(self, s, force)
    }

    /// Pressure rates of chambers B, C, D, eqs. (2)-(9), for the lift rate
    /// `lift_rate` and real valve opening `x_v` \[Pa/s\]; volumes constant
    /// (paper, after eq. 4).
    #[inline(always)]
    pub fn pressure_rates(&self, s: &PlantState, lift_rate: f64, x_v: f64) -> [f64; 3] {
        equations::pressure_rates(self, s, lift_rate, x_v)
    }

    /// Chamber B alone, eqs. (2), (5), (8): dP_B/dt through its port to P_l
    /// and the leakage from C, and its slope d(dP_B/dt)/dP_B \[Pa/s, 1/s\].
    #[inline(always)]
    pub fn chamber_b_rate(&self, p_b: f64, p_c: f64, lift_rate: f64) -> (f64, f64) {
        equations::chamber_b_rate(self, p_b, p_c, lift_rate)
    }

    /// Chamber D alone, eqs. (4), (7), (9), as [`Self::chamber_b_rate`].
    #[inline(always)]
    pub fn chamber_d_rate(&self, p_d: f64, p_c: f64, lift_rate: f64) -> (f64, f64) {
        equations::chamber_d_rate(self, p_d, p_c, lift_rate)
    }

    /// Acceleration of the moving parts for a net force, 0 while a stop holds them \[m/s^2\].
    #[inline]
    pub fn acceleration(&self, s: &PlantState, force: f64) -> f64 {
        if self.held_by_stop(s, force) {
            0.0
        } else {
            force * self.inv_m
        }
    }

    /// d(dP_C/dt)/dP_C through the valve and the leakages to B and D, eqs.
    /// (3), (6), (8)-(9), at the real opening `x_v` \[1/s\].
    #[inline]
    fn chamber_c_slope(&self, p_c: f64, x_v: f64) -> f64 {
        equations::chamber_c_slope(self, p_c, x_v)
    }

    /// d(dP_C/dt)/dt at fixed P_C while the opening moves at `opening_rate` \[Pa/s^2\].
    #[inline]
    fn chamber_c_time_rate(&self, p_c: f64, x_v: f64, opening_rate: f64) -> f64 {
        equations::chamber_c_time_rate(self, p_c, x_v, opening_rate)
    }

    /// The plant's Jacobian d rhs / d state at `s`, as an [`Arrow`] around
    /// the velocity for the Rosenbrock-W method: the self-rates of the lift
    /// (none), P_B, P_C, P_D and the bristle, their dependence on the
    /// velocity (y' = v, the chambers' displacement flows, dz/dt), and the
    /// acceleration's dependence on each (pressure areas, spring stiffness,
    /// bristle stiffness). Left out: the leakage couplings between the
    /// chambers (C_lB, C_lD, far slower than the ports), the Stribeck slope of
    /// g(v) and the cavitation floor. While a stop holds the valve, only the
    /// pressures move. `opening_rate` is dx_v/dt, for the time column.
    pub fn arrow_jacobian(&self, s: &PlantState, x_v: f64, opening_rate: f64) -> Arrow<STATE_DIM> {
        equations::arrow_jacobian(self, s, x_v, opening_rate)
    }

    /// Right-hand side of the plant, eqs. (1)-(11), (14)-(17), (22): d/dt of
    /// every state variable for the real valve opening `x_v` (normalized,
    /// after the dead band of eq. 13).
    ///
    /// Not in the printed equations: the seat and stroke-end stops (no motion
    /// into them, see [`Model::held_by_stop`]) and the cavitation floor (a
    /// pressure at P_min cannot fall further).
    #[inline]
    pub fn rhs(&self, s: &PlantState, x_v: f64) -> PlantState {
        equations::rhs(self, s, x_v)
    }
}

/// The plant's right-hand side f(state, x_v, params), eqs. (1)-(11),
/// (14)-(17), (22); see [`Model::rhs`].
#[inline]
pub fn plant_rhs(s: &PlantState, x_v: f64, model: &Model) -> PlantState {
    model.rhs(s, x_v)
}
