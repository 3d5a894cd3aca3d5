//! What defines a task: the action, the baseline, the scenario, the
//! randomization, sensors, reward weights and limits, with their validation.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::randomization::{check_corners, randomized};
use super::reward::{RewardWeights, TrackingNormalization, DEFAULT_LANDING_SPEED_LIMIT};
use super::scenario::Scenario;
use crate::closed_loop::metrics::{ValveEventSpec, DEFAULT_LATE_CLOSING_LIMIT_DEG};
use crate::closed_loop::sim::{DEFAULT_SUBSTEPS, MAX_SUBSTEPS};
use crate::control::{BacksteppingGains, ControllerGains, ControllerKind, ControllerOptions};
use crate::error::{Error, Result};
use crate::physics::ode::Method;
use crate::physics::params::Params;
use crate::physics::sensors::SensorConfig;
use crate::reference::CYCLE_DEG;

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
    pub(super) fn has_residual(self) -> bool {
        self != Self::Gains
    }
    pub(super) fn has_gains(self) -> bool {
        self != Self::Residual
    }
    /// Length of the action vector.
    pub fn action_dim(self) -> usize {
        usize::from(self.has_residual()) + if self.has_gains() { GAIN_FACTORS } else { 0 }
    }
}

/// Which entries the observation holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ObservationSet {
    /// [`OBSERVATION_NAMES`](super::OBSERVATION_NAMES) (`-v0` to `-v2`).
    #[default]
    #[serde(rename = "readings")]
    Readings,
    /// [`OBSERVATION_NAMES`](super::OBSERVATION_NAMES) then [`EXTENDED_OBSERVATION_NAMES`](super::EXTENDED_OBSERVATION_NAMES) (`-v3`).
    #[serde(rename = "extended")]
    Extended,
}

impl ObservationSet {
    pub(super) fn is_readings(&self) -> bool {
        *self == Self::Readings
    }
}

