//! Why an episode ends early: the lift-error bound or a numerical failure.

/// Why an episode terminated.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// |lift - x_1d| exceeded `max_lift_error_mm`.
    LiftError,
    /// The simulation reported a non-finite state or command.
    NumericalFailure(String),
}
