//! Many tasks stepped together: each task's step starts and ends as in
//! [`Task::step`], and their ticks run side by side through
//! [`tick_batch`], which shares SIMD lanes among the tasks' plants. A task's
//! outcome, observation and state are bit for bit those of stepping it alone.

use super::outcome::StepOutcome;
use super::{StepInProgress, Task};
use crate::closed_loop::batch::{tick_batch, BatchScratch};
use crate::closed_loop::sim::{ClosedLoop, TickReport};
use crate::error::Result;

/// What [`Task::step_batch`] keeps per task during a step, reused from call
/// to call (it grows to the batch's size once).
#[derive(Default)]
pub struct StepScratch {
    steps: Vec<Option<StepInProgress>>,
    residuals: Vec<f64>,
    ticking: Vec<bool>,
    reports: Vec<Option<Result<TickReport>>>,
    ticks: BatchScratch,
}

impl AsMut<ClosedLoop> for Task {
    fn as_mut(&mut self) -> &mut ClosedLoop {
        &mut self.sim
    }
}

impl AsRef<ClosedLoop> for Task {
    fn as_ref(&self) -> &ClosedLoop {
        &self.sim
    }
}

impl Task {
    /// One agent step of every task `tasks[i]` with `stepping[i]`, with the
    /// action `action_of(i)`; its outcome goes to `outcomes[i]` (None where
    /// not stepping). Same outcomes, bit for bit, as `tasks[i].step(action_of(i))`.
    ///
    /// # Panics
    /// If `stepping` is shorter than `tasks`.
    pub fn step_batch<'a>(
        tasks: &mut [Task],
        action_of: impl Fn(usize) -> &'a [f64],
        stepping: &[bool],
        outcomes: &mut Vec<Option<Result<StepOutcome>>>,
        scratch: &mut StepScratch,
    ) {
        let n = tasks.len();
        let StepScratch { steps, residuals, ticking, reports, ticks } = scratch;
        outcomes.clear();
        outcomes.resize_with(n, || None);
        steps.clear();
        steps.resize_with(n, || None);
        residuals.resize(n, 0.0);
        ticking.resize(n, false);
        reports.resize_with(n, || None);
        for (i, task) in tasks.iter_mut().enumerate().filter(|&(i, _)| stepping[i]) {
            match task.begin_step(action_of(i)) {
                Ok(step) => steps[i] = Some(step),
                Err(e) => outcomes[i] = Some(Err(e)),
            }
        }
        loop {
            for i in 0..n {
                let step = steps[i].as_ref().filter(|step| !step.done);
                (ticking[i], residuals[i]) = (step.is_some(), step.map_or(0.0, |step| step.residual));
            }
            if !ticking.contains(&true) {
                break;
            }
            tick_batch(tasks, residuals, ticking, reports, ticks);
            for (i, task) in tasks.iter_mut().enumerate().filter(|&(i, _)| ticking[i]) {
                let (step, report) = (steps[i].as_mut(), reports[i].take());
                let (Some(step), Some(report)) = (step, report) else {
                    unreachable!("a ticking task has a step and a report")
                };
                task.absorb_tick(step, report, None);
            }
        }
        for (i, task) in tasks.iter_mut().enumerate() {
            if let Some(step) = steps[i].take() {
                outcomes[i] = Some(Ok(task.finish_step(step)));
            }
        }
    }
}
