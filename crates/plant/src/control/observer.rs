//! Extended state observer, eq. (23), as implemented here.
//!
//! Lift channel (eq. 23, lines 1-3): x1^ and x2^ follow the model of eq. (22)
//! driven by the measured pressures, corrected by the lift error
//! e_1 = y - x1^ with sigma_1/eps = 2 w_o and sigma_2/eps^2 = w_o^2 (a
//! critically damped error pole pair at the observer bandwidth w_o; eps = 1/w_o).
//! The bristle x6^ runs open loop on x2^ (sigma_6 = 0), integrated exactly for
//! frozen velocity because its rate |v|/g(v) reaches 1e5 1/s.
//!
//! Matched disturbance x7^ = d_4^ (eq. 22, the uncertainty of dP_C/dt). As
//! printed, eq. (23) integrates the lift error into x7^ but no observer state
//! depends on x7^, so it could not converge to d_4. d_4 enters dP_C/dt, and P_C
//! is measured, so x7^ is estimated from the pressure channel instead:
//! P_C^' = model + x7^ + 2 w_p (P_C - P_C^), x7^' = w_p^2 (P_C - P_C^).
//! x7 integrates the output-error injection only (docs/physics.md).

use serde::{Deserialize, Serialize};

use crate::physics::params::Params;
use crate::physics::plant::{Model, PlantState};
use crate::physics::sensors::Readings;

/// Observer bandwidths (assumed: the paper gives no sigma_i or eps).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverGains {
    /// Lift-channel bandwidth w_o \[rad/s\], default 3000: above the
    /// hydraulic mode (~900 rad/s), well below the 50 kHz sampling.
    pub lift_bandwidth: f64,
    /// Pressure-channel bandwidth w_p \[rad/s\], default 1000.
    pub pressure_bandwidth: f64,
}

impl Default for ObserverGains {
    fn default() -> Self {
        Self { lift_bandwidth: 3000.0, pressure_bandwidth: 1000.0 }
    }
}

/// Observer state.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Observer {
    pub gains: ObserverGains,
    /// x1^ \[m\], x2^ \[m/s\], x6^ \[m\].
    pub lift: f64,
    pub velocity: f64,
    pub bristle: f64,
    /// Model acceleration at the last update \[m/s^2\] (0 while seated).
    pub acceleration: f64,
    /// P_C^ \[Pa\] and x7^ = d_4^ \[Pa/s\].
    pub p_c: f64,
    pub matched_disturbance: f64,
}

impl Observer {
    pub fn new(gains: ObserverGains, nominal: &Params) -> Self {
        Self {
            gains,
            lift: 0.0,
            velocity: 0.0,
            bristle: 0.0,
            acceleration: 0.0,
            p_c: nominal.p_l,
            matched_disturbance: 0.0,
        }
    }

    /// One explicit step of length `dt` from the readings and the measured
    /// real valve opening.
    #[inline]
    pub fn update(&mut self, r: &Readings, opening: f64, model: &Model, dt: f64) {
        let wo = self.gains.lift_bandwidth;
        let wp = self.gains.pressure_bandwidth;
        // The measured state, with the observer's velocity and bristle.
        let estimate = PlantState {
            lift: r.lift,
            velocity: self.velocity,
            p_b: r.p_b,
            p_c: r.p_c,
            p_d: r.p_d,
            bristle: self.bristle,
        };
        let z_rate = model.bristle_rate(self.velocity, self.bristle);
        let force = model.net_force(&estimate, model.friction_force(r.lift, self.velocity, self.bristle, z_rate));
        self.acceleration = model.acceleration(&PlantState { lift: self.lift, ..estimate }, force);
        let [_, p_c_model, _] = model.pressure_rates(&estimate, self.velocity, opening);

        let e1 = r.lift - self.lift;
        let g = model.bristle_limit(self.velocity);
        let bristle_target = g.copysign(self.velocity);
        self.bristle =
            bristle_target + (self.bristle - bristle_target) * crate::physics::exp::exp(-self.velocity.abs() / g * dt);
        self.lift += dt * (self.velocity + 2.0 * wo * e1);
        self.velocity += dt * (self.acceleration + wo * wo * e1);

        let e4 = r.p_c - self.p_c;
        self.p_c += dt * (p_c_model + self.matched_disturbance + 2.0 * wp * e4);
        self.matched_disturbance += dt * wp * wp * e4;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chamber whose true dP_C/dt has an extra constant d_4 the model lacks:
    /// the observer's x7^ converges to d_4. The valve drains C against d_4, so
    /// P_C settles near 0.75 MPa and the engine valve stays seated.
    #[test]
    fn converges_on_a_constant_matched_disturbance() {
        let p = Params::default();
        let model = Model::new(p).unwrap();
        let mut obs = Observer::new(ObserverGains::default(), &p);
        let dt = p.control_period();
        let d4 = 2.0e8; // Pa/s
        let opening = -0.5;
        let mut p_c: f64 = p.p_l;
        for _ in 0..5000 {
            let r = Readings { lift: 0.0, p_b: p.p_l, p_c, p_d: p.p_l, spool: 0.0 };
            obs.update(&r, opening, &model, dt);
            let state = PlantState { p_c, ..PlantState::at_rest(&p) };
            p_c += dt * (model.pressure_rates(&state, 0.0, opening)[1] + d4);
        }
        assert!((obs.matched_disturbance - d4).abs() < 1e-3 * d4, "x7^ = {}", obs.matched_disturbance);
        assert!(p_c > p.p_l && p_c < 1.0e6, "P_C = {p_c}");
        assert_eq!(obs.velocity, 0.0, "the seated valve does not move in the observer");
    }

    /// A lift signal moving like a sinusoid: x2^ converges to its derivative.
    #[test]
    fn velocity_estimate_tracks_a_moving_valve() {
        let mut p = Params::default();
        // Free motion driven by a known force balance: the spring is in the
        // observer model, so feed the pressure that moves the valve as wanted;
        // friction is made negligible (sigma_0 must stay positive).
        p.sigma0 = 1e-9;
        p.sigma1 = 0.0;
        p.sigma2 = 0.0;
        let model = Model::new(p).unwrap();
        let mut obs = Observer::new(ObserverGains::default(), &p);
        let dt = p.control_period();
        let (amp, w) = (0.005, 300.0);
        let mut worst: f64 = 0.0;
        for k in 0..10_000 {
            let t = k as f64 * dt;
            let lift = 0.006 + amp * (w * t).sin();
            let accel = -amp * w * w * (w * t).sin();
            let state = PlantState { lift, velocity: 0.0, p_b: p.p_l, p_c: 0.0, p_d: p.p_l, bristle: 0.0 };
            // P_C that produces the true acceleration under the model.
            let other = model.net_force(&state, 0.0);
            let p_c = (p.m * accel - other) / p.a_c;
            let r = Readings { lift, p_b: p.p_l, p_c, p_d: p.p_l, spool: 0.0 };
            obs.update(&r, 0.0, &model, dt);
            if k > 2000 {
                worst = worst.max((obs.velocity - amp * w * (w * (t + dt)).cos()).abs());
            }
        }
        assert!(worst < 0.01 * amp * w, "velocity error {worst}");
    }
}
