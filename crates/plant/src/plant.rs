//! FVVHA plant dynamics: eqs. (1)-(11), (14)-(17) and (22) of the paper.
//!
//! State (eq. 21): lift y, velocity v, pressures P_B, P_C, P_D and the LuGre
//! bristle deflection z. The right-hand side [`plant_rhs`] is a pure,
//! allocation-free function of the state, the real valve opening x_v and the
//! parameters. Where the printed equations cannot be used literally the
//! choices of PHYSICS-NOTES.md are taken and named next to the code.

use crate::ode::OdeSystem;
use crate::params::Params;
use crate::valve::dead_band;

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
        Self {
            lift: 0.0,
            velocity: 0.0,
            p_b: p.p_l,
            p_c: p.p_l,
            p_d: p.p_l,
            bristle: 0.0,
        }
    }

    pub fn to_array(&self) -> [f64; STATE_DIM] {
        [self.lift, self.velocity, self.p_b, self.p_c, self.p_d, self.bristle]
    }

    pub fn from_array(x: &[f64; STATE_DIM]) -> Self {
        Self {
            lift: x[0],
            velocity: x[1],
            p_b: x[2],
            p_c: x[3],
            p_d: x[4],
            bristle: x[5],
        }
    }

    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// Signed orifice velocity term sgn(dP) sqrt(2/rho |dP|) of eqs. (5)-(7) \[m/s\].
///
/// Below |dP| = dP_lam the square root (infinite slope at 0) is replaced by the
/// cubic sqrt(2/rho dP_lam) (5 s - s^3)/4 with s = dP/dP_lam, which matches the
/// turbulent law's value and slope at |dP| = dP_lam (C1, as PHYSICS-NOTES asks;
/// a straight line through 0 could match the value but not the slope).
#[inline]
pub fn orifice(dp: f64, p: &Params) -> f64 {
    let abs_dp = dp.abs();
    if abs_dp >= p.laminar_dp {
        (2.0 / p.rho * abs_dp).sqrt().copysign(dp)
    } else {
        let s = dp / p.laminar_dp;
        (2.0 / p.rho * p.laminar_dp).sqrt() * 0.25 * s * (5.0 - s * s)
    }
}

/// Flow into chamber C through the proportional valve, eq. (6) \[m^3/s\].
///
/// x_v >= 0 connects C to the supply P_h, x_v < 0 to the drain P_l (s(x_v),
/// eq. 11). The signed root lets oil flow backwards when the pressure drop
/// reverses, which eq. (6) as printed leaves undefined.
#[inline]
pub fn valve_flow(x_v: f64, p_c: f64, p: &Params) -> f64 {
    let drop = if x_v >= 0.0 { p.p_h - p_c } else { p_c - p.p_l };
    p.c_dc * p.omega * x_v * orifice(drop, p)
}

/// Spring force, eq. (17) \[N\]: beta_1 (y + x_0)^2 + beta_2 (y + x_0) + beta_3.
#[inline]
pub fn spring_force(lift: f64, p: &Params) -> f64 {
    let compression = lift + p.spring_precompression;
    (p.spring_beta1 * compression + p.spring_beta2) * compression + p.spring_beta3
}

/// d F_s / d y \[N/m\].
#[inline]
pub fn spring_stiffness(lift: f64, p: &Params) -> f64 {
    2.0 * p.spring_beta1 * (lift + p.spring_precompression) + p.spring_beta2
}

/// LuGre steady-state function g(v) = alpha_0 + alpha_1 exp(-(v/v_s)^2) of eq. (22) \[m\].
#[inline]
pub fn bristle_limit(velocity: f64, p: &Params) -> f64 {
    let r = velocity / p.stribeck_velocity;
    p.alpha0 + p.alpha1 * (-r * r).exp()
}

/// Bristle rate dz/dt = v - |v| z / g(v), eq. (22) \[m/s\].
#[inline]
pub fn bristle_rate(velocity: f64, bristle: f64, p: &Params) -> f64 {
    velocity - velocity.abs() / bristle_limit(velocity, p) * bristle
}

/// Improved LuGre friction, eqs. (14)-(16) \[N\], given dz/dt:
/// F_f = mu_d(v) delta(y) (sigma_0 z + sigma_1 dz/dt + sigma_2 v), with the
/// direction coefficient mu_d (eq. 15) and the seal deformation coefficient
/// delta = exp(y / (4 x_max)) (eq. 16).
#[inline]
pub fn friction_force(lift: f64, velocity: f64, bristle: f64, bristle_rate: f64, p: &Params) -> f64 {
    let mu = if velocity >= 0.0 { p.mu_d_pos } else { p.mu_d_neg };
    let delta = (lift / (4.0 * p.x_max)).exp();
    mu * delta * (p.sigma0 * bristle + p.sigma1 * bristle_rate + p.sigma2 * velocity)
}

/// Net force on the moving parts without the seat reaction, eq. (1) without d \[N\]:
/// P_B A_B + P_C A_C - P_D A_D + m g - F_f - F_s.
#[inline]
pub fn net_force(s: &PlantState, friction: f64, p: &Params) -> f64 {
    s.p_b * p.a_b + s.p_c * p.a_c - s.p_d * p.a_d + p.m * p.gravity - friction - spring_force(s.lift, p)
}

