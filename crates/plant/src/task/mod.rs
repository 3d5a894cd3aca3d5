//! The reinforcement-learning task around the closed loop: the scenario drawn
//! per episode, domain randomization of the *true* plant around the
//! controller's nominal parameters, the agent's action (a valve-command
//! residual and/or factors on the backstepping gains, held for `decimation`
//! ticks), the observation, the reward and the end of an episode.
//!
//! The Python single and vector environments both step this type, so the
//! same seed and actions give the same trajectory in either.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::closed_loop::metrics::CycleMetrics;
use crate::closed_loop::sim::{ClosedLoop, SimConfig, Trajectory, DEFAULT_SUBSTEPS, MAX_SUBSTEPS};
use crate::control::BacksteppingGains;
use crate::control::{AnyController, ControllerGains, ControllerKind, ControllerOptions};
use crate::error::{Error, Result};
use crate::physics::ode::Method;
use crate::physics::params::Params;
use crate::physics::rng::Rng;
use crate::physics::sensors::{Readings, SensorConfig};
use crate::reference::{paper, CycleSpec, LiftSchedule};

/// What the agent's action acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ActionMode {
    /// One entry: a valve-command residual (times `residual_scale`).
    #[serde(rename = "residual")]
    Residual,
    /// Four entries: log-scaled factors on k_1, k_2 (k_2s1 and k_2s2), k_vs
    /// (k_vs1 and k_vs2) and k_vc.
    #[serde(rename = "gains")]
    Gains,
    /// The residual followed by the four gain factors.
    #[serde(rename = "residual+gains")]
    ResidualGains,
}

impl ActionMode {
    fn has_residual(self) -> bool {
        self != Self::Gains
    }
    fn has_gains(self) -> bool {
        self != Self::Residual
    }
    /// Length of the action vector.
    pub fn action_dim(self) -> usize {
        usize::from(self.has_residual()) + if self.has_gains() { GAIN_FACTORS } else { 0 }
    }
}

/// Number of schedulable gain factors (k_1, k_2, k_vs, k_vc).
pub const GAIN_FACTORS: usize = 4;

/// The engine operation of an episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Scenario {
    /// The paper's steady cases: one engine speed \[r/min\] and lift \[mm\].
    Steady { rpm: f64, lift_mm: f64 },
    /// One cycle shape drawn uniformly per episode within these ranges
    /// (paper section 2: 120-1200 r/min, 5-12 mm, 220-300 deg CA).
    Random { rpm: [f64; 2], lift_mm: [f64; 2], duration_deg: [f64; 2] },
    /// Paper case 3: lift 12, 8, 10, 5, 12 mm at 1200 r/min.
    TransientLift,
    /// Paper case 4: 1200, 120, 1200 r/min at 12 mm.
    TransientSpeed,
    /// An explicit list of cycles (the last repeats).
    Schedule { cycles: Vec<CycleSpec> },
}

impl Scenario {
    /// The paper's random ranges.
    pub fn random() -> Self {
        Self::Random { rpm: [120.0, 1200.0], lift_mm: [5.0, 12.0], duration_deg: [220.0, 300.0] }
    }

