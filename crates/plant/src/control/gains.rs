//! Gain sets: the gains of every analytic controller at once, read from a
//! validated TOML file.
//!
//! Two sets ship with the crate:
//! - `printed`: the paper's Table 3 (BIF), Table 4 (noBIF) and PID gains. They
//!   are stable only on the ideal valve (`params/ideal-valve.toml`); on a
//!   valve with a realistic lag they chatter between full opening and full
//!   drain (docs/controllers.md, "The four valves at 12 mm").
//! - `matched`: gains found for a valve by the tuning procedure of
//!   [`crate::experiments::tuning`] (`examples/tune_gains.rs`), applied alike to
//!   every controller, with ideal sensors and the readings as they are (the
//!   `-v1` environments). One file per shipped valve file in `gains/`.
//! - `noise-matched`: the same procedure under the realistic sensors, with
//!   the `model` estimator and the seat logic ([`TuningSetup::noisy`], the
//!   `-v2` environments). One file per shipped valve file in `gains/noise-matched/`.
//!
//! [`TuningSetup::noisy`]: crate::experiments::tuning::TuningSetup::noisy

use serde::{Deserialize, Serialize};
use std::path::Path;

use super::backstepping::BacksteppingGains;
use super::ilc::IlcSettings;
use super::pid::PidGains;
use crate::error::{Error, Result};
use crate::physics::params::Params;

/// The gains of every analytic controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerGains {
    /// BIF's gains (also BIF's part of BIF+ILC).
    pub bif: BacksteppingGains,
    /// noBIF's gains (k_vc unused).
    pub nobif: BacksteppingGains,
    pub pid: PidGains,
    /// The learning law of BIF+ILC.
    pub ilc: IlcSettings,
}

/// The shipped gain sets by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GainSet {
    /// Paper Tables 3-4 and the paper's PID gains.
    Printed,
    /// Matched to the valve by the tuning procedure on ideal sensors (the default).
    Matched,
    /// Matched to the valve under the realistic sensors' noise (`-v2`).
    #[serde(rename = "noise-matched")]
    NoiseMatched,
}

impl GainSet {
    pub fn name(self) -> &'static str {
        match self {
            Self::Printed => "printed",
            Self::Matched => "matched",
            Self::NoiseMatched => "noise-matched",
        }
    }

    pub const ALL: [GainSet; 3] = [Self::Printed, Self::Matched, Self::NoiseMatched];
}

impl std::str::FromStr for GainSet {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|g| g.name() == s).ok_or_else(|| Error::InvalidChoice {
            name: "gains",
            value: s.to_string(),
            allowed: "\"printed\", \"matched\", \"noise-matched\" or a gain file",
        })
    }
}

/// The matched gain files, by the valve file they were tuned for.
pub const MATCHED_GAIN_FILES: [(&str, &str); 4] = [
    ("default-valve", include_str!("../../gains/default-valve.toml")),
    ("ideal-valve", include_str!("../../gains/ideal-valve.toml")),
    ("slow-valve", include_str!("../../gains/slow-valve.toml")),
    ("fast-valve", include_str!("../../gains/fast-valve.toml")),
];

/// The noise-matched gain files, by the valve file they were tuned for.
pub const NOISE_MATCHED_GAIN_FILES: [(&str, &str); 4] = [
    ("default-valve", include_str!("../../gains/noise-matched/default-valve.toml")),
    ("ideal-valve", include_str!("../../gains/noise-matched/ideal-valve.toml")),
    ("slow-valve", include_str!("../../gains/noise-matched/slow-valve.toml")),
    ("fast-valve", include_str!("../../gains/noise-matched/fast-valve.toml")),
];

impl ControllerGains {
    /// The paper's gains; the ILC settings (the paper has no ILC) from the
    /// rules of [`IlcSettings::from_rules`] for the ideal valve.
    pub fn printed() -> Self {
        let ideal = Params::preset("ideal-valve").expect("the shipped ideal valve file is valid");
        Self {
            bif: BacksteppingGains::TABLE3,
            nobif: BacksteppingGains::TABLE4,
            pid: PidGains::default(),
            ilc: IlcSettings::from_rules(&ideal),
        }
    }

    /// The shipped set `set` for the shipped valve file `valve` (one of
    /// [`crate::physics::params::VALVE_PRESETS`]); `printed` is the same for every valve.
    pub fn shipped(set: GainSet, valve: &str) -> Result<Self> {
        let (files, folder, allowed): (&[(&str, &str)], &str, &str) = match set {
            GainSet::Printed => return Ok(Self::printed()),
            GainSet::Matched => (
                &MATCHED_GAIN_FILES,
                "gains",
                "one of \"default-valve\", \"ideal-valve\", \"slow-valve\", \"fast-valve\"",
            ),
            GainSet::NoiseMatched => (
                &NOISE_MATCHED_GAIN_FILES,
                "gains/noise-matched",
                "one of \"default-valve\", \"ideal-valve\", \"slow-valve\", \"fast-valve\"",
            ),
        };
        let (_, text) = files.iter().find(|(name, _)| *name == valve).ok_or_else(|| Error::InvalidChoice {
            name: "valve",
            value: valve.to_string(),
            allowed,
        })?;
        Self::from_toml(text, &format!("{folder}/{valve}.toml"))
    }

