//! The reinforcement-learning task around the closed loop: the scenario drawn
//! per episode, domain randomization of the *true* plant around the
//! controller's nominal parameters, the agent's action (a valve-command
//! residual and/or factors on the backstepping gains, held for `decimation`
//! ticks), the observation, the reward and the end of an episode.
//!
//! The Python single and vector environments both step this type, so the
//! same seed and actions give the same trajectory in either.

mod args;
pub mod batch;
mod config;
mod observation;
mod outcome;
mod randomization;
mod reward;
mod scenario;
pub mod snapshot;
mod termination;

pub use args::{
    ChannelArg, CycleArg, EstimatorArg, ParamsArg, ScenarioArg, ScenarioName, SensorChannel, SensorNoiseArg, TaskArgs,
    Valve,
};
pub use config::{ActionMode, ObservationSet, TaskConfig, GAIN_FACTORS, MAX_CYCLES, MAX_DECIMATION, MAX_EPISODE_STEPS};
pub use observation::{observation_names, EXTENDED_OBSERVATION_NAMES, GAIN_FACTOR_NAMES, OBSERVATION_NAMES, OBS_BOUND};
pub use outcome::StepOutcome;
pub use reward::{
    RewardWeights, TrackingNormalization, DEFAULT_FAILURE_PENALTY, DEFAULT_LANDING_SPEED_LIMIT, REFERENCE_CYCLE_PERIOD,
    TERM_LIMIT,
};
pub use scenario::{Scenario, MAX_SCHEDULE_CYCLES, RPM_RANGE};
pub use termination::Termination;

use crate::closed_loop::sim::{ClosedLoop, SimConfig, TickReport, Trajectory};
use crate::control::{AnyController, BacksteppingGains};
use crate::error::{Error, Result};
use crate::physics::params::Params;
use crate::physics::rng::Rng;
use crate::physics::sensors::Readings;
use crate::reference::crossings::OFF_SEAT_LIFT;
use observation::{ErrorHistory, MM};

/// A step between its ticks: see [`Task::step_recorded`] and [`batch`].
struct StepInProgress {
    outcome: StepOutcome,
    /// The residual added to the baseline command on every tick \[valve units\].
    residual: f64,
    squared_error_mm: f64,
    ticks: u32,
    /// Ticks with the valve off its seat after the reference closed.
    off_seat_ticks: u32,
    /// The period of the cycle the step started in \[s\].
    cycle_period: f64,
    /// No more ticks: the decimation reached, a failure or the lift bound.
    done: bool,
}

/// An episode built but not started: see [`Task::next_episode`].
#[derive(Debug, Clone)]
pub struct NextEpisode {
    seeds: Rng,
    sim: ClosedLoop,
}

/// One environment: configuration, episode seed stream and the closed loop.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Task {
    config: TaskConfig,
    nominal: Params,
    cycles: u64,
    seeds: Rng,
    sim: ClosedLoop,
    base_gains: Option<BacksteppingGains>,
    gain_actions: [f64; GAIN_FACTORS],
    readings: Readings,
    baseline_command: f64,
    steps: u64,
    last_obs: Vec<f32>,
    /// The previous cycle's lift error, for the `extended` observation.
    history: Option<ErrorHistory>,
    /// The reference at the start of the tick to come (that of its readings) \[m\].
    tick_start_reference: f64,
}

impl Task {
    pub fn new(config: TaskConfig) -> Result<Self> {
        let nominal = config.validate()?;
        let cycles = config.cycles.unwrap_or_else(|| config.scenario.default_cycles());
        let sim = Self::build(&config, nominal, nominal, Rng::new(0).next_u64(), &mut Rng::new(0))?;
        let obs_dim = Self::obs_dim_of(&config);
        let mut task = Self {
            base_gains: sim.controller().as_backstepping().map(|b| *b.gains()),
            config,
            nominal,
            cycles,
            seeds: Rng::new(0),
            sim,
            gain_actions: [0.0; GAIN_FACTORS],
            readings: Readings::default(),
            baseline_command: 0.0,
            steps: 0,
            last_obs: vec![0.0; obs_dim],
            history: None,
            tick_start_reference: 0.0,
        };
        task.reset(Some(0))?;
        Ok(task)
    }

