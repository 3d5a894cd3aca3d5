//! The environment's keyword arguments, as a user passes them to
//! `gymnasium.make`: their names, types and defaults are defined here, once,
//! and [`TaskArgs::resolve`] turns them into the [`TaskConfig`] that a task
//! runs (shipped valve and gain files read, names looked up). The binding
//! deserializes the Python keyword arguments straight into this type; Python
//! keeps only the renamed-argument shims and path handling.

use std::collections::BTreeMap;

use std::fmt;

use serde::de::value::{MapAccessDeserializer, SeqAccessDeserializer};
use serde::de::{self, IntoDeserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};

use super::config::{ActionMode, ObservationSet, TaskConfig};
use super::reward::{RewardWeights, TrackingNormalization};
use super::scenario::Scenario;
use crate::control::{
    ControllerGains, ControllerKind, ControllerOptions, EstimatorConfig, EstimatorKind, GainSet, IlcLaw, IlcLawKind,
};
use crate::error::{Error, Result};
use crate::physics::ode::Method;
use crate::physics::params::{Params, FIELDS};
use crate::physics::rng::Rng;
use crate::physics::sensors::{Channel, SensorConfig};
use crate::reference::CycleSpec;

/// The keyword arguments of the environments (`fvvha_gym.ValveLiftEnv`):
/// one field per argument, with its default; unknown names are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskArgs {
    /// What the action acts on: "residual", "gains" or "residual+gains".
    pub action_mode: ActionMode,
    /// The analytic controller under the agent.
    pub baseline: ControllerKind,
    /// Control ticks (20 us) per agent step.
    pub decimation: u64,
    /// Valve units of a residual action of 1.
    pub residual_scale: f64,
    /// Gain factors span [1/gain_range, gain_range].
    pub gain_range: f64,
    /// A named scenario, or a list of cycles.
    pub scenario: ScenarioArg,
    /// Engine speed of the steady scenario \[r/min\].
    pub engine_speed_rpm: f64,
    /// Maximum lift of the steady scenario \[mm\].
    pub lift_mm: f64,
    /// Engine cycles per episode (None: the scenario's).
    pub cycles: Option<u64>,
    /// True-plant factor ranges [low, high] per parameter name (None: none).
    #[serde(deserialize_with = "null_is_default")]
    pub randomize: BTreeMap<String, [f64; 2]>,
    /// Share of episodes, in [0, 1], that keep the nominal true plant.
    pub nominal_share: f64,
    /// None (ideal sensors), a sensor set or file, or noise per channel.
    pub sensor_noise: Option<SensorNoiseArg>,
    /// What the analytic controllers read: a kind, or its full settings.
    pub estimator: EstimatorArg,
    /// BIF's and noBIF's seat logic.
    pub seat_logic: bool,
    /// BIF+ILC's learning law: a kind ("p-type", "norm-optimal"), or its full settings.
    pub ilc_law: IlcLawArg,
    /// Weights of the reward terms (None: the defaults).
    #[serde(deserialize_with = "null_is_default")]
    pub reward_weights: RewardWeights,
    /// Nominal parameters over the valve file's: a parameter file or name -> value.
    pub params: Option<ParamsArg>,
    /// The shipped valve file under the parameters.
    pub valve: Valve,
    /// A shipped gain set ("matched", "noise-matched", "printed") or a gain file.
    pub gains: String,
    /// Termination bound on |lift - x_1d| \[mm\].
    pub max_lift_error_mm: f64,
    /// The plant's integrator.
    pub integrator: Method,
    /// Integrator substeps per control tick.
    pub substeps: usize,
    /// Agent steps after which an episode is truncated (None: no limit).
    pub max_episode_steps: Option<u64>,
    /// How the tracking term counts a step.
    pub tracking_normalization: TrackingNormalization,
    /// Landing speed above which a landing costs its excess \[m/s\].
    pub landing_speed_limit: f64,
    /// Late closing above which a cycle fails its spec \[deg CA\].
    pub late_closing_limit_deg: f64,
    /// Cost per deg CA off the seat beyond the late-closing limit.
    pub late_closing_cost_weight: f64,
    /// The observation's entries: "readings" or "extended".
    pub observation: ObservationSet,
}

