//! FVVHA plant dynamics: eqs. (1)-(11), (14)-(17) and (22) of the paper.
//!
//! State (eq. 21): lift y, velocity v, pressures P_B, P_C, P_D and the LuGre
//! bristle deflection z. The right-hand side [`plant_rhs`] is a pure,
//! allocation-free function of the state, the real valve opening x_v and the
//! parameters. Where the printed equations cannot be used literally the
//! choice taken is named next to the code and explained in docs/physics.md.
//! `substep.rs`: the plant over one integration substep (the moving spool,
//! the held-valve shortcut, the stops), as the integrators see it.

use crate::physics::ode::Arrow;
use crate::physics::params::Params;

/// Number of plant state variables.
pub const STATE_DIM: usize = 6;

/// Plant state (eq. 21), SI units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlantState {
    /// Engine-valve lift y = x_1 \[m\], 0 on the seat.
    pub lift: f64,
    /// Engine-valve velocity x_2 \[m/s\], positive opening.
    pub velocity: f64,
    /// Chamber B pressure x_3 \[Pa\], absolute.
    pub p_b: f64,
    /// Chamber C pressure x_4 \[Pa\], absolute.
    pub p_c: f64,
    /// Chamber D pressure x_5 \[Pa\], absolute.
    pub p_d: f64,
    /// LuGre bristle deflection x_6 = z \[m\].
    pub bristle: f64,
}

impl PlantState {
    /// At rest on the seat with every chamber at the low pressure P_l.
    pub fn at_rest(p: &Params) -> Self {
        Self { lift: 0.0, velocity: 0.0, p_b: p.p_l, p_c: p.p_l, p_d: p.p_l, bristle: 0.0 }
    }

    pub fn to_array(&self) -> [f64; STATE_DIM] {
        [self.lift, self.velocity, self.p_b, self.p_c, self.p_d, self.bristle]
    }

    pub fn from_array(x: &[f64; STATE_DIM]) -> Self {
        Self { lift: x[0], velocity: x[1], p_b: x[2], p_c: x[3], p_d: x[4], bristle: x[5] }
    }

    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// The parameters prepared for the right-hand side: the combinations the
/// equations use, computed once (divisions and square roots out of the
/// per-step path). Every physics function of the plant is a method of this.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Model {
    params: Params,
    two_over_rho: f64,
    laminar_root: f64,
    inv_laminar_dp: f64,
    inv_stribeck_velocity: f64,
    /// (v/v_s)^2 above which alpha_1 exp(-(v/v_s)^2) < alpha_0 eps / 7, below
    /// half an ulp of alpha_0, so adding it cannot change the sum.
    stribeck_cutoff: f64,
    inv_four_x_max: f64,
    inv_m: f64,
    beta_over_v_b: f64,
    beta_over_v_c: f64,
    beta_over_v_d: f64,
    port_b: f64,
    port_d: f64,
    valve_gain: f64,
}

