//! State estimation between the sensors and the controllers: what BIF, noBIF
//! and BIF+ILC take for P_B, P_C, P_D and the lift, and what PID takes for
//! the lift (the velocity is the extended state observer's, eq. 23).
//!
//! Three kinds (docs/controllers.md, "Sensor noise and the estimator"):
//! - `measured`: the readings as they are (the paper's controller, and the
//!   `-v0`/`-v1` environments).
//! - `lowpass`: a first-order low-pass of every channel at one cutoff.
//! - `model`: chambers B and D from the nominal model. Eq. (39) needs
//!   dP_B/dt and dP_D/dt, which eq. (22) evaluates through the stiff port laws
//!   (eqs. 5, 7; up to 1e6 1/s): read at a *measured* pressure, 5 kPa of noise
//!   becomes a false rate of several GPa/s. The estimator instead integrates
//!   eqs. (2), (4), (5), (7)-(9) for P_B and P_D, driven by the measured P_C
//!   and the observer's velocity, by backward Euler (stable at any port
//!   stiffness), with an output-error correction L (P_measured - P^). Lift,
//!   P_C and spool pass as measured: they enter the laws only through gains
//!   of order one (eqs. 26, 41-46), where their noise stays small.
//!
//! Correction design (pole placement): the estimate's error obeys
//! e' = (J - L) e, where J = d(dP/dt)/dP of the port law is -1e4 to -1e6 1/s.
//! The model alone already makes the error decay faster than any loop of the
//! controller, so L only pulls a biased model (a port area or leakage that
//! differs from the nominal one) towards the readings, and lets a share
//! L / (|J| + L) of their noise through. L = 1000 1/s keeps that share below
//! 10 % wherever |J| > 1e4 1/s.

use serde::{Deserialize, Serialize};

use crate::error::{closed_range, Error, Result};
use crate::physics::plant::Model;
use crate::physics::sensors::Readings;

/// Newton iterations of the backward-Euler step (the port law is C1 and
/// monotone, so the residual falls below rounding within three).
const NEWTON_ITERATIONS: usize = 3;

/// Which estimator the controllers read through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum EstimatorKind {
    /// The sensor readings unchanged.
    #[default]
    #[serde(rename = "measured")]
    Measured,
    /// A first-order low-pass per channel at [`EstimatorConfig::cutoff_hz`].
    #[serde(rename = "lowpass")]
    Lowpass,
    /// P_B and P_D from the nominal chamber model, corrected by the readings.
    #[serde(rename = "model")]
    Model,
}

impl EstimatorKind {
    pub const ALL: [EstimatorKind; 3] = [Self::Measured, Self::Lowpass, Self::Model];

    pub fn name(self) -> &'static str {
        match self {
            Self::Measured => "measured",
            Self::Lowpass => "lowpass",
            Self::Model => "model",
        }
    }
}

impl std::str::FromStr for EstimatorKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|k| k.name() == s).ok_or_else(|| Error::InvalidChoice {
            name: "estimator",
            value: s.to_string(),
            allowed: "one of \"measured\", \"lowpass\", \"model\"",
        })
    }
}

/// Settings of the estimator (assumed: the paper reads its sensors directly).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    pub kind: EstimatorKind,
    /// `lowpass`: cutoff of every channel's filter f_c \[Hz\], default 2000,
    /// in (0, 25 000] (at most the Nyquist frequency of the 50 kHz loop).
    pub cutoff_hz: f64,
    /// `model`: output-error correction L of P_B^ and P_D^ \[1/s\], default
    /// 1000, in [0, 1e6] (module docs: pole placement).
    pub pressure_correction: f64,
}

/// Largest low-pass cutoff \[Hz\]: the Nyquist frequency of the 50 kHz loop.
pub const MAX_CUTOFF_HZ: f64 = 25_000.0;
/// Largest pressure correction L \[1/s\]: the fastest port mode.
pub const MAX_PRESSURE_CORRECTION: f64 = 1e6;

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self { kind: EstimatorKind::Measured, cutoff_hz: 2000.0, pressure_correction: 1000.0 }
    }
}

impl EstimatorConfig {
    /// The defaults of `kind`.
    pub fn of(kind: EstimatorKind) -> Self {
        Self { kind, ..Self::default() }
    }

