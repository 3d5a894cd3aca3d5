//! The reward: weighted tracking, effort and seating terms (all <= 0), and
//! the finite penalty of a step that ends in a numerical failure.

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
    /// The penalty of a step that ends the episode in a numerical failure
    /// (default [`DEFAULT_FAILURE_PENALTY`]).
    pub failure: f64,
}

/// The default failure penalty: ten steps at the lift-error bound's squared
/// error (10 mm, 100 mm^2 a step at tracking weight 1), so that ending an
/// episode in a failure never pays, yet small enough that reward
/// normalization statistics stay those of the tracking error.
pub const DEFAULT_FAILURE_PENALTY: f64 = 1_000.0;

impl Default for RewardWeights {
    fn default() -> Self {
        Self { tracking: 1.0, effort: 0.01, seating: 1.0, failure: DEFAULT_FAILURE_PENALTY }
    }
}

/// The tracking term of a step: minus the weight times the mean squared lift
/// error \[mm^2\] over its `ticks` ticks.
pub(super) fn tracking(weights: &RewardWeights, squared_error_mm: f64, ticks: u32) -> f64 {
    -weights.tracking * squared_error_mm / f64::from(ticks.max(1))
}

/// The largest magnitude of a reward term that measures a physical state:
/// a landing at 1e12 m/s at the largest seating weight. Far below f32's
/// range, so a reward of a few such terms stays finite in float32.
pub const TERM_LIMIT: f64 = 1e30;

/// Settles the reward of a step that ends in a numerical failure (`failed`,
/// or a term beyond [`TERM_LIMIT`]: finite states can still square to an
/// overflow, such as a landing at 1e160 m/s). The terms beyond the limit
/// measured no physical state and become 0, the failure term is minus the
/// failure weight, and the reward is the sum of the terms. A step whose
/// terms overflowed returns the message of the failure that ends its episode.
pub(super) fn settle_failure(
    outcome: &mut StepOutcome,
    weights: &RewardWeights,
    failed: bool,
    tick: u64,
) -> Option<String> {
    let physical = |term: f64| term.abs() <= TERM_LIMIT;
    let terms = [outcome.tracking, outcome.effort, outcome.seating];
    let overflow = !terms.iter().all(|&t| physical(t));
    if !failed && !overflow {
        return None;
    }
    let message = overflow.then(|| format!("non-finite reward {} at tick {tick}", terms.iter().sum::<f64>()));
    for term in [&mut outcome.tracking, &mut outcome.effort, &mut outcome.seating] {
        if !physical(*term) {
            *term = 0.0;
        }
    }
    outcome.failure = -weights.failure;
    outcome.reward = outcome.tracking + outcome.effort + outcome.seating + outcome.failure;
    message
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(tracking: f64, effort: f64, seating: f64) -> StepOutcome {
        StepOutcome {
            reward: tracking + effort + seating,
            tracking,
            effort,
            seating,
            failure: 0.0,
            terminated: None,
            truncated: false,
            completed_cycle: None,
            lift: 0.0,
            reference: 0.0,
            command: 0.0,
        }
    }

    #[test]
    fn a_failing_step_has_a_finite_reward_in_f32_with_the_failure_term() {
        let weights = RewardWeights { failure: 250.0, ..RewardWeights::default() };
        for (seating, failed) in [(f64::NEG_INFINITY, false), (-1e300, false), (f64::NAN, false), (-0.5, true)] {
            let mut o = outcome(-2.0, -0.01, seating);
            let message = settle_failure(&mut o, &weights, failed, 9);
            assert_eq!(message.is_some(), !failed, "an overflow names itself");
            for value in [o.reward, o.tracking, o.effort, o.seating, o.failure] {
                assert!((value as f32).is_finite(), "{value} in {o:?}");
            }
            assert_eq!(o.failure, -250.0);
            assert_eq!(o.reward, o.tracking + o.effort + o.seating + o.failure);
            assert_eq!(o.seating, if failed { -0.5 } else { 0.0 }, "only the terms beyond the limit become 0");
        }
        let mut fine = outcome(-2.0, -0.01, -0.3);
        assert_eq!(settle_failure(&mut fine, &weights, false, 9), None);
        assert_eq!(fine, outcome(-2.0, -0.01, -0.3), "a step without failure keeps its reward");
    }
}
