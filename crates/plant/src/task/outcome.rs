//! What one agent step produced, apart from the task so that the reward
//! can settle it.

use super::termination::Termination;
use crate::closed_loop::metrics::CycleMetrics;

/// What one agent step produced. Reward terms are already weighted (<= 0).
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutcome {
    pub reward: f64,
    pub tracking: f64,
    pub effort: f64,
    pub landing: f64,
    /// Minus the closing weight per ms off the seat after the reference closed.
    pub closing: f64,
    /// Minus the failure weight on a step that ends in a numerical failure, else 0.
    pub failure_penalty: f64,
    /// The constraint cost (not part of the reward), >= 0: the sum of
    /// `cost_landing` and `cost_late_closing`.
    pub cost: f64,
    /// The sum over the step's landings of their speed's excess over
    /// `landing_speed_limit` \[m/s\].
    pub cost_landing: f64,
    /// `late_closing_cost_weight` times the crank angle the valve spent off
    /// its seat in the step beyond `late_closing_limit_deg` after the
    /// reference closed \[deg CA\].
    pub cost_late_closing: f64,
    pub terminated: Option<Termination>,
    pub truncated: bool,
    /// The engine cycle that completed during the step, if any.
    pub completed_cycle: Option<CycleMetrics>,
    /// True lift, untuned reference \[m\], applied valve command and true
    /// spool position \[valve units\] at the end of the step.
    pub lift: f64,
    pub reference: f64,
    pub command: f64,
    pub spool: f64,
}

impl StepOutcome {
    /// The names of [`Self::values`], in its order: the reward, its terms,
    /// the cost and its parts, then the true lift and reference \[m\], the applied
    /// command and the true spool position \[valve units\]. The binding's
    /// value rows and `info` keys are these.
    pub const VALUE_NAMES: [&'static str; 13] = [
        "reward",
        "tracking",
        "effort",
        "landing",
        "closing",
        "failure_penalty",
        "cost",
        "cost_landing",
        "cost_late_closing",
        "lift",
        "reference",
        "command",
        "spool",
    ];

    /// The step's values, in the order of [`Self::VALUE_NAMES`].
    pub fn values(&self) -> [f64; 13] {
        [
            self.reward,
            self.tracking,
            self.effort,
            self.landing,
            self.closing,
            self.failure_penalty,
            self.cost,
            self.cost_landing,
            self.cost_late_closing,
            self.lift,
            self.reference,
            self.command,
            self.spool,
        ]
    }
}
