//! Sensors: lift, P_B, P_C, P_D and spool position, each with optional
//! Gaussian noise and quantization from one seeded random stream. Controllers
//! read only [`Readings`], never the plant's true state.
//!
//! Two sets ship: `ideal` (no noise, no quantization) and `default`
//! ([`SensorConfig::realistic`], the sensors of the `-v2` environments);
//! any other set is a TOML file with the fields of [`SensorConfig`].

use serde::{Deserialize, Serialize};

use std::path::Path;

use crate::error::{Error, Result};
use crate::physics::plant::PlantState;
use crate::physics::rng::Rng;

/// Noise and resolution of one sensor channel (both 0 = ideal).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Channel {
    /// Standard deviation of additive Gaussian noise, in the channel's unit.
    pub noise_std: f64,
    /// Quantization step (the reading is rounded to a multiple), 0 = none.
    pub quantum: f64,
}

/// All sensor channels. Defaults: ideal sensors.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Engine-valve lift \[m\].
    pub lift: Channel,
    /// Chamber pressures \[Pa\].
    pub p_b: Channel,
    pub p_c: Channel,
    pub p_d: Channel,
    /// Proportional-valve spool position \[valve units\] ("Valve Dis" in the paper).
    pub spool: Channel,
}

/// Full-scale ranges of the realistic sensors, read through a 16-bit ADC:
/// 2^16 steps over each range give the quantization steps.
const ADC_STEPS: f64 = 65_536.0;
/// Lift sensor range \[m\] (assumed: an eddy-current or LVDT sensor for the 12 mm stroke, 0-16 mm).
const LIFT_RANGE: f64 = 16e-3;
/// Pressure transducer range \[Pa\] (assumed: 0-25 MPa, above the 20 MPa supply P_h).
const PRESSURE_RANGE: f64 = 25e6;
/// Spool position range \[valve units\]: the stops at +-10 (paper section 3).
const SPOOL_RANGE: f64 = 20.0;

impl SensorConfig {
    /// Ideal sensors: no noise, no quantization.
    pub fn ideal() -> Self {
        Self::default()
    }

    /// The sensors of a test bench, the default of the `-v2` environments.
    /// Noise (standard deviations; assumed, typical of the sensor classes, the
    /// paper gives none): lift 5 um (0.03 % of a 16 mm eddy-current or LVDT
    /// range), pressures 5 kPa (0.02 % of a 25 MPa transducer), spool 0.01
    /// valve units (0.05 % of its travel). Quantization: a 16-bit ADC over each
    /// range (0.24 um, 381 Pa, 3.1e-4 valve units).
    pub fn realistic() -> Self {
        let pressure = Channel { noise_std: 5e3, quantum: PRESSURE_RANGE / ADC_STEPS };
        Self {
            lift: Channel { noise_std: 5e-6, quantum: LIFT_RANGE / ADC_STEPS },
            p_b: pressure,
            p_c: pressure,
            p_d: pressure,
            spool: Channel { noise_std: 0.01, quantum: SPOOL_RANGE / ADC_STEPS },
        }
    }

    /// `ideal`, `default` (see [`Self::realistic`]) or a sensor file (TOML).
    pub fn resolve(spec: &str) -> Result<Self> {
        match spec {
            "ideal" => Ok(Self::ideal()),
            "default" => Ok(Self::realistic()),
            _ if Path::new(spec).is_file() => Self::load(spec),
            _ => Err(Error::InvalidChoice {
                name: "sensor_noise",
                value: spec.to_string(),
                allowed: "\"ideal\", \"default\" or a sensor file (TOML)",
            }),
        }
    }