impl Model {
    /// Validates the parameters and prepares them.
    pub fn new(params: Params) -> crate::error::Result<Self> {
        params.validate()?;
        let p = params;
        Ok(Self {
            two_over_rho: 2.0 / p.rho,
            laminar_root: (2.0 / p.rho * p.laminar_dp).sqrt(),
            inv_laminar_dp: 1.0 / p.laminar_dp,
            inv_stribeck_velocity: 1.0 / p.stribeck_velocity,
            stribeck_cutoff: (p.alpha1 / (p.alpha0 * f64::EPSILON)).ln().max(0.0) + 2.0,
            inv_four_x_max: 1.0 / (4.0 * p.x_max),
            inv_m: 1.0 / p.m,
            beta_over_v_b: p.beta_e / p.v_b,
            beta_over_v_c: p.beta_e / p.v_c,
            beta_over_v_d: p.beta_e / p.v_d,
            port_b: p.c_db * p.a_vb,
            port_d: p.c_dd * p.a_vd,
            valve_gain: p.c_dc * p.omega,
            params,
        })
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Signed orifice velocity term sgn(dP) sqrt(2/rho |dP|) of eqs. (5)-(7) \[m/s\].
    ///
    /// Below |dP| = dP_lam the square root (infinite slope at 0) is replaced by
    /// the cubic sqrt(2/rho dP_lam) (5 s - s^3)/4 with s = dP/dP_lam, which
    /// matches the turbulent law's value and slope at |dP| = dP_lam (C1, so
    /// fixed-step integrators do not chatter at 0; a straight line through 0
    /// could match the value but not the slope).
    #[inline]
    pub fn orifice(&self, dp: f64) -> f64 {
        let s = dp * self.inv_laminar_dp;
        if s.abs() >= 1.0 {
            (self.two_over_rho * dp.abs()).sqrt().copysign(dp)
        } else {
            self.laminar_root * 0.25 * s * (5.0 - s * s)
        }
    }

    /// d orifice(dP) / d dP \[m/s per Pa\].
    #[inline]
    pub fn orifice_slope(&self, dp: f64) -> f64 {
        let s = dp * self.inv_laminar_dp;
        if s.abs() >= 1.0 {
            0.5 * self.two_over_rho / (self.two_over_rho * dp.abs()).sqrt()
        } else {
            self.laminar_root * 0.25 * (5.0 - 3.0 * s * s) * self.inv_laminar_dp
        }
    }

    /// The stiff decay rates of chambers B and D, d(dP/dt)/dP through their
    /// ports to P_l and the leakage from C \[1/s, negative\]: up to 1e6 1/s in
    /// the laminar region, far faster than anything else in the plant.
    #[inline]
    pub fn port_rates(&self, s: &PlantState) -> (f64, f64) {
        (self.chamber_b_rate(s.p_b, s.p_c, 0.0).1, self.chamber_d_rate(s.p_d, s.p_c, 0.0).1)
    }

    /// Flow through a fully open orifice per unit opening, C_dC omega sqrt(2/rho dP), with the
    /// drop floored at dP_lam \[m^3/s per unit\] (used by the controller's inversion of eq. 6).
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
        self.valve_gain * x_v * self.orifice(self.valve_drop(x_v, p_c))
    }

    /// The pressure drop across the open valve: P_h - P_C towards the supply
    /// (x_v >= 0), P_C - P_l towards the drain \[Pa\].
    #[inline]
    fn valve_drop(&self, x_v: f64, p_c: f64) -> f64 {
        let p = &self.params;
        if x_v >= 0.0 {
            p.p_h - p_c
        } else {
            p_c - p.p_l
        }
    }

    /// Spring force, eq. (17) \[N\]: beta_1 (y + x_0)^2 + beta_2 (y + x_0) + beta_3.
    #[inline]
    pub fn spring_force(&self, lift: f64) -> f64 {
        let p = &self.params;
        let compression = lift + p.spring_precompression;
        (p.spring_beta1 * compression + p.spring_beta2) * compression + p.spring_beta3
    }

    /// d F_s / d y \[N/m\].
    #[inline]
    pub fn spring_stiffness(&self, lift: f64) -> f64 {
        let p = &self.params;
        2.0 * p.spring_beta1 * (lift + p.spring_precompression) + p.spring_beta2
    }

    /// LuGre steady-state function g(v) = alpha_0 + alpha_1 exp(-(v/v_s)^2) of eq. (22) \[m\].
    #[inline]
    pub fn bristle_limit(&self, velocity: f64) -> f64 {
        let r = velocity * self.inv_stribeck_velocity;
        let r2 = r * r;
        if r2 > self.stribeck_cutoff {
            // The Stribeck term no longer changes the sum in double precision.
            return self.params.alpha0;
        }
        self.params.alpha0 + self.params.alpha1 * crate::physics::math::exp(-r2)
    }

    /// Bristle rate dz/dt = v - |v| z / g(v), eq. (22) \[m/s\].
    #[inline]
    pub fn bristle_rate(&self, velocity: f64, bristle: f64) -> f64 {
        if velocity == 0.0 {
            return 0.0;
        }
        velocity - velocity.abs() / self.bristle_limit(velocity) * bristle
    }

    /// Direction and seal deformation coefficients mu_d(v) delta(y), eqs. (15)-(16).
    #[inline]
    pub fn friction_coefficient(&self, lift: f64, velocity: f64) -> f64 {
        let p = &self.params;
        let mu = if velocity >= 0.0 { p.mu_d_pos } else { p.mu_d_neg };
        if lift == 0.0 {
            return mu; // seated: delta = e^0, skip the call
        }
        mu * crate::physics::math::exp(lift * self.inv_four_x_max)
    }

