//! The interface every controller of the closed loop implements, apart from
//! the controllers themselves so that they and their dispatcher
//! ([`AnyController`](super::AnyController)) both build on it.

use crate::physics::sensors::Readings;
use crate::reference::LiftSchedule;

/// A valve-lift controller.
pub trait Controller {
    /// Forgets all internal state (observer, integrators, measured delay).
    fn reset(&mut self);
    /// The valve command for the tick starting at `t`.
    fn command(&mut self, t: f64, readings: &Readings, schedule: &LiftSchedule) -> f64;
    /// The command actually sent to the valve this tick (the controller's own
    /// plus an agent's residual, clipped); by default ignored.
    fn applied(&mut self, _command: f64) {}
    /// A BIF+ILC whose norm-optimal law still needs its lifted model, which
    /// the closed loop identifies when it is built (as `Any`, so that this
    /// interface does not depend on the controllers built on it); by default none.
    fn unfitted_learning(&mut self) -> Option<&mut dyn std::any::Any> {
        None
    }
}
