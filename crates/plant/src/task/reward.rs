//! The reward: weighted tracking, effort, landing and closing terms (all
//! <= 0), and the finite penalty of a step that ends in a numerical failure;
//! beside it, the landing and late-closing cost of a constrained formulation.

use serde::{Deserialize, Serialize};

use super::outcome::StepOutcome;
pub use crate::closed_loop::metrics::DEFAULT_LANDING_SPEED_LIMIT;

/// Weights of the reward terms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardWeights {
    /// Per mm^2 of mean squared lift error over the step.
    pub tracking: f64,
    /// Per unit of squared residual action (action entry in [-1, 1]).
    pub effort: f64,
    /// Per (m/s)^2 of landing speed on the seat.
    #[serde(alias = "seating")]
    pub landing: f64,
    /// Per ms that the valve spends off its seat (lift above 20 um) after the
    /// reference returned to 0 (default 0: no closing term).
    pub closing: f64,
    /// The penalty of a step that ends the episode in a numerical failure
    /// (default [`DEFAULT_FAILURE_PENALTY`]).
    #[serde(alias = "failure")]
    pub failure_penalty: f64,
}

/// The default failure penalty: ten steps at the lift-error bound's squared
/// error (10 mm, 100 mm^2 a step at tracking weight 1), so that ending an
/// episode in a failure never pays, yet small enough that reward
/// normalization statistics stay those of the tracking error.
pub const DEFAULT_FAILURE_PENALTY: f64 = 1_000.0;

impl Default for RewardWeights {
    fn default() -> Self {
        Self { tracking: 1.0, effort: 0.01, landing: 1.0, closing: 0.0, failure_penalty: DEFAULT_FAILURE_PENALTY }
    }
}

/// How the tracking term counts a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum TrackingNormalization {
    /// Every step alike: a 120 r/min cycle, with ten times the steps of a
    /// 1200 r/min one, weighs ten times as much. The default, so that
    /// configurations recorded before the per-cycle choice existed (the
    /// tasks of the shipped policy files) reward the same.
    #[default]
    #[serde(rename = "step")]
    PerStep,
    /// Every cycle alike: a step's term is scaled by
    /// [`REFERENCE_CYCLE_PERIOD`] / (its cycle's period), so that a cycle's
    /// terms sum to its mean squared error times the steps of a 1200 r/min
    /// cycle, whatever its engine speed.
    #[serde(rename = "cycle")]
    PerCycle,
}

impl TrackingNormalization {
    pub(super) fn is_per_step(&self) -> bool {
        *self == Self::PerStep
    }
}

/// The cycle period that per-cycle normalization scales to: 0.1 s, a cycle
/// (720 deg CA) at 1200 r/min, the paper's fast case \[s\].
pub const REFERENCE_CYCLE_PERIOD: f64 = 0.1;

/// The tracking term of a step: minus the weight times the mean squared lift
/// error \[mm^2\] over its `ticks` ticks, per cycle scaled by
/// [`REFERENCE_CYCLE_PERIOD`] / `cycle_period` \[s\].
pub(super) fn tracking(
    weights: &RewardWeights,
    normalization: TrackingNormalization,
    squared_error_mm: f64,
    ticks: u32,
    cycle_period: f64,
) -> f64 {
    let scale = match normalization {
        TrackingNormalization::PerStep => 1.0,
        TrackingNormalization::PerCycle => REFERENCE_CYCLE_PERIOD / cycle_period,
    };
    -weights.tracking * scale * squared_error_mm / f64::from(ticks.max(1))
}

/// The closing term of a step whose valve spent `off_seat_s` off its seat
/// after the reference closed: minus the weight per ms (-0.0 at weight 0, so
/// that the reward's sum is bit for bit that of the terms before it).
pub(super) fn closing(weights: &RewardWeights, off_seat_s: f64) -> f64 {
    -weights.closing * off_seat_s * 1e3
}

/// The landing cost of one landing at `speed` \[m/s\]: its excess over
/// `limit`, 0 at or below it \[m/s\].
pub(super) fn landing_cost(speed: f64, limit: f64) -> f64 {
    (speed.abs() - limit).max(0.0)
}

/// The part of a tick of `tick_deg` off the seat, ending `late_deg` after the
/// reference closed, that lies beyond `limit_deg` \[deg CA\]: summed over the
/// ticks of a valve that stays off its seat, its late closing's excess.
pub(super) fn late_closing_excess_deg(late_deg: f64, tick_deg: f64, limit_deg: f64) -> f64 {
    (late_deg - limit_deg).clamp(0.0, tick_deg)
}

/// The largest magnitude of a reward term that measures a physical state:
/// a landing at 1e12 m/s at the largest landing weight. Far below f32's
/// range, so a reward of a few such terms stays finite in float32.
pub const TERM_LIMIT: f64 = 1e30;

