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

impl Termination {
    /// The names of the reasons, as `info["termination_reason"]` gives them.
    pub const NAMES: [&'static str; 2] = ["lift_error", "numerical_failure"];

    /// The reason's name (one of [`Self::NAMES`]).
    pub fn name(&self) -> &'static str {
        match self {
            Self::LiftError => Self::NAMES[0],
            Self::NumericalFailure(_) => Self::NAMES[1],
        }
    }
}

/// Whether a step truncates the episode: its cycles are done (unless it
/// terminated), or it reached the step limit, which truncates like
/// Gymnasium's TimeLimit, also on a terminating step.
pub(super) fn truncates(terminated: bool, cycles_done: bool, steps: u64, max_episode_steps: Option<u64>) -> bool {
    (!terminated && cycles_done) || max_episode_steps.is_some_and(|m| steps >= m)
}
