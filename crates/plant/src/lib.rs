//! # fvvha-plant
//!
//! Simulation of the fully variable valve hydraulic actuator (FVVHA) of
//! "High-Frequency Position Servo Control of Hydraulic Actuator with Valve
//! Dynamic Compensation" at its 50 kHz control rate: plant (eqs. 1-17, 22),
//! proportional valve with lag and dead band, sensors, reference lifts
//! (Fig. 2, eqs. 18-20), the backstepping controllers BIF and noBIF
//! (section 4) and the PID comparison, per-cycle metrics and a closed-loop
//! runner. Pure Rust; the Python bindings live in another crate.

pub mod cases;
pub mod control;
pub mod error;
pub mod metrics;
pub mod ode;
pub mod params;
pub mod plant;
pub mod reference;
pub mod rng;
pub mod sensors;
pub mod sim;
pub mod valve;

pub use control::{AnyController, Controller, ControllerKind};
pub use error::{Error, Result};
pub use metrics::CycleMetrics;
pub use params::Params;
pub use plant::{plant_rhs, Model, PlantState};
pub use reference::{CycleSpec, LiftSchedule};
pub use sim::{ClosedLoop, SimConfig, Trajectory};
