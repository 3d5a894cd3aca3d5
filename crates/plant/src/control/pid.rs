//! The paper's PID comparison controller (section 5): K_P = 500, K_I = 0.5,
//! K_D = 0.1 on the lift error against the untuned reference x_1d, with the
//! same dead-zone inverse, conditional-integration anti-windup and output
//! saturation as the backstepping controller.

use serde::{Deserialize, Serialize};

use super::controller::Controller;
use super::estimator::{Estimator, EstimatorConfig};
use crate::physics::params::Params;
use crate::physics::sensors::Readings;
use crate::physics::valve::{dead_zone_inverse, opening_range};
use crate::reference::LiftSchedule;

/// PID gains. Units: the error e = x_1d - y in metres, the output is the
/// desired real valve opening in valve units (before the dead-zone
/// inverse), so K_P is in valve units/m, K_I in valve units/(m s), K_D in
/// valve units s/m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    /// K_P \[valve units/m\], paper: 500.
    pub kp: f64,
    /// K_I \[valve units/(m s)\], paper: 0.5.
    pub ki: f64,
    /// K_D \[valve units s/m\], paper: 0.1.
    pub kd: f64,
    /// Time constant of the first-order filter on the derivative \[s\];
    /// assumed 0.2 ms (10 samples), the paper gives none.
    pub derivative_filter: f64,
}

impl Default for PidGains {
    fn default() -> Self {
        Self { kp: 500.0, ki: 0.5, kd: 0.1, derivative_filter: 2e-4 }
    }
}

impl PidGains {
    pub fn validate(&self) -> crate::error::Result<()> {
        for (name, value) in [
            ("pid.kp", self.kp),
            ("pid.ki", self.ki),
            ("pid.kd", self.kd),
            ("pid.derivative_filter", self.derivative_filter),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(crate::error::Error::InvalidInput { name, value, allowed: "finite and >= 0".into() });
            }
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pid {
    pub gains: PidGains,
    pub(crate) nominal: Params,
    dt: f64,
    pub(crate) integral: f64,
    pub(crate) derivative: f64,
    pub(crate) previous_error: Option<f64>,
    /// PID reads the estimator's lift, as the backstepping controllers do.
    pub(crate) estimator: Estimator,
}

impl Pid {
    pub fn new(gains: PidGains, nominal: Params, estimator: EstimatorConfig) -> crate::error::Result<Self> {
        nominal.validate()?;
        gains.validate()?;
        let dt = nominal.control_period();
        Ok(Self {
            gains,
            dt,
            nominal,
            integral: 0.0,
            derivative: 0.0,
            previous_error: None,
            estimator: Estimator::new(estimator, dt)?,
        })
    }
}

impl Controller for Pid {
    fn reset(&mut self) {
        self.integral = 0.0;
        self.derivative = 0.0;
        self.previous_error = None;
        self.estimator.reset();
    }

    fn command(&mut self, t: f64, r: &Readings, schedule: &LiftSchedule) -> f64 {
        let g = self.gains;
        let error = schedule.sample(t).lift - self.estimator.lift(r.lift);
        if let Some(previous) = self.previous_error {
            let raw = (error - previous) / self.dt;
            self.derivative += self.dt / (g.derivative_filter + self.dt) * (raw - self.derivative);
        }
        self.previous_error = Some(error);
        let (lo, hi) = opening_range(&self.nominal);
        let unsaturated = g.kp * error + g.ki * self.integral + g.kd * self.derivative;
        let x_v = unsaturated.clamp(lo, hi);
        // Integrate only while the output is not pushed further into saturation.
        if x_v == unsaturated || (unsaturated > hi) != (error > 0.0) {
            self.integral += error * self.dt;
        }
        dead_zone_inverse(x_v, &self.nominal).clamp(-self.nominal.spool_limit, self.nominal.spool_limit)
    }
}
