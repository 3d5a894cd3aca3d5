//! The reward: weighted tracking, effort and seating terms (all <= 0), and
//! what a step's reward becomes when its terms overflow.

use serde::{Deserialize, Serialize};

use super::StepOutcome;

/// Weights of the reward terms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardWeights {
    /// Per mm^2 of mean squared lift error over the step.
    pub tracking: f64,
    /// Per unit of squared residual action (action entry in [-1, 1]).
    pub effort: f64,
    /// Per (m/s)^2 of landing speed on the seat.
    pub seating: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        Self { tracking: 1.0, effort: 0.01, seating: 1.0 }
    }
}

/// The tracking term of a step: minus the weight times the mean squared lift
/// error \[mm^2\] over its `ticks` ticks.
pub(super) fn tracking(weights: &RewardWeights, squared_error_mm: f64, ticks: u32) -> f64 {
    -weights.tracking * squared_error_mm / f64::from(ticks.max(1))
}

/// Finite states can still square to an overflow (a landing at 1e160 m/s).
/// Then the reward and its overflowed terms become the most negative finite
/// value, and the message of the numerical failure that ends the episode is
/// returned (the caller keeps an earlier termination).
pub(super) fn bound_overflow(outcome: &mut StepOutcome, tick: u64) -> Option<String> {
    if outcome.reward.is_finite() {
        return None;
    }
    let message = format!("non-finite reward {} at tick {tick}", outcome.reward);
    for term in [&mut outcome.tracking, &mut outcome.effort, &mut outcome.seating] {
        if !term.is_finite() {
            *term = -f64::MAX;
        }
    }
    outcome.reward = -f64::MAX;
    Some(message)
}