    /// The schedule of one episode; `rng` is used only by `Random`.
    pub fn schedule(&self, rng: &mut Rng) -> Result<LiftSchedule> {
        match self {
            Self::Steady { rpm, lift_mm } => LiftSchedule::steady(CycleSpec::paper(*rpm, lift_mm * 1e-3)),
            Self::Random { rpm, lift_mm, duration_deg } => {
                let mut draw = |name: &'static str, [lo, hi]: [f64; 2]| {
                    if lo.is_finite() && hi.is_finite() && lo <= hi {
                        Ok(lo + (hi - lo) * rng.uniform())
                    } else {
                        Err(Error::InvalidInput { name, value: lo, allowed: "a finite range [low, high], low <= high" })
                    }
                };
                let mut spec =
                    CycleSpec::paper(draw("scenario.rpm", *rpm)?, draw("scenario.lift_mm", *lift_mm)? * 1e-3);
                spec.duration = draw("scenario.duration_deg", *duration_deg)?;
                LiftSchedule::steady(spec)
            }
            Self::TransientLift => LiftSchedule::new(paper::transient_lift()),
            Self::TransientSpeed => LiftSchedule::new(paper::transient_speed()),
            Self::Schedule { cycles } => LiftSchedule::new(cycles.clone()),
        }
    }

    /// Checks the scenario: its cycles (at most [`MAX_SCHEDULE_CYCLES`]
    /// listed) and engine speeds within [`RPM_RANGE`].
    pub fn validate(&self) -> Result<()> {
        let rpm_ok = |rpm: f64| {
            if (RPM_RANGE[0]..=RPM_RANGE[1]).contains(&rpm) {
                Ok(())
            } else {
                Err(Error::InvalidInput { name: "scenario.rpm", value: rpm, allowed: "in [10, 20000] r/min" })
            }
        };
        match self {
            Self::Steady { rpm, .. } => rpm_ok(*rpm)?,
            Self::Random { rpm: [lo, hi], .. } => {
                rpm_ok(*lo)?;
                rpm_ok(*hi)?;
            }
            Self::Schedule { cycles } if cycles.len() > MAX_SCHEDULE_CYCLES => {
                return Err(Error::InvalidInput {
                    name: "scenario.cycles",
                    value: cycles.len() as f64,
                    allowed: "a list of 1 to 10000 cycles",
                });
            }
            Self::Schedule { cycles } => cycles.iter().try_for_each(|c| rpm_ok(c.rpm))?,
            Self::TransientLift | Self::TransientSpeed => {}
        }
        self.schedule(&mut Rng::new(0)).map(|_| ())
    }

    /// Default episode length in engine cycles: the whole listed schedule, or 2
    /// (one cycle for the delay measurement to settle, one more).
    pub fn default_cycles(&self) -> u64 {
        match self {
            Self::TransientLift | Self::TransientSpeed => {
                self.schedule(&mut Rng::new(0)).map_or(2, |s| s.cycles().len() as u64)
            }
            Self::Schedule { cycles } => cycles.len().max(1) as u64,
            _ => 2,
        }
    }
}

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

/// Everything that defines a task. Deserialized from the Python keyword
/// arguments; unknown keys are rejected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    pub action_mode: ActionMode,
    /// The analytic controller under the agent.
    pub baseline: ControllerKind,
    /// The gains of every analytic controller (default: matched to the default valve).
    pub gains: ControllerGains,
    /// Control ticks per agent step (the action is held in between), at most [`MAX_DECIMATION`].
    pub decimation: u64,
    /// Valve-command units of a residual action of 1 (range +-10).
    pub residual_scale: f64,
    /// Gain factors span [1/gain_range, gain_range] (action -1..1, log-scaled).
    pub gain_range: f64,
    pub scenario: Scenario,
    /// Engine cycles per episode (None: the scenario's default), at most [`MAX_CYCLES`].
    pub cycles: Option<u64>,
    /// Agent steps after which an episode is truncated (None: no limit), at most [`MAX_EPISODE_STEPS`].
    pub max_episode_steps: Option<u64>,
    /// Relative ranges [low, high] of true-plant factors per parameter name.
    pub randomize: BTreeMap<String, [f64; 2]>,
    /// Share of episodes, in [0, 1], whose true plant is the nominal one
    /// (no factor of `randomize` drawn), so that a randomized training
    /// distribution keeps the nominal plant itself.
    pub nominal_share: f64,
    pub sensors: SensorConfig,
    /// The estimator and the seat logic of the analytic controller (default:
    /// the readings as they are, no seat logic; `-v2`: [`ControllerOptions::v2`]);
    /// left out when it is the default, so that earlier configurations (the
    /// task recorded in a policy file) serialize as they did.
    #[serde(skip_serializing_if = "ControllerOptions::is_default")]
    pub controller_options: ControllerOptions,
    pub reward: RewardWeights,
    /// Overrides of the nominal parameters by name.
    pub params: BTreeMap<String, f64>,
    /// An episode terminates when |lift - x_1d| exceeds this \[mm\].
    pub max_lift_error_mm: f64,
    pub method: Method,
    /// Integration substeps per control tick, at most [`MAX_SUBSTEPS`].
    pub substeps: usize,
}