/// Settles the reward of a step that ends in a numerical failure (`failed`,
/// or a term beyond [`TERM_LIMIT`]: finite states can still square to an
/// overflow, such as a landing at 1e160 m/s). The terms beyond the limit
/// measured no physical state and become 0 (so do the cost's parts beyond
/// it, and the cost is their sum), the failure term is minus the
/// failure weight, and the reward is the sum of the terms. A step whose
/// terms overflowed returns the message of the failure that ends its episode.
pub(super) fn settle_failure(
    outcome: &mut StepOutcome,
    weights: &RewardWeights,
    failed: bool,
    tick: u64,
) -> Option<String> {
    let physical = |term: f64| term.abs() <= TERM_LIMIT;
    let terms = [outcome.tracking, outcome.effort, outcome.landing, outcome.closing];
    let overflow = !terms.iter().all(|&t| physical(t));
    if !failed && !overflow {
        return None;
    }
    let message = overflow.then(|| format!("non-finite reward {} at tick {tick}", terms.iter().sum::<f64>()));
    let measured = [
        &mut outcome.tracking,
        &mut outcome.effort,
        &mut outcome.landing,
        &mut outcome.closing,
        &mut outcome.cost_landing,
        &mut outcome.cost_late_closing,
    ];
    for term in measured {
        if !physical(*term) {
            *term = 0.0;
        }
    }
    outcome.cost = outcome.cost_landing + outcome.cost_late_closing;
    outcome.failure_penalty = -weights.failure_penalty;
    outcome.reward = outcome.tracking + outcome.effort + outcome.landing + outcome.closing + outcome.failure_penalty;
    message
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(tracking: f64, effort: f64, landing: f64) -> StepOutcome {
        StepOutcome {
            reward: tracking + effort + landing,
            tracking,
            effort,
            landing,
            closing: -0.0,
            failure_penalty: 0.0,
            cost: 0.0,
            cost_landing: 0.0,
            cost_late_closing: 0.0,
            terminated: None,
            truncated: false,
            completed_cycle: None,
            lift: 0.0,
            reference: 0.0,
            command: 0.0,
            spool: 0.0,
        }
    }

    #[test]
    fn a_failing_step_has_a_finite_reward_in_f32_with_the_failure_term() {
        let weights = RewardWeights { failure_penalty: 250.0, ..RewardWeights::default() };
        for (seating, failed) in [(f64::NEG_INFINITY, false), (-1e300, false), (f64::NAN, false), (-0.5, true)] {
            let mut o = outcome(-2.0, -0.01, seating);
            let message = settle_failure(&mut o, &weights, failed, 9);
            assert_eq!(message.is_some(), !failed, "an overflow names itself");
            for value in [o.reward, o.tracking, o.effort, o.landing, o.failure_penalty] {
                assert!((value as f32).is_finite(), "{value} in {o:?}");
            }
            assert_eq!(o.failure_penalty, -250.0);
            assert_eq!(o.reward, o.tracking + o.effort + o.landing + o.failure_penalty);
            assert_eq!(o.landing, if failed { -0.5 } else { 0.0 }, "only the terms beyond the limit become 0");
        }
        let mut fine = outcome(-2.0, -0.01, -0.3);
        assert_eq!(settle_failure(&mut fine, &weights, false, 9), None);
        assert_eq!(fine, outcome(-2.0, -0.01, -0.3), "a step without failure keeps its reward");
    }

    #[test]
    fn per_cycle_tracking_weighs_a_slow_cycle_like_a_fast_one() {
        let w = RewardWeights::default();
        let fast = REFERENCE_CYCLE_PERIOD;
        let slow = 10.0 * fast;
        // One cycle's worth of steps of 10 ticks at 50 kHz, with 1 mm^2 every tick.
        let cycle_sum = |period: f64, normalization| {
            let steps = (period * 50_000.0 / 10.0).round();
            steps * tracking(&w, normalization, 10.0, 10, period)
        };
        let (fast_sum, slow_sum) =
            (cycle_sum(fast, TrackingNormalization::PerCycle), cycle_sum(slow, TrackingNormalization::PerCycle));
        assert!((fast_sum - slow_sum).abs() < 1e-9 * fast_sum.abs(), "{fast_sum} {slow_sum}");
        assert!((fast_sum + 500.0).abs() < 1e-9, "a 1200 r/min cycle keeps its per-step sum: {fast_sum}");
        let per_step = cycle_sum(slow, TrackingNormalization::PerStep);
        assert!((per_step - 10.0 * slow_sum).abs() < 1e-9 * per_step.abs(), "per step, the slow cycle weighs 10x");
    }

    #[test]
    fn the_landing_cost_is_the_excess_over_the_limit() {
        assert_eq!(landing_cost(0.25, 0.3), 0.0);
        assert_eq!(landing_cost(0.3, 0.3), 0.0);
        assert!((landing_cost(1.0, 0.3) - 0.7).abs() < 1e-15);
        assert!((landing_cost(-1.0, 0.3) - 0.7).abs() < 1e-15, "speed, not signed velocity");
        assert_eq!(landing_cost(0.5, 0.0), 0.5);
    }
}