    fn build(
        config: &TaskConfig,
        nominal: Params,
        truth: Params,
        sensor_seed: u64,
        rng: &mut Rng,
    ) -> Result<ClosedLoop> {
        let schedule = config.scenario.schedule(rng)?;
        let controller =
            AnyController::with_options(config.baseline, nominal, &config.gains, config.controller_options)?;
        let sim_config = SimConfig {
            method: config.method,
            substeps: config.substeps,
            noise_seed: sensor_seed,
            sensors: config.sensors,
            spec: config.spec(),
            ..SimConfig::default()
        };
        ClosedLoop::new(truth, controller, schedule, sim_config)
    }

    fn obs_dim_of(config: &TaskConfig) -> usize {
        observation_names(config.observation, config.action_mode.has_gains()).len()
    }

    /// The names of the observation's entries, in order.
    pub fn observation_names(&self) -> Vec<&'static str> {
        observation_names(self.config.observation, self.config.action_mode.has_gains())
    }

    pub fn config(&self) -> &TaskConfig {
        &self.config
    }
    pub fn obs_dim(&self) -> usize {
        self.last_obs.len()
    }
    pub fn action_dim(&self) -> usize {
        self.config.action_mode.action_dim()
    }
    pub fn sim(&self) -> &ClosedLoop {
        &self.sim
    }
    /// The closed loop of the current episode, to run it without an agent.
    pub fn sim_mut(&mut self) -> &mut ClosedLoop {
        &mut self.sim
    }
    /// Engine cycles per episode.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }
    /// Agent steps of this task's longest episode (what Gymnasium's
    /// `max_episode_steps` must allow): its cycles at the slowest engine
    /// speed its scenario can draw, or as its schedule lists them (the last
    /// repeating).
    pub fn longest_episode_steps(&self) -> u64 {
        let cycles = usize::try_from(self.cycles).unwrap_or(usize::MAX);
        let period_s = |rpm: f64| 120.0 / rpm;
        let total_s: f64 = match self.config.scenario {
            Scenario::Random { rpm: [slowest, _], .. } => (0..cycles).map(|_| period_s(slowest)).sum(),
            _ => {
                let listed = self.sim.schedule().cycles();
                (0..cycles).map(|i| period_s(listed[i.min(listed.len() - 1)].rpm)).sum()
            }
        };
        let ticks = (total_s / self.sim.params().control_period()).round() as u64;
        ticks.div_ceil(self.config.decimation)
    }
    /// The observation of the current state.
    pub fn observation(&self) -> &[f32] {
        &self.last_obs
    }

    /// Starts a new episode. `Some(seed)` restarts the episode seed stream;
    /// `None` continues it. The episode's scenario draw, plant randomization
    /// and sensor noise all derive from the episode seed.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<()> {
        let episode = self.next_episode(seed)?;
        self.begin(episode);
        Ok(())
    }

    /// The episode that [`Task::reset`] with `seed` would start, built
    /// without changing the task, so that a batch can build every copy's
    /// next episode before it starts any. Once the configuration validated,
    /// this cannot fail: every corner of the randomization was checked.
    pub fn next_episode(&self, seed: Option<u64>) -> Result<NextEpisode> {
        let mut seeds = seed.map_or_else(|| self.seeds.clone(), Rng::new);
        let mut rng = Rng::new(seeds.next_u64());
        let truth =
            randomization::draw_truth(&self.nominal, self.config.nominal_share, &self.config.randomize, &mut rng)?;
        let sensor_seed = rng.next_u64();
        let sim = Self::build(&self.config, self.nominal, truth, sensor_seed, &mut rng)?;
        Ok(NextEpisode { seeds, sim })
    }

    /// Starts `episode`, built by [`Task::next_episode`] of this task.
    pub fn begin(&mut self, episode: NextEpisode) {
        self.seeds = episode.seeds;
        self.sim = episode.sim;
        self.gain_actions = [0.0; GAIN_FACTORS];
        self.readings = self.at_rest_readings();
        self.baseline_command = 0.0;
        self.steps = 0;
        self.tick_start_reference = self.sim.schedule().sample(0.0).lift;
        // Reused from episode to episode: a reset allocates nothing once built.
        if !self.config.observation.is_readings() {
            let history = self.history.get_or_insert_with(ErrorHistory::new);
            history.clear();
        }
        self.write_observation();
    }

    fn at_rest_readings(&self) -> Readings {
        let s = self.sim.state();
        Readings { lift: s.lift, p_b: s.p_b, p_c: s.p_c, p_d: s.p_d, spool: self.sim.spool() }
    }

    /// Checks an action before any of it is applied.
    pub fn check_action(&self, action: &[f64]) -> Result<()> {
        if action.len() != self.action_dim() {
            return Err(Error::InvalidInput {
                name: "action",
                value: action.len() as f64,
                allowed: "a vector of the action space's length".into(),
            });
        }
        match action.iter().find(|a| !a.is_finite()) {
            Some(&value) => Err(Error::InvalidInput { name: "action", value, allowed: "finite".into() }),
            None => Ok(()),
        }
    }

    /// One agent step: `decimation` control ticks with the action held.
    /// Actions outside [-1, 1] are clipped; non-finite or wrongly sized
    /// actions are an error and change nothing.
    pub fn step(&mut self, action: &[f64]) -> Result<StepOutcome> {
        self.step_recorded(action, None)
    }

    /// [`Task::step`], recording every tick into `recorder` if given.
    pub fn step_recorded(&mut self, action: &[f64], mut recorder: Option<&mut Trajectory>) -> Result<StepOutcome> {
        let mut step = self.begin_step(action)?;
        while !step.done {
            let report = self.sim.tick(step.residual);
            self.absorb_tick(&mut step, report, recorder.as_deref_mut());
        }
        Ok(self.finish_step(step))
    }

    /// A step's start: the action checked and applied (gains now, the
    /// residual over the step's ticks).
    fn begin_step(&mut self, action: &[f64]) -> Result<StepInProgress> {
        self.check_action(action)?;
        let clipped = |a: f64| a.clamp(-1.0, 1.0);
        let mode = self.config.action_mode;
        let residual_action = if mode.has_residual() { clipped(action[0]) } else { 0.0 };
        if mode.has_gains() {
            let offset = usize::from(mode.has_residual());
            for (g, &a) in self.gain_actions.iter_mut().zip(&action[offset..]) {
                *g = clipped(a);
            }
            self.apply_gains()?;
        }
        let w = self.config.reward;
        let outcome = StepOutcome {
            reward: 0.0,
            tracking: 0.0,
            effort: -w.effort * residual_action * residual_action,
            landing: 0.0,
            closing: -0.0,
            failure_penalty: 0.0,
            cost: 0.0,
            cost_landing: 0.0,
            cost_late_closing: 0.0,
            terminated: None,
            truncated: false,
            completed_cycle: None,
            lift: self.sim.state().lift,
            reference: 0.0,
            command: 0.0,
            spool: self.sim.spool(),
        };
        Ok(StepInProgress {
            outcome,
            residual: residual_action * self.config.residual_scale,
            squared_error_mm: 0.0,
            ticks: 0,
            off_seat_ticks: 0,
            cycle_period: self.sim.schedule().cycle_at(self.sim.time()).spec.period(),
            done: self.config.decimation == 0,
        })
    }

    /// One tick of the step in progress: its error, landings and the
    /// step's end (the decimation reached, a failure or the lift bound).
    fn absorb_tick(
        &mut self,
        step: &mut StepInProgress,
        report: Result<TickReport>,
        recorder: Option<&mut Trajectory>,
    ) {
        let w = self.config.reward;
        let outcome = &mut step.outcome;
        let report = match report {
            Ok(report) => report,
            Err(e) => {
                outcome.terminated = Some(Termination::NumericalFailure(e.to_string()));
                step.done = true;
                return;
            }
        };
        step.ticks += 1;
        if let Some(recorder) = recorder {
            recorder.record(&report);
        }
        if let Some(history) = &mut self.history {
            let cycle = self.sim.current_cycle();
            let crank_deg = cycle.crank_angle(report.time - self.sim.params().control_period());
            history.record(cycle.index, crank_deg, report.readings.lift - self.tick_start_reference);
        }
        self.tick_start_reference = report.reference;
        let error = report.state.lift - report.reference;
        step.squared_error_mm += (error / MM) * (error / MM);
        if let Some(v) = report.landing {
            outcome.landing -= w.landing * v * v;
            outcome.cost_landing += reward::landing_cost(v, self.config.landing_speed_limit);
        }
        if report.state.lift > OFF_SEAT_LIFT {
            if let Some(late_deg) = self.sim.late_closing_deg() {
                step.off_seat_ticks += 1;
                let excess =
                    reward::late_closing_excess_deg(late_deg, self.sim.tick_deg(), self.config.late_closing_limit_deg);
                outcome.cost_late_closing += self.config.late_closing_cost_weight * excess;
            }
        }
        self.readings = report.readings;
        self.baseline_command = report.baseline_command;
        (outcome.lift, outcome.reference, outcome.command) = (report.state.lift, report.reference, report.command);
        outcome.spool = self.sim.spool();
        if let Some(cycle) = report.completed_cycle {
            outcome.completed_cycle = Some(cycle);
        }
        if error.abs() > self.config.max_lift_error_mm * MM {
            outcome.terminated = Some(Termination::LiftError);
            step.done = true;
        }
        step.done |= u64::from(step.ticks) >= self.config.decimation;
    }

    /// The step's end: its reward, termination, truncation and observation.
    fn finish_step(&mut self, step: StepInProgress) -> StepOutcome {
        let StepInProgress { mut outcome, squared_error_mm, ticks, off_seat_ticks, cycle_period, .. } = step;
        let w = self.config.reward;
        outcome.tracking =
            reward::tracking(&w, self.config.tracking_normalization, squared_error_mm, ticks, cycle_period);
        outcome.closing = reward::closing(&w, f64::from(off_seat_ticks) * self.sim.params().control_period());
        outcome.reward = outcome.tracking + outcome.effort + outcome.landing + outcome.closing;
        outcome.cost = outcome.cost_landing + outcome.cost_late_closing;
        let failed = matches!(outcome.terminated, Some(Termination::NumericalFailure(_)));
        if let Some(message) = reward::settle_failure(&mut outcome, &w, failed, self.sim.ticks()) {
            outcome.terminated.get_or_insert(Termination::NumericalFailure(message));
        }
        self.steps += 1;
        let cycles_done = self.sim.schedule().cycle_at(self.sim.time()).index;
        outcome.truncated = termination::truncates(
            outcome.terminated.is_some(),
            cycles_done >= self.cycles,
            self.steps,
            self.config.max_episode_steps,
        );
        if !matches!(outcome.terminated, Some(Termination::NumericalFailure(_))) {
            self.write_observation();
        }
        outcome
    }

    fn write_observation(&mut self) {
        let gains = self.config.action_mode.has_gains().then_some(&self.gain_actions);
        let (sim, readings, history) = (&self.sim, &self.readings, self.history.as_ref());
        observation::write(&mut self.last_obs, sim, readings, self.baseline_command, history, gains);
    }

    /// Sets the controller's gains from the held gain actions.
    fn apply_gains(&mut self) -> Result<()> {
        let (Some(base), Some(controller)) = (self.base_gains, self.sim.controller_mut().as_backstepping_mut()) else {
            return Ok(());
        };
        let f = self.gain_actions.map(|a| self.config.gain_range.powf(a));
        controller.set_gains(config::scaled_gains(&base, f))
    }
}

#[cfg(test)]
mod tests;
