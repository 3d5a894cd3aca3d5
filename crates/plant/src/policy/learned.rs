//! The baseline controller plus a learned policy: the task's episode with the
//! policy choosing every agent step's action from the task's own observation,
//! so the numbers it sees are those the Python environment gives an agent.

use super::error::PolicyError;
use super::network::Policy;
use crate::closed_loop::metrics::CycleMetrics;
use crate::closed_loop::sim::Trajectory;
use crate::experiments::cases::Case;
use crate::physics::sensors::SensorConfig;
use crate::task::{Scenario, StepOutcome, Task, TaskConfig, Termination};

type Result<T> = std::result::Result<T, PolicyError>;

/// A [`Task`] whose actions come from a [`Policy`].
#[derive(Debug, Clone)]
pub struct Learned {
    task: Task,
    policy: Policy,
}

/// What one episode produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// Metrics of every engine cycle that completed, in order.
    pub cycles: Vec<CycleMetrics>,
    /// Agent steps taken.
    pub steps: u64,
    /// Why the episode ended early, if it did (else it was truncated after its cycles).
    pub termination: Option<Termination>,
}

impl Learned {
    /// The task of `config` driven by `policy`. The policy's observation
    /// names and action length must be the task's.
    pub fn new(policy: Policy, config: TaskConfig) -> Result<Self> {
        let task = Task::new(config)?;
        let names = task.observation_names();
        if policy.observation_names() != names.as_slice() {
            return Err(PolicyError::TaskMismatch {
                policy: policy.name().to_string(),
                message: format!("it observes {:?}, the task gives {names:?}", policy.observation_names()),
            });
        }
        if policy.action_dim() != task.action_dim() {
            return Err(PolicyError::TaskMismatch {
                policy: policy.name().to_string(),
                message: format!(
                    "it gives {} action entries, the task's action mode {:?} takes {}",
                    policy.action_dim(),
                    task.config().action_mode,
                    task.action_dim()
                ),
            });
        }
        Ok(Self { task, policy })
    }

    pub fn task(&self) -> &Task {
        &self.task
    }
    pub fn task_mut(&mut self) -> &mut Task {
        &mut self.task
    }
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// Starts a new episode, as [`Task::reset`].
    pub fn reset(&mut self, seed: Option<u64>) -> Result<()> {
        Ok(self.task.reset(seed)?)
    }

    /// One agent step: the policy's action on the current observation, held
    /// for `decimation` ticks (each recorded into `recorder` if given).
    pub fn step(&mut self, recorder: Option<&mut Trajectory>) -> Result<StepOutcome> {
        let action = self.policy.act(self.task.observation())?;
        Ok(self.task.step_recorded(action, recorder)?)
    }

    /// Runs the episode of `seed` to its end.
    pub fn run_episode(&mut self, seed: u64, mut recorder: Option<&mut Trajectory>) -> Result<Episode> {
        self.reset(Some(seed))?;
        let mut episode = Episode { cycles: Vec::new(), steps: 0, termination: None };
        loop {
            let outcome = self.step(recorder.as_deref_mut())?;
            episode.steps += 1;
            episode.cycles.extend(outcome.completed_cycle);
            if outcome.terminated.is_some() || outcome.truncated {
                episode.termination = outcome.terminated;
                return Ok(episode);
            }
        }
    }

    /// Runs `case` with `policy` on top of its baseline, on the policy's
    /// nominal plant with ideal sensors and no lift-error bound (as the
    /// analytic controllers run), and returns the scored cycles.
    pub fn run_case(policy: Policy, case: &Case) -> Result<Vec<CycleMetrics>> {
        let trained = policy.task_config();
        let (cycles, unscored) = case.schedule_for(trained.baseline);
        let config = TaskConfig {
            cycles: Some(cycles.len() as u64),
            scenario: Scenario::Schedule { cycles },
            randomize: Default::default(),
            sensors: SensorConfig::default(),
            max_episode_steps: None,
            max_lift_error_mm: f64::MAX,
            ..trained.clone()
        };
        let episode = Learned::new(policy, config)?.run_episode(0, None)?;
        if let Some(Termination::NumericalFailure(message)) = episode.termination {
            return Err(PolicyError::EpisodeFailed { case: case.name.to_string(), message });
        }
        Ok(episode.cycles.into_iter().skip(unscored).collect())
    }
}