    pub fn validate(&self) -> Result<()> {
        if !(self.cutoff_hz > 0.0 && self.cutoff_hz <= MAX_CUTOFF_HZ) {
            return Err(Error::InvalidInput {
                name: "estimator.cutoff_hz",
                value: self.cutoff_hz,
                allowed: format!("in (0, {MAX_CUTOFF_HZ}] Hz").into(),
            });
        }
        if !(0.0..=MAX_PRESSURE_CORRECTION).contains(&self.pressure_correction) {
            return Err(Error::InvalidInput {
                name: "estimator.pressure_correction",
                value: self.pressure_correction,
                allowed: closed_range(0.0, MAX_PRESSURE_CORRECTION, "1/s"),
            });
        }
        Ok(())
    }
}

/// The estimator and its state.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Estimator {
    config: EstimatorConfig,
    /// `lowpass`: the filter's weight per tick, 1 - exp(-2 pi f_c dt).
    weight: f64,
    /// The last estimate (`lowpass`: every channel; `model`: P_B^, P_D^).
    pub(crate) estimate: Option<Readings>,
}

impl Estimator {
    /// The validated configuration.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// The estimator for a loop of period `dt` \[s\].
    pub fn new(config: EstimatorConfig, dt: f64) -> Result<Self> {
        config.validate()?;
        let weight = 1.0 - (-2.0 * std::f64::consts::PI * config.cutoff_hz * dt).exp();
        Ok(Self { config, weight, estimate: None })
    }

    /// Forgets the state: the next readings start the estimate afresh.
    pub fn reset(&mut self) {
        self.estimate = None;
    }

    /// The estimate for this tick from the readings `r`, the observer's
    /// velocity `velocity` \[m/s\] (of the last tick) and the nominal model.
    #[inline]
    pub fn update(&mut self, r: &Readings, velocity: f64, model: &Model, dt: f64) -> Readings {
        match self.config.kind {
            EstimatorKind::Measured => *r,
            EstimatorKind::Lowpass => {
                let a = self.weight;
                let next = match self.estimate {
                    None => *r,
                    Some(y) => Readings {
                        lift: y.lift + a * (r.lift - y.lift),
                        p_b: y.p_b + a * (r.p_b - y.p_b),
                        p_c: y.p_c + a * (r.p_c - y.p_c),
                        p_d: y.p_d + a * (r.p_d - y.p_d),
                        spool: y.spool + a * (r.spool - y.spool),
                    },
                };
                self.estimate = Some(next);
                next
            }
            EstimatorKind::Model => {
                let p = model.params();
                let l = self.config.pressure_correction;
                // The valve starts at rest, so do B and D (at P_l).
                let last = self.estimate.unwrap_or(Readings { p_b: p.p_l, p_d: p.p_l, ..*r });
                let p_b = backward_euler(last.p_b, r.p_b, l, dt, p.p_min, |x| model.chamber_b_rate(x, r.p_c, velocity));
                let p_d = backward_euler(last.p_d, r.p_d, l, dt, p.p_min, |x| model.chamber_d_rate(x, r.p_c, velocity));
                let next = Readings { p_b, p_d, ..*r };
                self.estimate = Some(next);
                next
            }
        }
    }

    /// The lift estimate alone (for PID, which reads nothing else).
    #[inline]
    pub fn lift(&mut self, lift: f64) -> f64 {
        match self.config.kind {
            EstimatorKind::Measured | EstimatorKind::Model => lift,
            EstimatorKind::Lowpass => {
                let next = match self.estimate {
                    None => lift,
                    Some(y) => y.lift + self.weight * (lift - y.lift),
                };
                self.estimate = Some(Readings { lift: next, ..Readings::default() });
                next
            }
        }
    }
}