    /// Loads and validates a sensor file: tables `[lift]`, `[p_b]`, `[p_c]`,
    /// `[p_d]`, `[spool]` with `noise_std` and `quantum`; unknown keys are refused.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let file_error = |message: String| Error::ParameterFile { path: path.display().to_string(), message };
        let text = crate::physics::params::read_bounded(path, crate::physics::params::MAX_PARAMETER_FILE_BYTES)
            .map_err(|e| file_error(e.to_string()))?;
        let config: Self = toml::from_str(&text).map_err(|e| file_error(e.to_string()))?;
        config.validate()?;
        Ok(config)
    }

    /// The noise of the pressure channels (P_B, P_C, P_D) and of the lift set
    /// to `pressure` \[Pa\] and `lift` \[m\], the rest as they are (for noise sweeps).
    pub fn with_noise(self, pressure: f64, lift: f64) -> Self {
        let mut out = self;
        out.p_b.noise_std = pressure;
        out.p_c.noise_std = pressure;
        out.p_d.noise_std = pressure;
        out.lift.noise_std = lift;
        out
    }

    pub fn validate(&self) -> Result<()> {
        let channels = [
            ("sensor_noise.lift", self.lift),
            ("sensor_noise.p_b", self.p_b),
            ("sensor_noise.p_c", self.p_c),
            ("sensor_noise.p_d", self.p_d),
            ("sensor_noise.spool", self.spool),
        ];
        for (name, channel) in channels {
            for value in [channel.noise_std, channel.quantum] {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(Error::InvalidInput {
                        name,
                        value,
                        allowed: "noise_std and quantum finite and >= 0".into(),
                    });
                }
            }
        }
        Ok(())
    }
}

/// What the controllers see each tick.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Readings {
    pub lift: f64,
    pub p_b: f64,
    pub p_c: f64,
    pub p_d: f64,
    pub spool: f64,
}

/// The sensor set with its random stream.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sensors {
    pub config: SensorConfig,
    rng: Rng,
}

impl Sensors {
    pub fn new(config: SensorConfig, seed: u64) -> Result<Self> {
        config.validate()?;
        Ok(Self { config, rng: Rng::new(seed) })
    }

    /// Reseeds the noise stream (for episode resets).
    pub fn reseed(&mut self, seed: u64) {
        self.rng = Rng::new(seed);
    }

    #[inline]
    fn read(&mut self, channel: Channel, value: f64) -> f64 {
        let noisy = if channel.noise_std > 0.0 { value + channel.noise_std * self.rng.normal() } else { value };
        if channel.quantum > 0.0 {
            (noisy / channel.quantum).round() * channel.quantum
        } else {
            noisy
        }
    }

    /// Samples every channel from the true plant and spool state.
    #[inline]
    pub fn sample(&mut self, plant: &PlantState, spool: f64) -> Readings {
        let c = self.config;
        Readings {
            lift: self.read(c.lift, plant.lift),
            p_b: self.read(c.p_b, plant.p_b),
            p_c: self.read(c.p_c, plant.p_c),
            p_d: self.read(c.p_d, plant.p_d),
            spool: self.read(c.spool, spool),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::params::Params;

    #[test]
    fn ideal_noisy_and_quantized_channels() {
        let p = Params::default();
        let mut state = PlantState::at_rest(&p);
        state.lift = 0.012345;
        let mut ideal = Sensors::new(SensorConfig::default(), 1).unwrap();
        assert_eq!(ideal.sample(&state, 3.0).lift, 0.012345);

        let mut config = SensorConfig::default();
        config.lift.quantum = 1e-3;
        let mut quantized = Sensors::new(config, 1).unwrap();
        assert!((quantized.sample(&state, 3.0).lift - 0.012).abs() < 1e-15);

        config.lift = Channel { noise_std: 1e-5, quantum: 0.0 };
        let mut a = Sensors::new(config, 9).unwrap();
        let mut b = Sensors::new(config, 9).unwrap();
        let xs: Vec<f64> = (0..1000).map(|_| a.sample(&state, 0.0).lift).collect();
        let ys: Vec<f64> = (0..1000).map(|_| b.sample(&state, 0.0).lift).collect();
        assert_eq!(xs, ys, "same seed, same noise");
        let std = (xs.iter().map(|x| (x - state.lift).powi(2)).sum::<f64>() / 1000.0).sqrt();
        assert!((std - 1e-5).abs() < 1.5e-6, "std {std}");

        config.p_c.noise_std = -1.0;
        assert!(Sensors::new(config, 0).is_err());
    }
}
