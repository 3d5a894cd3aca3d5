//! How an episode ends: terminated early (the lift-error bound, a numerical
//! failure) or truncated (its cycles done, or the step limit).

/// Why an episode terminated.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// |lift - x_1d| exceeded `max_lift_error_mm`.
    LiftError,
    /// The simulation reported a non-finite state or command.
    NumericalFailure(String),
}

/// Whether a step truncates the episode: its cycles are done (unless it
/// terminated), or it reached the step limit, which truncates like
/// Gymnasium's TimeLimit, also on a terminating step.
pub(super) fn truncates(terminated: bool, cycles_done: bool, steps: u64, max_episode_steps: Option<u64>) -> bool {
    (!terminated && cycles_done) || max_episode_steps.is_some_and(|m| steps >= m)
}