    /// The set `set` of the shipped valve file whose parameters equal
    /// `params`; other parameters have no shipped match (run `tune_gains`).
    pub fn matched_for(set: GainSet, params: &Params) -> Result<Self> {
        let valve = crate::physics::params::VALVE_PRESETS
            .iter()
            .map(|(name, _)| *name)
            .find(|name| Params::preset(name).is_ok_and(|preset| preset == *params))
            .ok_or_else(|| Error::InvalidChoice {
                name: "gains",
                value: set.name().into(),
                allowed: "a gain file for these parameters: matched gains ship only for the parameter files in \
                          crates/plant/params/ (make your own with the tune_gains example)",
            })?;
        Self::shipped(set, valve)
    }

    /// `printed`, `matched`, `noise-matched` (for `params`, see
    /// [`Self::matched_for`]) or a gain file path.
    pub fn resolve(spec: &str, params: &Params) -> Result<Self> {
        match spec.parse::<GainSet>() {
            Ok(GainSet::Printed) => Ok(Self::printed()),
            Ok(set) => Self::matched_for(set, params),
            Err(_) if Path::new(spec).is_file() => Self::load(spec),
            Err(e) => Err(e),
        }
    }

    /// The matched gains of the default valve.
    pub fn matched() -> Self {
        Self::shipped(GainSet::Matched, "default-valve").expect("the shipped gain file is valid")
    }

    pub fn validate(&self) -> Result<()> {
        self.bif.validate_as(&BacksteppingGains::BIF_NAMES)?;
        self.nobif.validate_as(&BacksteppingGains::NOBIF_NAMES)?;
        self.pid.validate()?;
        self.ilc.validate()
    }

    /// Parses and validates a gain file's text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self> {
        let gains: Self =
            toml::from_str(text).map_err(|e| Error::GainFile { path: origin.to_string(), message: e.to_string() })?;
        gains.validate()?;
        Ok(gains)
    }

    /// Loads and validates a gain file (TOML).
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = crate::physics::params::read_bounded(path, crate::physics::params::MAX_PARAMETER_FILE_BYTES)
            .map_err(|e| Error::GainFile { path: path.display().to_string(), message: e.to_string() })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The set as TOML, under a comment `header` (one line per `#`).
    pub fn to_toml(&self, header: &str) -> String {
        let body = toml::to_string(self).expect("gains serialize");
        let comment: String = header.lines().map(|l| format!("# {l}\n")).collect();
        format!("{comment}{body}")
    }
}

impl Default for ControllerGains {
    fn default() -> Self {
        Self::matched()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gain_file_longer_than_the_bound_is_refused_by_path() {
        let path = std::env::temp_dir().join(format!("fvvha-long-gains-{}.toml", std::process::id()));
        std::fs::write(&path, "#".repeat(crate::physics::params::MAX_PARAMETER_FILE_BYTES as usize + 1)).unwrap();
        let error = ControllerGains::load(&path).unwrap_err().to_string();
        std::fs::remove_file(&path).unwrap();
        assert!(error.contains("fvvha-long-gains") && error.contains("longer than"), "{error}");
    }

    #[test]
    fn shipped_sets_load_and_bad_names_and_files_are_named() {
        for (valve, _) in MATCHED_GAIN_FILES {
            ControllerGains::shipped(GainSet::Matched, valve).unwrap();
        }
        assert_eq!(ControllerGains::printed().bif, BacksteppingGains::TABLE3);
        assert!(matches!("tuned".parse::<GainSet>(), Err(Error::InvalidChoice { name: "gains", .. })));
        let bad_valve = ControllerGains::shipped(GainSet::Matched, "wet-valve").unwrap_err();
        assert!(bad_valve.to_string().contains("wet-valve"), "{bad_valve}");
        // Every shipped valve file has both matched sets, and they differ (tuned apart).
        for (valve, _) in crate::physics::params::VALVE_PRESETS {
            let ideal = ControllerGains::shipped(GainSet::Matched, valve).unwrap();
            let noisy = ControllerGains::shipped(GainSet::NoiseMatched, valve).unwrap();
            assert_ne!(ideal, noisy, "{valve}");
        }
        let not_shipped = ControllerGains::shipped(GainSet::NoiseMatched, "wet-valve").unwrap_err().to_string();
        assert!(not_shipped.contains("wet-valve") && not_shipped.contains("slow-valve"), "{not_shipped}");
        let text = ControllerGains::printed().to_toml("test");
        assert_eq!(ControllerGains::from_toml(&text, "inline").unwrap(), ControllerGains::printed());
        let missing = text.replace("kvs2 = 20.0\n", "");
        let err = ControllerGains::from_toml(&missing, "inline.toml").unwrap_err().to_string();
        assert!(err.contains("inline.toml") && err.contains("kvs2"), "{err}");
        let negative = text.replacen("k1 = 100.0", "k1 = -100.0", 1);
        assert!(matches!(
            ControllerGains::from_toml(&negative, "inline"),
            Err(Error::InvalidInput { name: "bif.k1", .. })
        ));
        let nan = text.replacen("k1 = 100.0", "k1 = nan", 1);
        assert!(matches!(ControllerGains::from_toml(&nan, "inline"), Err(Error::InvalidInput { name: "bif.k1", .. })));
        let unknown = format!("{text}\n[observer]\nlift_bandwidth = 1.0\n");
        assert!(ControllerGains::from_toml(&unknown, "inline").unwrap_err().to_string().contains("observer"));
        let missing_file = ControllerGains::load("no/such/gains.toml").unwrap_err();
        assert!(matches!(missing_file, Error::GainFile { .. }) && missing_file.to_string().contains("no/such"));
    }
}