/// None reads as the default of the field's type.
fn null_is_default<'de, D: Deserializer<'de>, T: Deserialize<'de> + Default>(
    deserializer: D,
) -> std::result::Result<T, D::Error> {
    Option::<T>::deserialize(deserializer).map(Option::unwrap_or_default)
}

/// The scenario argument: a name, or an explicit list of cycles.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum ScenarioArg {
    Named(ScenarioName),
    Cycles(Vec<CycleArg>),
}

/// The named scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ScenarioName {
    /// One engine speed and lift: `engine_speed_rpm`, `lift_mm`.
    Steady,
    /// The paper's random ranges ([`Scenario::random`]).
    Random,
    /// Paper case 3.
    TransientLift,
    /// Paper case 4.
    TransientSpeed,
}

/// One cycle of a listed scenario; the shape defaults to the paper's
/// ([`CycleSpec::paper`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CycleArg {
    /// Engine speed \[r/min\].
    pub rpm: f64,
    /// Maximum lift \[mm\].
    pub lift_mm: f64,
    /// Crank angle of the start of opening \[deg CA\].
    #[serde(default)]
    pub open_angle_deg: Option<f64>,
    /// Opening duration \[deg CA\].
    #[serde(default)]
    pub duration_deg: Option<f64>,
    /// Length of each ramp \[deg CA\].
    #[serde(default)]
    pub ramp_deg: Option<f64>,
}

/// The sensor argument: a set name or file, or noise per channel.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum SensorNoiseArg {
    /// "ideal", "default" or a sensor file.
    Named(String),
    /// Per channel, a noise std in the channel's SI unit or its full settings.
    Channels(BTreeMap<SensorChannel, ChannelArg>),
}

/// The sensor channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorChannel {
    Lift,
    PB,
    PC,
    PD,
    Spool,
}

/// One channel's noise: its std alone, or its settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum ChannelArg {
    NoiseStd(f64),
    Settings(Channel),
}

/// The estimator argument: a kind with its default settings, or the settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum EstimatorArg {
    Kind(EstimatorKind),
    Settings(EstimatorConfig),
}

/// The learning-law argument: a kind with its default settings, or the settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum IlcLawArg {
    Kind(IlcLawKind),
    Settings(IlcLaw),
}

impl Default for IlcLawArg {
    fn default() -> Self {
        Self::Kind(IlcLawKind::PType)
    }
}

/// The parameter argument: a parameter file (TOML, or JSON for `.json`) or name -> value.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum ParamsArg {
    File(String),
    Values(BTreeMap<String, f64>),
}

/// The shipped valve files (`crates/plant/params/<name>-valve.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Valve {
    /// 0.3 ms dead time, 200 Hz spool.
    #[default]
    Default,
    /// No dead time, 40 kHz spool.
    Ideal,
    /// 0.5 ms, 150 Hz.
    Slow,
    /// 0.2 ms, 300 Hz.
    Fast,
}

impl Valve {
    /// The name of its parameter and gain files.
    pub fn file_stem(self) -> &'static str {
        match self {
            Self::Default => "default-valve",
            Self::Ideal => "ideal-valve",
            Self::Slow => "slow-valve",
            Self::Fast => "fast-valve",
        }
    }
}