/// One backward-Euler step of x' = f(x) + L (y - x) from `x0` over `dt`:
/// x = x0 + dt (f(x) + L (y - x)), solved by Newton's method from x0 with
/// `rate` returning (f(x), f'(x)); floored at the cavitation pressure.
#[inline]
fn backward_euler(x0: f64, y: f64, l: f64, dt: f64, floor: f64, rate: impl Fn(f64) -> (f64, f64)) -> f64 {
    let mut x = x0;
    for _ in 0..NEWTON_ITERATIONS {
        let (f, slope) = rate(x);
        let residual = x - x0 - dt * (f + l * (y - x));
        x -= residual / (1.0 - dt * (slope - l));
    }
    x.max(floor)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::params::Params;
    use crate::physics::plant::PlantState;
    use crate::physics::rng::Rng;

    #[test]
    fn names_parse_and_bad_settings_are_named() {
        for kind in EstimatorKind::ALL {
            assert_eq!(kind.name().parse::<EstimatorKind>().unwrap(), kind);
        }
        assert!(matches!("kalman".parse::<EstimatorKind>(), Err(Error::InvalidChoice { name: "estimator", .. })));
        for (bad, name) in [
            (EstimatorConfig { cutoff_hz: 0.0, ..Default::default() }, "estimator.cutoff_hz"),
            (EstimatorConfig { cutoff_hz: f64::INFINITY, ..Default::default() }, "estimator.cutoff_hz"),
            (EstimatorConfig { pressure_correction: -1.0, ..Default::default() }, "estimator.pressure_correction"),
            (EstimatorConfig { pressure_correction: f64::NAN, ..Default::default() }, "estimator.pressure_correction"),
        ] {
            let error = Estimator::new(bad, 2e-5).unwrap_err();
            assert!(matches!(error, Error::InvalidInput { name: n, .. } if n == name), "{error}");
        }
    }

    #[test]
    fn measured_is_the_identity_and_lowpass_smooths() {
        let p = Params::default();
        let model = Model::new(p).unwrap();
        let r = Readings { lift: 1e-3, p_b: 2e5, p_c: 3e6, p_d: 2e5, spool: 1.0 };
        let mut measured = Estimator::new(EstimatorConfig::default(), 2e-5).unwrap();
        assert_eq!(measured.update(&r, 0.5, &model, 2e-5), r);
        let mut lowpass = Estimator::new(EstimatorConfig::of(EstimatorKind::Lowpass), 2e-5).unwrap();
        assert_eq!(lowpass.update(&r, 0.0, &model, 2e-5), r, "starts at the first readings");
        let step = Readings { lift: 2e-3, ..r };
        let once = lowpass.update(&step, 0.0, &model, 2e-5);
        let a = 1.0 - (-2.0 * std::f64::consts::PI * 2000.0 * 2e-5f64).exp();
        assert!((once.lift - (1e-3 + a * 1e-3)).abs() < 1e-15, "{}", once.lift);
        assert_eq!(once.p_c, r.p_c);
    }

    /// Chamber B of a valve opening at 2 m/s with P_C = 8 MPa, read through
    /// 5 kPa of noise: the model estimate follows the true pressure within
    /// a few hundred Pa and its rate is that of the true chamber, where the
    /// raw reading's rate is off by GPa/s.
    #[test]
    fn the_model_estimate_filters_noise_that_the_port_law_would_amplify() {
        let p = Params::default();
        let model = Model::new(p).unwrap();
        let dt = p.control_period();
        let (velocity, p_c) = (2.0, 8e6);
        // The true chamber at its quasi-steady state (integrated finely).
        let mut p_b = p.p_l;
        for _ in 0..200_000 {
            p_b += 1e-8 * model.chamber_b_rate(p_b, p_c, velocity).0;
        }
        let mut estimator = Estimator::new(EstimatorConfig::of(EstimatorKind::Model), dt).unwrap();
        let mut rng = Rng::new(3);
        let (mut worst_estimate, mut worst_raw_rate): (f64, f64) = (0.0, 0.0);
        for k in 0..2000 {
            let r = Readings { lift: 0.005, p_b: p_b + 5e3 * rng.normal(), p_c, p_d: p.p_l, spool: 3.0 };
            let estimate = estimator.update(&r, velocity, &model, dt);
            if k > 100 {
                worst_estimate = worst_estimate.max((estimate.p_b - p_b).abs());
                worst_raw_rate = worst_raw_rate.max(model.chamber_b_rate(r.p_b, p_c, velocity).0.abs());
            }
        }
        assert!(worst_estimate < 2e3, "estimate off by {worst_estimate} Pa");
        assert!(worst_raw_rate > 1e9, "raw rate {worst_raw_rate} Pa/s");
        let state = PlantState { p_b, p_c, ..PlantState::at_rest(&p) };
        assert!(
            (model.pressure_rates(&state, velocity, 0.0)[0] - model.chamber_b_rate(p_b, p_c, velocity).0).abs() < 1.0
        );
    }
}