    /// d delta / d y divided by delta, eq. (16) \[1/m\].
    pub fn seal_deformation_gradient(&self) -> f64 {
        self.inv_four_x_max
    }

    /// Improved LuGre friction, eq. (14) \[N\], given dz/dt:
    /// F_f = mu_d(v) delta(y) (sigma_0 z + sigma_1 dz/dt + sigma_2 v).
    #[inline]
    pub fn friction_force(&self, lift: f64, velocity: f64, bristle: f64, bristle_rate: f64) -> f64 {
        let p = &self.params;
        self.friction_coefficient(lift, velocity) * (p.sigma0 * bristle + p.sigma1 * bristle_rate + p.sigma2 * velocity)
    }

    /// Forces other than the chamber-C pressure force, eq. (1) without d \[N\]:
    /// P_B A_B - P_D A_D + m g - F_f - F_s.
    #[inline]
    pub fn other_forces(&self, lift: f64, p_b: f64, p_d: f64, friction: f64) -> f64 {
        let p = &self.params;
        p_b * p.a_b - p_d * p.a_d + p.m * p.gravity - friction - self.spring_force(lift)
    }

    /// Net force on the moving parts without the seat reaction, eq. (1) without d \[N\].
    #[inline]
    pub fn net_force(&self, s: &PlantState, friction: f64) -> f64 {
        self.other_forces(s.lift, s.p_b, s.p_d, friction) + s.p_c * self.params.a_c
    }

    /// The seat (lift 0) and the stroke end hold the valve while the net force
    /// pushes it into them; otherwise it moves freely.
    #[inline]
    pub fn held_by_stop(&self, s: &PlantState, force: f64) -> bool {
        (s.lift <= 0.0 && s.velocity <= 0.0 && force <= 0.0)
            || (s.lift >= self.params.stroke_end && s.velocity >= 0.0 && force >= 0.0)
    }

    /// Pressure rates of chambers B, C, D, eqs. (2)-(9), for the lift rate
    /// `lift_rate` and real valve opening `x_v` \[Pa/s\]; volumes constant
    /// (paper, after eq. 4).
    #[inline(always)]
    pub fn pressure_rates(&self, s: &PlantState, lift_rate: f64, x_v: f64) -> [f64; 3] {
        let p = &self.params;
        let q_cb = p.c_lb * (s.p_c - s.p_b);
        let q_cd = p.c_ld * (s.p_c - s.p_d);
        let q_c = self.valve_flow(x_v, s.p_c);
        [
            self.chamber_b_rate(s.p_b, s.p_c, lift_rate).0,
            self.beta_over_v_c * (q_c - q_cb - q_cd - p.a_c * lift_rate),
            self.chamber_d_rate(s.p_d, s.p_c, lift_rate).0,
        ]
    }

    /// Chamber B alone, eqs. (2), (5), (8): dP_B/dt through its port to P_l
    /// and the leakage from C, and its slope d(dP_B/dt)/dP_B \[Pa/s, 1/s\].
    #[inline(always)]
    pub fn chamber_b_rate(&self, p_b: f64, p_c: f64, lift_rate: f64) -> (f64, f64) {
        let p = &self.params;
        let q_b = self.port_b * self.orifice(p.p_l - p_b);
        let q_cb = p.c_lb * (p_c - p_b);
        let slope = -self.beta_over_v_b * (self.port_b * self.orifice_slope(p.p_l - p_b) + p.c_lb);
        (self.beta_over_v_b * (q_b + q_cb - p.a_b * lift_rate), slope)
    }