/// The seat (lift 0) and the stroke end hold the valve while the net force
/// pushes it into them; otherwise it moves freely.
#[inline]
pub fn held_by_stop(s: &PlantState, force: f64, p: &Params) -> bool {
    (s.lift <= 0.0 && s.velocity <= 0.0 && force <= 0.0)
        || (s.lift >= p.stroke_end && s.velocity >= 0.0 && force >= 0.0)
}

/// Right-hand side of the plant, eqs. (1)-(11), (14)-(17), (22):
/// returns d/dt of every state variable for the real valve opening `x_v`
/// (normalized, after the dead band of eq. 13).
///
/// Not in the printed equations: the seat and stroke-end stops (no motion
/// into them, see [`held_by_stop`]) and the cavitation floor (a pressure at
/// P_min cannot fall further).
#[inline]
pub fn plant_rhs(s: &PlantState, x_v: f64, p: &Params) -> PlantState {
    let v = s.velocity;
    let z_rate = bristle_rate(v, s.bristle, p);
    let friction = friction_force(s.lift, v, s.bristle, z_rate, p);
    let force = net_force(s, friction, p);
    let held = held_by_stop(s, force, p);
    let (lift_rate, acceleration) = if held { (0.0, 0.0) } else { (v, force / p.m) };

    // Eqs. (5), (7)-(9): ports of B and D to P_l, leakage from C.
    let q_b = p.c_db * p.a_vb * orifice(p.p_l - s.p_b, p);
    let q_d = p.c_dd * p.a_vd * orifice(p.p_l - s.p_d, p);
    let q_cb = p.c_lb * (s.p_c - s.p_b);
    let q_cd = p.c_ld * (s.p_c - s.p_d);
    let q_c = valve_flow(x_v, s.p_c, p);

    // Eqs. (2)-(4), volumes constant (paper, after eq. 4).
    let floor = |pressure: f64, rate: f64| if pressure <= p.p_min && rate < 0.0 { 0.0 } else { rate };
    let p_b_rate = p.beta_e / p.v_b * (q_b + q_cb - p.a_b * lift_rate);
    let p_c_rate = p.beta_e / p.v_c * (q_c - q_cb - q_cd - p.a_c * lift_rate);
    let p_d_rate = p.beta_e / p.v_d * (q_d + q_cd + p.a_d * lift_rate);

    PlantState {
        lift: lift_rate,
        velocity: acceleration,
        p_b: floor(s.p_b, p_b_rate),
        p_c: floor(s.p_c, p_c_rate),
        p_d: floor(s.p_d, p_d_rate),
        bristle: if held { 0.0 } else { z_rate },
    }
}

/// The plant over one integration substep, with the spool position given at
/// the substep's start, middle and end (exact samples of the linear spool
/// dynamics), interpolated quadratically in between, then passed through the
/// dead band (eq. 13) to give the real opening.
pub(crate) struct PlantOverSubstep<'a> {
    pub params: &'a Params,
    pub t0: f64,
    pub h: f64,
    /// Spool position at t0, t0 + h/2 and t0 + h.
    pub spool: [f64; 3],
}

impl PlantOverSubstep<'_> {
    #[inline]
    fn opening_at(&self, t: f64) -> f64 {
        let [a, m, b] = self.spool;
        let s = (t - self.t0) / self.h;
        // Lagrange interpolation through s = 0, 1/2, 1.
        let spool = a * (2.0 * s - 1.0) * (s - 1.0) + m * 4.0 * s * (1.0 - s) + b * s * (2.0 * s - 1.0);
        dead_band(spool, self.params)
    }
}

impl OdeSystem<STATE_DIM> for PlantOverSubstep<'_> {
    #[inline]
    fn derivative(&self, t: f64, x: &[f64; STATE_DIM]) -> [f64; STATE_DIM] {
        plant_rhs(&PlantState::from_array(x), self.opening_at(t), self.params).to_array()
    }
}

/// Puts a state that stepped through a stop or below the cavitation floor back
/// on it. Returns the landing velocity \[m/s, positive\] if the valve reached
/// the seat during the step, linearly interpolated at lift 0.
#[inline]
pub(crate) fn project_onto_stops(before: &PlantState, after: &mut PlantState, p: &Params) -> Option<f64> {
    let mut landing = None;
    if after.lift < 0.0 {
        if before.lift > 0.0 {
            let frac = before.lift / (before.lift - after.lift);
            let v = before.velocity + frac * (after.velocity - before.velocity);
            landing = Some((-v).max(0.0));
        }
        after.lift = 0.0;
        after.velocity = after.velocity.max(0.0);
    } else if after.lift > p.stroke_end {
        after.lift = p.stroke_end;
        after.velocity = after.velocity.min(0.0);
    }
    after.p_b = after.p_b.max(p.p_min);
    after.p_c = after.p_c.max(p.p_min);
    after.p_d = after.p_d.max(p.p_min);
    landing
}