impl Default for TaskArgs {
    /// The defaults of [`TaskConfig::default`], as arguments.
    fn default() -> Self {
        let config = TaskConfig::default();
        let Scenario::Steady { rpm, lift_mm } = config.scenario else { unreachable!("the default scenario is steady") };
        Self {
            action_mode: config.action_mode,
            baseline: config.baseline,
            decimation: config.decimation,
            residual_scale: config.residual_scale,
            gain_range: config.gain_range,
            scenario: ScenarioArg::Named(ScenarioName::Steady),
            engine_speed_rpm: rpm,
            lift_mm,
            cycles: config.cycles,
            randomize: config.randomize,
            nominal_share: config.nominal_share,
            sensor_noise: None,
            estimator: EstimatorArg::Settings(config.controller_options.estimator),
            seat_logic: config.controller_options.seat_logic,
            ilc_law: IlcLawArg::Settings(config.controller_options.ilc_law),
            reward_weights: config.reward,
            params: None,
            valve: Valve::Default,
            gains: GainSet::Matched.name().to_string(),
            max_lift_error_mm: config.max_lift_error_mm,
            integrator: config.method,
            substeps: config.substeps,
            max_episode_steps: config.max_episode_steps,
            tracking_normalization: config.tracking_normalization,
            landing_speed_limit: config.landing_speed_limit,
            late_closing_limit_deg: config.late_closing_limit_deg,
            late_closing_cost_weight: config.late_closing_cost_weight,
            observation: config.observation,
        }
    }
}

impl TaskArgs {
    /// Every nominal parameter by name: the `valve` file's, under `params`, validated.
    pub fn resolve_params(&self) -> Result<BTreeMap<String, f64>> {
        resolve_params(self.params.as_ref(), self.valve)
    }

    /// The gains of every analytic controller: the shipped set `gains` for
    /// `valve`, or a gain file.
    pub fn resolve_gains(&self) -> Result<ControllerGains> {
        resolve_gains(&self.gains, self.valve)
    }

    /// The task configuration of these arguments, with the valve's parameter
    /// file, the gain set and the sensors read; validated as [`Task::new`](super::Task::new) does.
    pub fn resolve(self) -> Result<TaskConfig> {
        let config = TaskConfig {
            action_mode: self.action_mode,
            baseline: self.baseline,
            gains: resolve_gains(&self.gains, self.valve)?,
            decimation: self.decimation,
            residual_scale: self.residual_scale,
            gain_range: self.gain_range,
            scenario: resolve_scenario(&self.scenario, self.engine_speed_rpm, self.lift_mm)?,
            cycles: self.cycles,
            max_episode_steps: self.max_episode_steps,
            randomize: self.randomize,
            nominal_share: self.nominal_share,
            sensors: resolve_sensors(self.sensor_noise.as_ref())?,
            controller_options: ControllerOptions {
                estimator: match self.estimator {
                    EstimatorArg::Kind(kind) => EstimatorConfig::of(kind),
                    EstimatorArg::Settings(settings) => settings,
                },
                seat_logic: self.seat_logic,
                ilc_law: match self.ilc_law {
                    IlcLawArg::Kind(kind) => IlcLaw::of(kind),
                    IlcLawArg::Settings(settings) => settings,
                },
            },
            reward: self.reward_weights,
            tracking_normalization: self.tracking_normalization,
            landing_speed_limit: self.landing_speed_limit,
            late_closing_limit_deg: self.late_closing_limit_deg,
            late_closing_cost_weight: self.late_closing_cost_weight,
            observation: self.observation,
            params: resolve_params(self.params.as_ref(), self.valve)?,
            max_lift_error_mm: self.max_lift_error_mm,
            method: self.integrator,
            substeps: self.substeps,
        };
        config.validate()?;
        Ok(config)
    }
}

/// Every parameter by name: the valve file's, under `params`, validated.
fn resolve_params(params: Option<&ParamsArg>, valve: Valve) -> Result<BTreeMap<String, f64>> {
    let base = Params::preset(valve.file_stem())?;
    let params = match params {
        None => base,
        Some(ParamsArg::File(path)) => Params::load_over(&base, path)?,
        Some(ParamsArg::Values(values)) => {
            let mut params = base;
            for (name, &value) in values {
                params.set(name, value)?;
            }
            params.validate()?;
            params
        }
    };
    Ok(FIELDS.iter().map(|f| f.name.to_string()).zip(params.values()).collect())
}

