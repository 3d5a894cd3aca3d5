//! # fvvha-plant
//!
//! Simulation of the fully variable valve hydraulic actuator (FVVHA) of
//! "High-Frequency Position Servo Control of Hydraulic Actuator with Valve
//! Dynamic Compensation" at its 50 kHz control rate: plant (eqs. 1-17, 22),
//! proportional valve with lag and dead band, sensors, reference lifts
//! (Fig. 2, eqs. 18-20), the backstepping controllers BIF and noBIF
//! (section 4) and the PID comparison, per-cycle metrics, a closed-loop
//! runner and learned policies exported from stable-baselines3 ([`policy`]).
//! Pure Rust; the Python bindings live in another crate.
//!
//! ```
//! use fvvha_plant::{AnyController, ClosedLoop, ControllerGains, ControllerKind, CycleSpec, LiftSchedule, Params, SimConfig};
//!
//! let params = Params::default(); // the true plant; the controller gets its nominal copy
//! let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012))?; // 1200 r/min, 12 mm
//! let controller = AnyController::new(ControllerKind::Bif, params, &ControllerGains::matched())?;
//! let mut sim = ClosedLoop::new(params, controller, schedule, SimConfig::default())?;
//! let cycles = sim.run_cycles(2, None)?; // 2 engine cycles, 10 000 ticks of 20 us
//! let last = cycles.last().unwrap();
//! assert!(last.max_abs_error < 2e-3 && last.seating_velocity < 0.5); // measured: 1.31 mm
//! # Ok::<(), fvvha_plant::Error>(())
//! ```

// The layers, each importing only those above it in this list (checked by
// `tests/layers.rs`, with no module using itself through others): error,
// physics, reference, control, closed_loop, then experiments and task side by
// side, then policy.
pub mod closed_loop;
pub mod control;
pub mod error;
pub mod experiments;
pub mod physics;
pub mod policy;
pub mod reference;
pub mod task;

// Re-exports for users of the crate; inside it, names come from their modules.
pub use closed_loop::metrics::CycleMetrics;
pub use closed_loop::sim::{ClosedLoop, SimConfig, Trajectory};
pub use control::{AnyController, BacksteppingGains, Controller, ControllerGains, ControllerKind, GainSet};
pub use error::{Error, Result};
pub use experiments::tuning::TuningObjective;
pub use physics::params::Params;
pub use physics::plant::{plant_rhs, Model, PlantState};
pub use policy::{Learned, Policy, PolicyError};
pub use reference::{CycleSpec, LiftSchedule};
pub use task::{ActionMode, Scenario, Task, TaskConfig};
