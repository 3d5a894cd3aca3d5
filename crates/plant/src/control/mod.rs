//! Controllers: one step per 20 us tick from sensor readings and the
//! reference schedule to a valve command u in [-10, 10].

pub mod backstepping;
mod controller;
pub mod estimator;
pub mod gains;
pub mod ilc;
pub mod lifted_ilc;
pub mod observer;
pub mod pid;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::physics::params::Params;
use crate::physics::sensors::Readings;
use crate::reference::LiftSchedule;
pub use backstepping::{Backstepping, BacksteppingConfig, BacksteppingGains};
pub use controller::Controller;
pub use estimator::{Estimator, EstimatorConfig, EstimatorKind};
pub use gains::{ControllerGains, GainSet};
pub use ilc::{BifIlc, Ilc, IlcSettings};
pub use lifted_ilc::{IlcLaw, IlcLawKind, LiftedIlc, LiftedModel};
pub use observer::{Observer, ObserverGains};
pub use pid::{Pid, PidGains};

/// The controllers of the paper by name, BIF with iterative learning control,
/// and `None` (command 0: no baseline).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ControllerKind {
    #[serde(rename = "bif")]
    Bif,
    #[serde(rename = "nobif")]
    NoBif,
    #[serde(rename = "pid")]
    Pid,
    #[serde(rename = "bif+ilc")]
    BifIlc,
    #[serde(rename = "none")]
    None,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 5] = [Self::Bif, Self::NoBif, Self::Pid, Self::BifIlc, Self::None];

    pub fn name(self) -> &'static str {
        match self {
            Self::Bif => "bif",
            Self::NoBif => "nobif",
            Self::Pid => "pid",
            Self::BifIlc => "bif+ilc",
            Self::None => "none",
        }
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|k| k.name() == s).ok_or_else(|| Error::InvalidChoice {
            name: "controller",
            value: s.to_string(),
            allowed: "one of \"bif\", \"nobif\", \"pid\", \"bif+ilc\", \"none\"",
        })
    }
}

/// Any of the controllers, statically dispatched and clonable (snapshots).
/// Held by value (no box) so a tick never touches the heap.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum AnyController {
    Backstepping(Backstepping),
    BifIlc(BifIlc),
    Pid(Pid),
    /// No baseline: always commands 0 (spool centred, inside the dead band).
    None,
}

/// What a controller believes of the plant ([`AnyController::estimate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// x1^ \[m\].
    pub lift: f64,
    /// x2^ \[m/s\].
    pub velocity: f64,
    /// P_B^ and P_D^ \[Pa\].
    pub p_b: f64,
    pub p_d: f64,
}

/// What the analytic controllers add to the paper's laws, alike for all:
/// the estimator they read through and the backstepping seat logic.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerOptions {
    /// Default `measured` (the readings as they are).
    pub estimator: EstimatorConfig,
    /// BIF's and noBIF's seat logic ([`BacksteppingConfig::seat_logic`]), default off.
    pub seat_logic: bool,
    /// BIF+ILC's learning law (default the P-type law); left out when it is
    /// the default, so that earlier configurations serialize as they did.
    #[serde(skip_serializing_if = "IlcLaw::is_default")]
    pub ilc_law: IlcLaw,
}

impl ControllerOptions {
    /// The options of the `-v2` environments: the `model` estimator and the seat logic.
    pub fn v2() -> Self {
        Self { estimator: EstimatorConfig::of(EstimatorKind::Model), seat_logic: true, ..Self::default() }
    }

    /// Whether these are the defaults (the paper's controllers).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The estimator's and the learning law's settings, each in its range,
    /// named in errors (the learning law's even where no BIF+ILC uses it).
    pub fn validate(&self) -> Result<()> {
        self.estimator.validate()?;
        self.ilc_law.validate()
    }

    fn backstepping(self, config: BacksteppingConfig) -> BacksteppingConfig {
        BacksteppingConfig { estimator: self.estimator, seat_logic: self.seat_logic, ..config }
    }
}