/// A shipped gain set for `valve`, or a gain file.
fn resolve_gains(gains: &str, valve: Valve) -> Result<ControllerGains> {
    match gains.parse::<GainSet>() {
        Ok(set) => ControllerGains::shipped(set, valve.file_stem()),
        Err(_) if std::path::Path::new(gains).is_file() => ControllerGains::load(gains),
        Err(_) => Err(Error::InvalidChoice {
            name: "gains",
            value: gains.to_string(),
            allowed: "one of \"matched\", \"noise-matched\", \"printed\" or a gain file (TOML)",
        }),
    }
}

fn resolve_sensors(sensors: Option<&SensorNoiseArg>) -> Result<SensorConfig> {
    let Some(sensors) = sensors else { return Ok(SensorConfig::default()) };
    let channels = match sensors {
        SensorNoiseArg::Named(spec) => return SensorConfig::resolve(spec),
        SensorNoiseArg::Channels(channels) => channels,
    };
    let mut config = SensorConfig::default();
    for (&channel, &arg) in channels {
        let slot = match channel {
            SensorChannel::Lift => &mut config.lift,
            SensorChannel::PB => &mut config.p_b,
            SensorChannel::PC => &mut config.p_c,
            SensorChannel::PD => &mut config.p_d,
            SensorChannel::Spool => &mut config.spool,
        };
        *slot = match arg {
            ChannelArg::NoiseStd(noise_std) => Channel { noise_std, ..Channel::default() },
            ChannelArg::Settings(settings) => settings,
        };
    }
    Ok(config)
}

fn resolve_scenario(scenario: &ScenarioArg, engine_speed_rpm: f64, lift_mm: f64) -> Result<Scenario> {
    Ok(match scenario {
        ScenarioArg::Named(ScenarioName::Steady) => steady(engine_speed_rpm, lift_mm)?,
        ScenarioArg::Named(ScenarioName::Random) => Scenario::random(),
        ScenarioArg::Named(ScenarioName::TransientLift) => Scenario::TransientLift,
        ScenarioArg::Named(ScenarioName::TransientSpeed) => Scenario::TransientSpeed,
        ScenarioArg::Cycles(cycles) if cycles.is_empty() => {
            return Err(Error::InvalidChoice {
                name: "scenario",
                value: "[]".into(),
                allowed: "a named scenario or a non-empty list of cycles",
            })
        }
        ScenarioArg::Cycles(cycles) => Scenario::Schedule { cycles: cycles.iter().map(CycleArg::spec).collect() },
    })
}

/// The steady scenario, checked as its episodes will be, its errors naming
/// the arguments `engine_speed_rpm` and `lift_mm`.
fn steady(engine_speed_rpm: f64, lift_mm: f64) -> Result<Scenario> {
    let scenario = Scenario::Steady { rpm: engine_speed_rpm, lift_mm };
    // A steady schedule draws nothing: any seed builds the episodes' one.
    let checked = scenario.validate().and_then(|()| scenario.schedule(&mut Rng::new(0)));
    checked.map(|_| scenario).map_err(|error| match error {
        Error::InvalidInput { name: "scenario.rpm" | "rpm", value, allowed } => {
            Error::InvalidInput { name: "engine_speed_rpm", value, allowed }
        }
        Error::InvalidInput { name: "max_lift_m", value, .. } => {
            Error::InvalidInput { name: "lift_mm", value: value * 1e3, allowed: "finite and > 0 mm".into() }
        }
        other => other,
    })
}