    /// Chamber D alone, eqs. (4), (7), (9), as [`Self::chamber_b_rate`].
    #[inline(always)]
    pub fn chamber_d_rate(&self, p_d: f64, p_c: f64, lift_rate: f64) -> (f64, f64) {
        let p = &self.params;
        let q_d = self.port_d * self.orifice(p.p_l - p_d);
        let q_cd = p.c_ld * (p_c - p_d);
        let slope = -self.beta_over_v_d * (self.port_d * self.orifice_slope(p.p_l - p_d) + p.c_ld);
        (self.beta_over_v_d * (q_d + q_cd + p.a_d * lift_rate), slope)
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
        let p = &self.params;
        let valve = -x_v.abs() * self.orifice_slope(self.valve_drop(x_v, p_c));
        self.beta_over_v_c * (self.valve_gain * valve - p.c_lb - p.c_ld)
    }

    /// d(dP_C/dt)/dt at fixed P_C while the opening moves at `opening_rate` \[Pa/s^2\].
    #[inline]
    fn chamber_c_time_rate(&self, p_c: f64, x_v: f64, opening_rate: f64) -> f64 {
        self.beta_over_v_c * self.valve_gain * self.orifice(self.valve_drop(x_v, p_c)) * opening_rate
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
        let p = &self.params;
        let (b_slope, d_slope) = self.port_rates(s);
        let c_slope = self.chamber_c_slope(s.p_c, x_v);
        let mut time_rate = [0.0; STATE_DIM];
        time_rate[3] = self.chamber_c_time_rate(s.p_c, x_v, opening_rate);
        let v = s.velocity;
        let z_rate = self.bristle_rate(v, s.bristle);
        let friction = self.friction_force(s.lift, v, s.bristle, z_rate);
        let mut arrow = Arrow {
            hub: 1,
            diagonal: [0.0, 0.0, b_slope, c_slope, d_slope, 0.0],
            column: [0.0; STATE_DIM],
            row: [0.0; STATE_DIM],
            time_rate,
        };
        if self.held_by_stop(s, self.net_force(s, friction)) {
            return arrow;
        }
        let coefficient = self.friction_coefficient(s.lift, v);
        let z_self = if v == 0.0 { 0.0 } else { -v.abs() / self.bristle_limit(v) };
        let z_of_v = if v == 0.0 { 1.0 } else { 1.0 - v.signum() * s.bristle / self.bristle_limit(v) };
        arrow.diagonal[5] = z_self;
        arrow.diagonal[1] = -coefficient * (p.sigma1 * z_of_v + p.sigma2) * self.inv_m;
        arrow.column =
            [1.0, 0.0, -self.beta_over_v_b * p.a_b, -self.beta_over_v_c * p.a_c, self.beta_over_v_d * p.a_d, z_of_v];
        let friction_of_lift = if s.lift == 0.0 { 0.0 } else { friction * self.inv_four_x_max };
        arrow.row = [
            -(self.spring_stiffness(s.lift) + friction_of_lift) * self.inv_m,
            0.0,
            p.a_b * self.inv_m,
            p.a_c * self.inv_m,
            -p.a_d * self.inv_m,
            -coefficient * (p.sigma0 + p.sigma1 * z_self) * self.inv_m,
        ];
        arrow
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
        let v = s.velocity;
        let z_rate = self.bristle_rate(v, s.bristle);
        let force = self.net_force(s, self.friction_force(s.lift, v, s.bristle, z_rate));
        let held = self.held_by_stop(s, force);
        let lift_rate = if held { 0.0 } else { v };
        let [p_b_rate, p_c_rate, p_d_rate] = self.pressure_rates(s, lift_rate, x_v);
        let p_min = self.params.p_min;
        let floor = |pressure: f64, rate: f64| if pressure <= p_min && rate < 0.0 { 0.0 } else { rate };
        PlantState {
            lift: lift_rate,
            velocity: if held { 0.0 } else { force * self.inv_m },
            p_b: floor(s.p_b, p_b_rate),
            p_c: floor(s.p_c, p_c_rate),
            p_d: floor(s.p_d, p_d_rate),
            bristle: if held { 0.0 } else { z_rate },
        }
    }
}

/// The plant's right-hand side f(state, x_v, params), eqs. (1)-(11),
/// (14)-(17), (22); see [`Model::rhs`].
#[inline]
pub fn plant_rhs(s: &PlantState, x_v: f64, model: &Model) -> PlantState {
    model.rhs(s, x_v)
}

mod substep;
pub(crate) use substep::{project_onto_stops, HeldSubsteps, PlantOverSubstep, MAX_PIECE_BOUNDS};