/// Number of schedulable gain factors (k_1, k_2, k_vs, k_vc).
pub const GAIN_FACTORS: usize = 4;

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
    /// How the tracking term counts a step (default per step, as released);
    /// left out when it is the default, as `controller_options`.
    #[serde(skip_serializing_if = "TrackingNormalization::is_per_step")]
    pub tracking_normalization: TrackingNormalization,
    /// Landing speed above which a landing costs its excess in the step's
    /// `cost` \[m/s\], in [0, 100] (default [`DEFAULT_LANDING_SPEED_LIMIT`]);
    /// left out when it is the default.
    #[serde(skip_serializing_if = "is_default_landing_limit")]
    pub landing_speed_limit: f64,
    /// Late closing above which a cycle fails its spec (`info["cycle"]`'s
    /// `spec_met`) \[deg CA\], in [0, 720] (default
    /// [`DEFAULT_LATE_CLOSING_LIMIT_DEG`]); left out when it is the default.
    #[serde(skip_serializing_if = "is_default_late_closing_limit")]
    pub late_closing_limit_deg: f64,
    /// Cost per deg CA that the valve spends off its seat beyond
    /// `late_closing_limit_deg` after the reference closed, in [0, 1e6]
    /// (default 0: the cost is the landing cost alone); left out when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub late_closing_cost_weight: f64,
    /// The observation's entries (default `readings`, as before `-v3`); left
    /// out when it is the default.
    #[serde(skip_serializing_if = "ObservationSet::is_readings")]
    pub observation: ObservationSet,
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
            tracking_normalization: TrackingNormalization::PerStep,
            landing_speed_limit: DEFAULT_LANDING_SPEED_LIMIT,
            late_closing_limit_deg: DEFAULT_LATE_CLOSING_LIMIT_DEG,
            late_closing_cost_weight: 0.0,
            observation: ObservationSet::Readings,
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
        serde_json::from_str(text).map_err(|e| Error::ConfigSyntax { message: e.to_string() })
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
    pub(super) fn validate(&self) -> Result<Params> {
        use crate::error::{closed_range, count_range};
        // Counts in [1, max] and reals in [low, high], each text built from the bounds checked.
        let count = |name: &'static str, value: u64, max: u64| {
            if (1..=max).contains(&value) {
                Ok(())
            } else {
                Err(Error::InvalidInput { name, value: value as f64, allowed: count_range(max) })
            }
        };
        let real = |name: &'static str, value: f64, [low, high]: [f64; 2], unit: &str| {
            if (low..=high).contains(&value) {
                Ok(())
            } else {
                Err(Error::InvalidInput { name, value, allowed: closed_range(low, high, unit) })
            }
        };
        count("decimation", self.decimation, MAX_DECIMATION)?;
        count("substeps", self.substeps as u64, MAX_SUBSTEPS as u64)?;
        real("residual_scale", self.residual_scale, [0.0, 1e3], "valve units")?;
        real("gain_range", self.gain_range, [1.0, 1e3], "")?;
        real("nominal_share", self.nominal_share, [0.0, 1.0], "")?;
        if !(self.max_lift_error_mm.is_finite() && self.max_lift_error_mm > 0.0) {
            return Err(Error::InvalidInput {
                name: "max_lift_error_mm",
                value: self.max_lift_error_mm,
                allowed: "finite and > 0 mm".into(),
            });
        }
        if let Some(cycles) = self.cycles {
            count("cycles", cycles, MAX_CYCLES)?;
        }
        if let Some(steps) = self.max_episode_steps {
            count("max_episode_steps", steps, MAX_EPISODE_STEPS)?;
        }
        real("landing_speed_limit", self.landing_speed_limit, [0.0, 100.0], "m/s")?;
        real("late_closing_limit_deg", self.late_closing_limit_deg, [0.0, CYCLE_DEG], "deg CA")?;
        real("late_closing_cost_weight", self.late_closing_cost_weight, [0.0, 1e6], "per deg CA")?;
        let w = self.reward;
        for (name, value) in [
            ("reward_weights.tracking", w.tracking),
            ("reward_weights.effort", w.effort),
            ("reward_weights.landing", w.landing),
            ("reward_weights.closing", w.closing),
            ("reward_weights.failure_penalty", w.failure_penalty),
        ] {
            real(name, value, [0.0, 1e6], "")?;
        }
        if self.action_mode.has_gains()
            && !matches!(self.baseline, ControllerKind::Bif | ControllerKind::NoBif | ControllerKind::BifIlc)
        {
            return Err(Error::IncompatibleOptions {
                fields: &["action_mode", "baseline"],
                reason: format!(
                    "action_mode {:?} schedules backstepping gains and needs baseline \"bif\", \"nobif\" or \"bif+ilc\", not \"{}\"",
                    self.action_mode,
                    self.baseline.name()
                ),
            });
        }
        if self.action_mode.has_gains() {
            // The held gain actions reach the factors gain_range^+-1: both
            // ends must give valid gains, so that no step can fail on them.
            for base in [self.gains.bif, self.gains.nobif] {
                for factor in [self.gain_range, self.gain_range.recip()] {
                    scaled_gains(&base, [factor; GAIN_FACTORS]).validate()?;
                }
            }
        }
        self.sensors.validate()?;
        self.gains.validate()?;
        // The learning law too, not only when a BIF+ILC loop is built: a
        // resolved configuration crosses into Python, where a NaN could not survive.
        self.controller_options.validate()?;
        let nominal = self.nominal_params()?;
        for (name, &[low, high]) in &self.randomize {
            if !(low.is_finite() && high.is_finite() && 0.0 < low && low <= high) {
                return Err(Error::InvalidRange { field: name.clone(), low, high, allowed: "factors 0 < low <= high" });
            }
            for factor in [low, high] {
                randomized(&nominal, [(name.as_str(), factor)])?;
            }
        }
        check_corners(&nominal, &self.randomize)?;
        self.scenario.validate()?;
        Ok(nominal)
    }
}

fn is_default_landing_limit(limit: &f64) -> bool {
    *limit == DEFAULT_LANDING_SPEED_LIMIT
}

fn is_zero(value: &f64) -> bool {
    *value == 0.0
}

fn is_default_late_closing_limit(limit: &f64) -> bool {
    *limit == DEFAULT_LATE_CLOSING_LIMIT_DEG
}

impl TaskConfig {
    /// The valve-event spec each cycle is judged by.
    pub fn spec(&self) -> ValveEventSpec {
        ValveEventSpec {
            landing_speed_limit: self.landing_speed_limit,
            late_closing_limit_deg: self.late_closing_limit_deg,
        }
    }
}

/// `base` with the gain factors `f` on k_1, k_2 (k_2s1, k_2s2), k_vs (k_vs1,
/// k_vs2) and k_vc.
pub(super) fn scaled_gains(base: &BacksteppingGains, f: [f64; GAIN_FACTORS]) -> BacksteppingGains {
    BacksteppingGains {
        k1: base.k1 * f[0],
        k2s1: base.k2s1 * f[1],
        k2s2: base.k2s2 * f[1],
        kvs1: base.kvs1 * f[2],
        kvs2: base.kvs2 * f[2],
        kvc: base.kvc * f[3],
        ..*base
    }
}