impl CycleArg {
    /// The cycle, its shape the paper's where not given.
    fn spec(&self) -> CycleSpec {
        let paper = CycleSpec::paper(self.rpm, self.lift_mm * 1e-3);
        CycleSpec {
            open_angle_deg: self.open_angle_deg.unwrap_or(paper.open_angle_deg),
            duration_deg: self.duration_deg.unwrap_or(paper.duration_deg),
            ramp_deg: self.ramp_deg.unwrap_or(paper.ramp_deg),
            ..paper
        }
    }
}

/// `Deserialize` for an argument of two forms: a string, or a mapping or
/// list. Unlike an untagged enum, an error inside either form names its own
/// entry (`scenario[1].lift_mm`, `params.m`) and keeps its kind (a wrong type).
macro_rules! text_or {
    ($ty:ident, $expecting:literal, text => $text:ident, $form:ident => $other:ident) => {
        impl<'de> Deserialize<'de> for $ty {
            fn deserialize<D: Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
                struct Forms;
                impl<'de> Visitor<'de> for Forms {
                    type Value = $ty;
                    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                        f.write_str($expecting)
                    }
                    fn visit_str<E: de::Error>(self, text: &str) -> std::result::Result<$ty, E> {
                        Deserialize::deserialize(text.into_deserializer()).map($ty::$text)
                    }
                    text_or!(@$form $ty, $other);
                }
                deserializer.deserialize_any(Forms)
            }
        }
    };
    (@map $ty:ident, $other:ident) => {
        fn visit_map<A: MapAccess<'de>>(self, map: A) -> std::result::Result<$ty, A::Error> {
            Deserialize::deserialize(MapAccessDeserializer::new(map)).map($ty::$other)
        }
    };
    (@seq $ty:ident, $other:ident) => {
        fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> std::result::Result<$ty, A::Error> {
            Deserialize::deserialize(SeqAccessDeserializer::new(seq)).map($ty::$other)
        }
    };
}

text_or!(ScenarioArg, "one of \"steady\", \"random\", \"transient-lift\", \"transient-speed\" or a non-empty list of cycles {rpm, lift_mm, open_angle_deg?, duration_deg?, ramp_deg?}", text => Named, seq => Cycles);
text_or!(SensorNoiseArg, "\"ideal\", \"default\", a sensor file (TOML) or a mapping of channel (lift, p_b, p_c, p_d, spool) -> noise std or {noise_std, quantum}", text => Named, map => Channels);
text_or!(EstimatorArg, "one of \"measured\", \"lowpass\", \"model\" or {kind, cutoff_hz, pressure_correction}", text => Kind, map => Settings);
text_or!(IlcLawArg, "one of \"p-type\", \"norm-optimal\" or {kind, knots, effort_weight, learning_step, landing_weight, landing_lift_mm, identification_step}", text => Kind, map => Settings);
text_or!(ParamsArg, "a parameter file path or a mapping of parameter name -> number", text => File, map => Values);

impl<'de> Deserialize<'de> for ChannelArg {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        struct Forms;
        impl<'de> Visitor<'de> for Forms {
            type Value = ChannelArg;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a noise std (a number >= 0) or {noise_std, quantum}")
            }
            fn visit_f64<E: de::Error>(self, noise_std: f64) -> std::result::Result<ChannelArg, E> {
                Ok(ChannelArg::NoiseStd(noise_std))
            }
            fn visit_i64<E: de::Error>(self, noise_std: i64) -> std::result::Result<ChannelArg, E> {
                Ok(ChannelArg::NoiseStd(noise_std as f64))
            }
            fn visit_u64<E: de::Error>(self, noise_std: u64) -> std::result::Result<ChannelArg, E> {
                Ok(ChannelArg::NoiseStd(noise_std as f64))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> std::result::Result<ChannelArg, A::Error> {
                Deserialize::deserialize(MapAccessDeserializer::new(map)).map(ChannelArg::Settings)
            }
        }
        deserializer.deserialize_any(Forms)
    }
}