/// The most control ticks per agent step.
pub const MAX_DECIMATION: u64 = 10_000;
/// The most engine cycles of an episode (and of one `simulate` run).
pub const MAX_CYCLES: u64 = 10_000;
/// The most agent steps of the step limit.
pub const MAX_EPISODE_STEPS: u64 = 1_000_000_000;
/// The most cycles of a listed schedule.
pub const MAX_SCHEDULE_CYCLES: usize = 10_000;
/// The engine speeds a scenario may have \[r/min\] (the paper's are
/// 120-1200): with the sample rate they set the ticks of one cycle.
pub const RPM_RANGE: [f64; 2] = [10.0, 20_000.0];

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            action_mode: ActionMode::Residual,
            baseline: ControllerKind::Bif,
            gains: ControllerGains::matched(),
            decimation: 10,
            residual_scale: 1.0,
            gain_range: 2.0,
            scenario: Scenario::Steady { rpm: 1200.0, lift_mm: 12.0 },
            cycles: None,
            max_episode_steps: None,
            randomize: BTreeMap::new(),
            nominal_share: 0.0,
            sensors: SensorConfig::default(),
            controller_options: ControllerOptions::default(),
            reward: RewardWeights::default(),
            params: BTreeMap::new(),
            max_lift_error_mm: 10.0,
            method: Method::Rk4,
            substeps: DEFAULT_SUBSTEPS,
        }
    }
}

impl TaskConfig {
    /// Parses a JSON configuration.
    pub fn from_json(text: &str) -> Result<Self> {
        serde_json::from_str(text).map_err(|e| Error::Config(e.to_string()))
    }

    /// The nominal parameters: defaults with the overrides applied, validated.
    pub fn nominal_params(&self) -> Result<Params> {
        let mut params = Params::default();
        for (name, &value) in &self.params {
            params.set(name, value)?;
        }
        params.validate()?;
        Ok(params)
    }

    /// Checks everything that can be checked before an episode.
    fn validate(&self) -> Result<Params> {
        let invalid =
            |name: &'static str, value: f64, allowed: &'static str| Err(Error::InvalidInput { name, value, allowed });
        if !(1..=MAX_DECIMATION).contains(&self.decimation) {
            return invalid("decimation", self.decimation as f64, "an integer in [1, 10000]");
        }
        if !(1..=MAX_SUBSTEPS).contains(&self.substeps) {
            return invalid("substeps", self.substeps as f64, "an integer in [1, 1024]");
        }
        if !(0.0..=1e3).contains(&self.residual_scale) {
            return invalid("residual_scale", self.residual_scale, "in [0, 1000] valve units");
        }
        if !(1.0..=1e3).contains(&self.gain_range) {
            return invalid("gain_range", self.gain_range, "in [1, 1000]");
        }
        if !(0.0..=1.0).contains(&self.nominal_share) {
            return invalid("nominal_share", self.nominal_share, "in [0, 1]");
        }
        if !(self.max_lift_error_mm.is_finite() && self.max_lift_error_mm > 0.0) {
            return invalid("max_lift_error_mm", self.max_lift_error_mm, "finite and > 0 mm");
        }
        if let Some(cycles) = self.cycles.filter(|c| !(1..=MAX_CYCLES).contains(c)) {
            return invalid("cycles", cycles as f64, "an integer in [1, 10000]");
        }
        if let Some(steps) = self.max_episode_steps.filter(|s| !(1..=MAX_EPISODE_STEPS).contains(s)) {
            return invalid("max_episode_steps", steps as f64, "an integer in [1, 1000000000]");
        }
        let w = self.reward;
        for (name, value) in
            [("reward.tracking", w.tracking), ("reward.effort", w.effort), ("reward.seating", w.seating)]
        {
            if !(0.0..=1e6).contains(&value) {
                return invalid(name, value, "in [0, 1e6]");
            }
        }
        if self.action_mode.has_gains()
            && !matches!(self.baseline, ControllerKind::Bif | ControllerKind::NoBif | ControllerKind::BifIlc)
        {
            return Err(Error::Config(format!(
                "action_mode {:?} schedules backstepping gains and needs baseline \"bif\", \"nobif\" or \"bif+ilc\", not \"{}\"",
                self.action_mode,
                self.baseline.name()
            )));
        }
        self.sensors.validate()?;
        self.gains.validate()?;
        self.controller_options.estimator.validate()?;
        let nominal = self.nominal_params()?;
        for (name, &[lo, hi]) in &self.randomize {
            if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi) {
                return Err(Error::Config(format!(
                    "randomize[{name:?}] = [{lo}, {hi}]: must be factors 0 < low <= high"
                )));
            }
            for factor in [lo, hi] {
                randomized(&nominal, name, factor)?;
            }
        }
        self.scenario.validate()?;
        Ok(nominal)
    }
}

