//! Controllers: one step per 20 us tick from sensor readings and the
//! reference schedule to a valve command u in [-10, 10].

pub mod backstepping;
pub mod observer;
pub mod pid;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::params::Params;
use crate::reference::LiftSchedule;
use crate::sensors::Readings;
pub use backstepping::{Backstepping, BacksteppingConfig, BacksteppingGains};
pub use observer::{Observer, ObserverGains};
pub use pid::{Pid, PidGains};

/// A valve-lift controller.
pub trait Controller {
    /// Forgets all internal state (observer, integrators, measured delay).
    fn reset(&mut self);
    /// The valve command for the tick starting at `t`.
    fn command(&mut self, t: f64, readings: &Readings, schedule: &LiftSchedule) -> f64;
    /// The command actually sent to the valve this tick (the controller's own
    /// plus an agent's residual, clipped); by default ignored.
    fn applied(&mut self, _command: f64) {}
}

/// The controllers of the paper by name, plus `None` (command 0: no baseline).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    Bif,
    NoBif,
    Pid,
    None,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 4] = [Self::Bif, Self::NoBif, Self::Pid, Self::None];

    pub fn name(self) -> &'static str {
        match self {
            Self::Bif => "bif",
            Self::NoBif => "nobif",
            Self::Pid => "pid",
            Self::None => "none",
        }
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|k| k.name() == s).ok_or(Error::InvalidInput {
            name: "controller",
            value: f64::NAN,
            allowed: "one of \"bif\", \"nobif\", \"pid\", \"none\"",
        })
    }
}

/// Any of the controllers, statically dispatched and clonable (snapshots).
/// Held by value (no box) so a tick never touches the heap.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum AnyController {
    Backstepping(Backstepping),
    Pid(Pid),
    /// No baseline: always commands 0 (spool centred, inside the dead band).
    None,
}

impl AnyController {
    /// The paper's configuration of `kind` on the nominal parameters.
    pub fn paper(kind: ControllerKind, nominal: Params) -> Result<Self> {
        Ok(match kind {
            ControllerKind::Bif => Self::Backstepping(Backstepping::new(BacksteppingConfig::bif(), nominal)?),
            ControllerKind::NoBif => Self::Backstepping(Backstepping::new(BacksteppingConfig::nobif(), nominal)?),
            ControllerKind::Pid => Self::Pid(Pid::new(PidGains::default(), nominal)?),
            ControllerKind::None => Self::None,
        })
    }

    pub fn as_backstepping_mut(&mut self) -> Option<&mut Backstepping> {
        match self {
            Self::Backstepping(b) => Some(b),
            _ => None,
        }
    }

    pub fn as_backstepping(&self) -> Option<&Backstepping> {
        match self {
            Self::Backstepping(b) => Some(b),
            _ => None,
        }
    }
}

impl Controller for AnyController {
    fn reset(&mut self) {
        match self {
            Self::Backstepping(c) => c.reset(),
            Self::Pid(c) => c.reset(),
            Self::None => {}
        }
    }

    #[inline]
    fn command(&mut self, t: f64, readings: &Readings, schedule: &LiftSchedule) -> f64 {
        match self {
            Self::Backstepping(c) => c.command(t, readings, schedule),
            Self::Pid(c) => c.command(t, readings, schedule),
            Self::None => 0.0,
        }
    }

    #[inline]
    fn applied(&mut self, command: f64) {
        if let Self::Backstepping(c) = self {
            c.applied(command);
        }
    }
}