impl AnyController {
    /// Controller `kind` on the nominal parameters with its gains from
    /// `gains`, reading the sensors as they are (the paper's controllers).
    pub fn new(kind: ControllerKind, nominal: Params, gains: &ControllerGains) -> Result<Self> {
        Self::with_options(kind, nominal, gains, ControllerOptions::default())
    }

    /// As [`Self::new`], with an estimator and the seat logic as `options` say.
    pub fn with_options(
        kind: ControllerKind,
        nominal: Params,
        gains: &ControllerGains,
        options: ControllerOptions,
    ) -> Result<Self> {
        gains.validate()?;
        options.estimator.validate()?;
        let bif = || Backstepping::new(options.backstepping(BacksteppingConfig::bif(gains.bif)), nominal);
        Ok(match kind {
            ControllerKind::Bif => Self::Backstepping(bif()?),
            ControllerKind::NoBif => Self::Backstepping(Backstepping::new(
                options.backstepping(BacksteppingConfig::nobif(gains.nobif)),
                nominal,
            )?),
            ControllerKind::Pid => Self::Pid(Pid::new(gains.pid, nominal, options.estimator)?),
            ControllerKind::BifIlc => {
                options.ilc_law.validate()?;
                Self::BifIlc(BifIlc {
                    bif: bif()?,
                    ilc: Ilc::new(gains.ilc, nominal.control_period())?,
                    law: options.ilc_law,
                    lifted: None,
                })
            }
            ControllerKind::None => Self::None,
        })
    }

    /// The backstepping controller, also BIF+ILC's (for gain scheduling).
    pub fn as_backstepping_mut(&mut self) -> Option<&mut Backstepping> {
        match self {
            Self::Backstepping(b) => Some(b),
            Self::BifIlc(c) => Some(&mut c.bif),
            _ => None,
        }
    }

    /// The estimates the controller used at its last tick: the backstepping
    /// observer's lift and velocity and its estimator's P_B and P_D (the
    /// readings where the estimator reads them as they are); `readings`,
    /// with velocity 0, for a controller without an observer.
    pub fn estimate(&self, readings: &Readings) -> Estimate {
        match self.as_backstepping() {
            Some(b) => {
                let pressures = b.estimator.estimate.unwrap_or(*readings);
                Estimate {
                    lift: b.observer.lift,
                    velocity: b.observer.velocity,
                    p_b: pressures.p_b,
                    p_d: pressures.p_d,
                }
            }
            None => Estimate { lift: readings.lift, velocity: 0.0, p_b: readings.p_b, p_d: readings.p_d },
        }
    }

    pub fn as_backstepping(&self) -> Option<&Backstepping> {
        match self {
            Self::Backstepping(b) => Some(b),
            Self::BifIlc(c) => Some(&c.bif),
            _ => None,
        }
    }
}

impl Controller for AnyController {
    fn reset(&mut self) {
        match self {
            Self::Backstepping(c) => c.reset(),
            Self::BifIlc(c) => c.reset(),
            Self::Pid(c) => c.reset(),
            Self::None => {}
        }
    }

    #[inline]
    fn command(&mut self, t: f64, readings: &Readings, schedule: &LiftSchedule) -> f64 {
        match self {
            Self::Backstepping(c) => c.command(t, readings, schedule),
            Self::BifIlc(c) => c.command(t, readings, schedule),
            Self::Pid(c) => c.command(t, readings, schedule),
            Self::None => 0.0,
        }
    }

    #[inline]
    fn applied(&mut self, command: f64) {
        match self {
            Self::Backstepping(c) => c.applied(command),
            Self::BifIlc(c) => c.applied(command),
            Self::Pid(_) | Self::None => {}
        }
    }

    fn unfitted_learning(&mut self) -> Option<&mut dyn std::any::Any> {
        match self {
            Self::BifIlc(c) => c.unfitted_learning(),
            _ => None,
        }
    }
}