/// `nominal` with parameter `name` scaled by `factor`, validated.
fn randomized(nominal: &Params, name: &str, factor: f64) -> Result<Params> {
    let mut p = *nominal;
    let value = p.get(name).ok_or_else(|| Error::UnknownParameter(name.to_string()))?;
    p.set(name, value * factor)?;
    p.validate()?;
    Ok(p)
}

/// Observation scales: every entry is divided by its scale and clipped to
/// +-[`OBS_BOUND`].
const MM: f64 = 1e-3;
const LIFT_SCALE: f64 = 10.0 * MM;
const VELOCITY_SCALE: f64 = 2.0;
const PRESSURE_SCALE: f64 = 10e6;
const COMMAND_SCALE: f64 = 10.0;
const RPM_SCALE: f64 = 1200.0;
/// Reference preview horizons \[s\].
const PREVIEW: [f64; 3] = [0.2e-3, 0.5e-3, 1.0e-3];
/// Every observation entry lies in [-OBS_BOUND, OBS_BOUND].
pub const OBS_BOUND: f32 = 10.0;

/// Names of the observation entries without gain factors, in order.
pub const OBSERVATION_NAMES: [&str; 16] = [
    "lift_error",
    "lift",
    "reference",
    "reference_0.2ms",
    "reference_0.5ms",
    "reference_1ms",
    "reference_velocity",
    "p_b",
    "p_c",
    "p_d",
    "spool",
    "baseline_command",
    "crank_sin",
    "crank_cos",
    "engine_speed",
    "target_lift",
];
/// Names of the gain-factor entries appended in gain modes.
pub const GAIN_FACTOR_NAMES: [&str; GAIN_FACTORS] = ["gain_k1", "gain_k2", "gain_kvs", "gain_kvc"];

/// Why an episode terminated.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// |lift - x_1d| exceeded `max_lift_error_mm`.
    LiftError,
    /// The simulation reported a non-finite state or command.
    NumericalFailure(String),
}

/// What one agent step produced. Reward terms are already weighted (<= 0).
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutcome {
    pub reward: f64,
    pub tracking: f64,
    pub effort: f64,
    pub seating: f64,
    pub terminated: Option<Termination>,
    pub truncated: bool,
    /// The engine cycle that completed during the step, if any.
    pub completed_cycle: Option<CycleMetrics>,
    /// True lift, untuned reference \[m\] and applied valve command at the end of the step.
    pub lift: f64,
    pub reference: f64,
    pub command: f64,
}

/// One environment: configuration, episode seed stream and the closed loop.
#[derive(Debug, Clone)]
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
        };
        task.start_episode()?;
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
            seed: sensor_seed,
            sensors: config.sensors,
            ..SimConfig::default()
        };
        ClosedLoop::new(truth, controller, schedule, sim_config)
    }

    fn obs_dim_of(config: &TaskConfig) -> usize {
        OBSERVATION_NAMES.len() + if config.action_mode.has_gains() { GAIN_FACTORS } else { 0 }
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
    /// The observation of the current state.
    pub fn observation(&self) -> &[f32] {
        &self.last_obs
    }

    /// Starts a new episode. `Some(seed)` restarts the episode seed stream;
    /// `None` continues it. The episode's scenario draw, plant randomization
    /// and sensor noise all derive from the episode seed.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<()> {
        if let Some(seed) = seed {
            self.seeds = Rng::new(seed);
        }
        self.start_episode()
    }

    fn start_episode(&mut self) -> Result<()> {
        let mut rng = Rng::new(self.seeds.next_u64());
        // Drawn only with a positive share, so that a share of 0 leaves every episode as before.
        let nominal_episode = self.config.nominal_share > 0.0 && rng.uniform() < self.config.nominal_share;
        let mut truth = self.nominal;
        if !nominal_episode {
            for (name, &[lo, hi]) in &self.config.randomize {
                truth = randomized(&truth, name, lo + (hi - lo) * rng.uniform())?;
            }
        }
        let sensor_seed = rng.next_u64();
        self.sim = Self::build(&self.config, self.nominal, truth, sensor_seed, &mut rng)?;
        self.gain_actions = [0.0; GAIN_FACTORS];
        self.readings = self.at_rest_readings();
        self.baseline_command = 0.0;
        self.steps = 0;
        self.write_observation();
        Ok(())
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
                allowed: "a vector of the action space's length",
            });
        }
        match action.iter().find(|a| !a.is_finite()) {
            Some(&value) => Err(Error::InvalidInput { name: "action", value, allowed: "finite" }),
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
        let residual = residual_action * self.config.residual_scale;
        let w = self.config.reward;
        let mut outcome = StepOutcome {
            reward: 0.0,
            tracking: 0.0,
            effort: -w.effort * residual_action * residual_action,
            seating: 0.0,
            terminated: None,
            truncated: false,
            completed_cycle: None,
            lift: self.sim.state().lift,
            reference: 0.0,
            command: 0.0,
        };
        let mut squared_error_mm = 0.0;
        let mut ticks = 0;
        let bound = self.config.max_lift_error_mm * MM;
        for _ in 0..self.config.decimation {
            let report = match self.sim.tick(residual) {
                Ok(report) => report,
                Err(e) => {
                    outcome.terminated = Some(Termination::NumericalFailure(e.to_string()));
                    break;
                }
            };
            ticks += 1;
            if let Some(recorder) = recorder.as_deref_mut() {
                recorder.record(&report);
            }
            let error = report.state.lift - report.reference;
            squared_error_mm += (error / MM) * (error / MM);
            if let Some(v) = report.landing {
                outcome.seating -= w.seating * v * v;
            }
            self.readings = report.readings;
            self.baseline_command = report.baseline_command;
            (outcome.lift, outcome.reference, outcome.command) = (report.state.lift, report.reference, report.command);
            if let Some(cycle) = report.completed_cycle {
                outcome.completed_cycle = Some(cycle);
            }
            if error.abs() > bound {
                outcome.terminated = Some(Termination::LiftError);
                break;
            }
        }
        outcome.tracking = -w.tracking * squared_error_mm / f64::from(ticks.max(1));
        outcome.reward = outcome.tracking + outcome.effort + outcome.seating;
        if !outcome.reward.is_finite() {
            // Finite states can still square to an overflow (a landing at 1e160 m/s):
            // the episode ends as a numerical failure with the most negative finite reward.
            if outcome.terminated.is_none() {
                let message = format!("non-finite reward {} at tick {}", outcome.reward, self.sim.ticks());
                outcome.terminated = Some(Termination::NumericalFailure(message));
            }
            for term in [&mut outcome.tracking, &mut outcome.effort, &mut outcome.seating] {
                if !term.is_finite() {
                    *term = -f64::MAX;
                }
            }
            outcome.reward = -f64::MAX;
        }
        self.steps += 1;
        let cycles_done = self.sim.schedule().cycle_at(self.sim.time()).index;
        // The step limit truncates like Gymnasium's TimeLimit (also on a terminating step).
        outcome.truncated = (outcome.terminated.is_none() && cycles_done >= self.cycles)
            || self.config.max_episode_steps.is_some_and(|m| self.steps >= m);
        if !matches!(outcome.terminated, Some(Termination::NumericalFailure(_))) {
            self.write_observation();
        }
        Ok(outcome)
    }

    /// Sets the controller's gains from the held gain actions.
    fn apply_gains(&mut self) -> Result<()> {
        let (Some(base), Some(controller)) = (self.base_gains, self.sim.controller_mut().as_backstepping_mut()) else {
            return Ok(());
        };
        let f = self.gain_actions.map(|a| self.config.gain_range.powf(a));
        let gains = BacksteppingGains {
            k1: base.k1 * f[0],
            k2s1: base.k2s1 * f[1],
            k2s2: base.k2s2 * f[1],
            kvs1: base.kvs1 * f[2],
            kvs2: base.kvs2 * f[2],
            kvc: base.kvc * f[3],
            ..base
        };
        controller.set_gains(gains)
    }

    /// The observation at the instant of the last readings (the start of the
    /// last tick; the baseline command was computed from those readings).
    fn write_observation(&mut self) {
        let dt = self.sim.params().control_period();
        let t = if self.sim.ticks() == 0 { 0.0 } else { self.sim.time() - dt };
        let schedule = self.sim.schedule();
        let now = schedule.sample(t);
        let cycle = schedule.cycle_at(t);
        let phase = cycle.crank_angle(t).to_radians() / 2.0; // 720 deg CA -> one turn
        let r = self.readings;
        let [p0, p1, p2] = PREVIEW.map(|h| schedule.sample(t + h).lift / LIFT_SCALE);
        let values = [
            (r.lift - now.lift) / MM,
            r.lift / LIFT_SCALE,
            now.lift / LIFT_SCALE,
            p0,
            p1,
            p2,
            now.velocity / VELOCITY_SCALE,
            r.p_b / PRESSURE_SCALE,
            r.p_c / PRESSURE_SCALE,
            r.p_d / PRESSURE_SCALE,
            r.spool / COMMAND_SCALE,
            self.baseline_command / COMMAND_SCALE,
            phase.sin(),
            phase.cos(),
            cycle.spec.rpm / RPM_SCALE,
            cycle.spec.max_lift / LIFT_SCALE,
        ];
        let gains = self.gain_actions;
        let extra: &[f64] = if self.config.action_mode.has_gains() { &gains } else { &[] };
        for (o, v) in self.last_obs.iter_mut().zip(values.iter().chain(extra)) {
            // A non-finite reading cannot reach the agent: it maps to the bound.
            let v = if v.is_nan() { f64::from(OBS_BOUND) } else { *v };
            *o = (v as f32).clamp(-OBS_BOUND, OBS_BOUND);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(config: TaskConfig) -> Task {
        Task::new(config).unwrap()
    }

    #[test]
    fn same_seed_same_episode_and_continued_seeds_differ() {
        let config = TaskConfig { scenario: Scenario::random(), ..TaskConfig::default() };
        let mut a = task(config.clone());
        let mut b = task(config);
        a.reset(Some(7)).unwrap();
        b.reset(Some(7)).unwrap();
        for i in 0..50 {
            let action = [((i as f64) * 0.37).sin()];
            assert_eq!(a.step(&action).unwrap(), b.step(&action).unwrap());
            assert_eq!(a.observation(), b.observation());
        }
        a.reset(None).unwrap();
        let first = a.sim().schedule().cycles()[0];
        a.reset(Some(7)).unwrap();
        a.reset(None).unwrap();
        assert_eq!(a.sim().schedule().cycles()[0], first, "the seed stream restarts with the seed");
        b.reset(Some(8)).unwrap();
        assert_ne!(b.sim().schedule().cycles()[0], first);
    }

    #[test]
    fn zero_residual_reproduces_the_baseline_and_episodes_truncate_after_the_cycles() {
        let mut t = task(TaskConfig { cycles: Some(1), ..TaskConfig::default() });
        let mut steps = 0;
        let outcome = loop {
            let o = t.step(&[0.0]).unwrap();
            steps += 1;
            if o.truncated || o.terminated.is_some() {
                break o;
            }
        };
        // 1200 r/min: 0.1 s per cycle = 5000 ticks = 500 steps of 10 ticks.
        assert_eq!(steps, 500);
        assert!(outcome.terminated.is_none());
        let cycle = outcome.completed_cycle.expect("the cycle completes on the last step");
        let mut reference = ClosedLoop::new(
            Params::default(),
            AnyController::new(ControllerKind::Bif, Params::default(), &ControllerGains::matched()).unwrap(),
            LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap(),
            SimConfig { seed: t.sim().config().seed, ..SimConfig::default() },
        )
        .unwrap();
        assert_eq!(reference.run_cycles(1, None).unwrap()[0], cycle);
    }

    #[test]
    fn the_integral_flow_error_measures_the_valve_against_the_command_sent_residual_included() {
        // During the open phase of a cycle, a constant residual must not be
        // integrated by e_f as valve error (which would make x_vc cancel it).
        let max_abs_ef = |residual: f64| {
            let mut t = task(TaskConfig { cycles: Some(1), ..TaskConfig::default() });
            (0..300)
                .map(|_| {
                    t.step(&[residual]).unwrap();
                    t.sim().controller().as_backstepping().unwrap().integral_flow_error().abs()
                })
                .fold(0.0, f64::max)
        };
        let (without, with) = (max_abs_ef(0.0), max_abs_ef(0.5));
        // Integrated as valve error, the residual would add its own flow over
        // the 3000 ticks: 0.5 opening units at the mean valve flow gain.
        let p = Params::default();
        let flow_per_unit = crate::physics::plant::Model::new(p).unwrap().valve_flow_per_opening(0.5 * (p.p_h - p.p_l));
        let as_error = 0.5 * flow_per_unit * 3000.0 * p.control_period() / 1e-6;
        assert!(
            with - without < 0.5 * as_error,
            "e_f {with} cm^3 with a residual, {without} without, {as_error} if integrated"
        );
    }

    #[test]
    fn a_chattering_limit_cycle_ends_the_episode_cleanly_with_its_reason() {
        // The printed gains on the real valve: a limit cycle between full
        // opening and full drain that overshoots the lift-error bound.
        let config = TaskConfig { gains: ControllerGains::printed(), max_lift_error_mm: 3.0, ..TaskConfig::default() };
        let mut t = task(config);
        let outcome = (0..1000).map(|_| t.step(&[0.0]).unwrap()).find(|o| o.terminated.is_some() || o.truncated);
        assert_eq!(outcome.and_then(|o| o.terminated), Some(Termination::LiftError));
        assert!(t.observation().iter().all(|v| v.is_finite() && v.abs() <= OBS_BOUND));
    }

    #[test]
    fn pure_rl_with_no_action_terminates_on_the_lift_error_bound() {
        let mut t =
            task(TaskConfig { baseline: ControllerKind::None, max_lift_error_mm: 2.0, ..TaskConfig::default() });
        let outcome = (0..1000).map(|_| t.step(&[0.0]).unwrap()).find(|o| o.terminated.is_some()).unwrap();
        assert_eq!(outcome.terminated, Some(Termination::LiftError));
        assert!((outcome.reference - outcome.lift) > 2e-3);
        assert!(t.observation().iter().all(|v| v.is_finite() && v.abs() <= OBS_BOUND));
    }

    #[test]
    fn gain_actions_scale_the_baseline_gains() {
        let mut t = task(TaskConfig { action_mode: ActionMode::Gains, ..TaskConfig::default() });
        t.step(&[1.0, -1.0, 0.0, 0.5]).unwrap();
        let gains = *t.sim().controller().as_backstepping().unwrap().gains();
        let table = ControllerGains::matched().bif;
        assert_eq!(gains.k1, table.k1 * 2.0);
        assert_eq!((gains.k2s1, gains.k2s2), (table.k2s1 * 0.5, table.k2s2 * 0.5));
        assert_eq!(gains.kvs1, table.kvs1);
        assert_eq!(gains.kvc, table.kvc * 2f64.sqrt());
        assert_eq!(&t.observation()[16..], &[1.0, -1.0, 0.0, 0.5]);
        let wrong =
            TaskConfig { action_mode: ActionMode::Gains, baseline: ControllerKind::Pid, ..TaskConfig::default() };
        assert!(matches!(Task::new(wrong), Err(Error::Config(_))));
    }

    #[test]
    fn bad_actions_and_configs_are_rejected_by_name() {
        let mut t = task(TaskConfig::default());
        let before = t.observation().to_vec();
        assert!(matches!(t.step(&[f64::NAN]), Err(Error::InvalidInput { name: "action", .. })));
        assert!(matches!(t.step(&[0.0, 0.0]), Err(Error::InvalidInput { name: "action", .. })));
        assert_eq!(t.observation(), &before[..]);
        let mut config = TaskConfig::default();
        config.randomize.insert("nonsense".into(), [0.9, 1.1]);
        assert!(matches!(Task::new(config), Err(Error::UnknownParameter(_))));
        let mut config = TaskConfig::default();
        config.randomize.insert("m".into(), [-1.0, 1.1]);
        assert!(matches!(Task::new(config), Err(Error::Config(_))));
        let mut config = TaskConfig::default();
        config.params.insert("m".into(), -1.0);
        assert!(matches!(Task::new(config), Err(Error::InvalidParameter { field: "m", .. })));
        assert!(
            matches!(TaskConfig::from_json(r#"{"decimaton": 3}"#), Err(Error::Config(m)) if m.contains("decimaton"))
        );
    }

    #[test]
    fn everything_that_sizes_a_loop_or_a_buffer_is_bounded_by_name() {
        let rejected = |config: TaskConfig, name: &str, limit: String| match Task::new(config) {
            Err(Error::InvalidInput { name: got, allowed, .. }) => {
                assert_eq!(got, name);
                assert!(allowed.contains(&limit), "{name}: {allowed:?} should name {limit}");
            }
            other => panic!("{name}: expected InvalidInput, got {other:?}"),
        };
        let base = TaskConfig::default;
        for decimation in [0, MAX_DECIMATION + 1, u64::MAX] {
            rejected(TaskConfig { decimation, ..base() }, "decimation", MAX_DECIMATION.to_string());
        }
        for substeps in [0, MAX_SUBSTEPS + 1, usize::MAX] {
            rejected(TaskConfig { substeps, ..base() }, "substeps", MAX_SUBSTEPS.to_string());
        }
        for cycles in [0, MAX_CYCLES + 1, u64::MAX] {
            rejected(TaskConfig { cycles: Some(cycles), ..base() }, "cycles", MAX_CYCLES.to_string());
        }
        for steps in [0, MAX_EPISODE_STEPS + 1] {
            let config = TaskConfig { max_episode_steps: Some(steps), ..base() };
            rejected(config, "max_episode_steps", MAX_EPISODE_STEPS.to_string());
        }
        let cycles = vec![CycleSpec::paper(1200.0, 0.01); MAX_SCHEDULE_CYCLES + 1];
        let config = TaskConfig { scenario: Scenario::Schedule { cycles }, ..base() };
        rejected(config, "scenario.cycles", MAX_SCHEDULE_CYCLES.to_string());
        for rpm in [RPM_RANGE[0] * 0.99, RPM_RANGE[1] * 1.01, 1e-300, f64::NAN] {
            let limit = format!("[{}, {}]", RPM_RANGE[0], RPM_RANGE[1]);
            rejected(TaskConfig { scenario: Scenario::Steady { rpm, lift_mm: 8.0 }, ..base() }, "scenario.rpm", limit);
            let random = Scenario::Random { rpm: [120.0, rpm], lift_mm: [5.0, 12.0], duration_deg: [220.0, 300.0] };
            let limit = format!("[{}, {}]", RPM_RANGE[0], RPM_RANGE[1]);
            rejected(TaskConfig { scenario: random, ..base() }, "scenario.rpm", limit);
        }
        // The largest of each is accepted and steps.
        let cycles = vec![CycleSpec::paper(RPM_RANGE[1], 0.01); MAX_SCHEDULE_CYCLES];
        let config = TaskConfig {
            decimation: MAX_DECIMATION,
            cycles: Some(MAX_CYCLES),
            max_episode_steps: Some(MAX_EPISODE_STEPS),
            scenario: Scenario::Schedule { cycles },
            ..base()
        };
        let mut t = task(config);
        assert!(t.observation().iter().all(|v| v.is_finite()));
        t.step(&[0.0]).unwrap();
        let slowest = Scenario::Steady { rpm: RPM_RANGE[0], lift_mm: 8.0 };
        task(TaskConfig { substeps: MAX_SUBSTEPS, scenario: slowest, ..base() }).step(&[0.0]).unwrap();
    }

    #[test]
    fn randomization_draws_a_true_plant_per_episode_and_keeps_the_nominal_controller() {
        let mut config = TaskConfig::default();
        config.randomize.insert("m".into(), [0.8, 1.2]);
        let mut t = task(config);
        let mut masses = Vec::new();
        for seed in 0..5 {
            t.reset(Some(seed)).unwrap();
            masses.push(t.sim().params().m);
            assert_eq!(t.sim().controller().as_backstepping().unwrap().nominal().m, Params::default().m);
        }
        let m0 = Params::default().m;
        assert!(masses.iter().all(|&m| (0.8 * m0..=1.2 * m0).contains(&m)));
        assert!(masses.windows(2).all(|w| w[0] != w[1]));
    }

    #[test]
    fn a_nominal_share_of_episodes_keeps_the_nominal_plant_reproducibly() {
        let masses = |nominal_share: f64| {
            let mut config = TaskConfig { nominal_share, ..TaskConfig::default() };
            config.randomize.insert("m".into(), [0.8, 1.2]);
            let mut t = task(config);
            t.reset(Some(3)).unwrap();
            (0..200)
                .map(|_| {
                    t.reset(None).unwrap();
                    t.sim().params().m
                })
                .collect::<Vec<_>>()
        };
        let m0 = Params::default().m;
        let nominal = |ms: &[f64]| ms.iter().filter(|&&m| m == m0).count();
        let half = masses(0.5);
        assert_eq!(half, masses(0.5), "the same seed draws the same episodes");
        assert!((70..=130).contains(&nominal(&half)), "{} of 200 episodes nominal", nominal(&half));
        assert!(half.iter().all(|&m| (0.8 * m0..=1.2 * m0).contains(&m)));
        assert_eq!(nominal(&masses(0.0)), 0);
        assert_eq!(nominal(&masses(1.0)), 200);
        for share in [-0.1, 1.5, f64::NAN] {
            let config = TaskConfig { nominal_share: share, ..TaskConfig::default() };
            assert!(matches!(Task::new(config), Err(Error::InvalidInput { name: "nominal_share", .. })));
        }
    }
}
