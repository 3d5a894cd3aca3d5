//! The parameter set of the FVVHA plant, its proportional valve and the
//! dead-zone inverse.
//!
//! Every field is declared once in the table below with its symbol, unit,
//! default, validity rule and source ("paper Table 1", "assumed: why"). The
//! struct, its `Default`, its doc lines, [`Params::validate`] and the metadata
//! table [`FIELDS`] are all generated from that one table, so the documented
//! defaults cannot drift from the code. All values are SI unless the unit says
//! otherwise; valve openings are in valve units, the paper's normalized
//! openings ([-10, 10]).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{Error, Result};

/// The validity rule of one parameter: a closed range [min, max] of finite
/// values (NaN and infinities are outside every range). Every range is
/// physically meaningful and bounded on both sides, so that no accepted
/// value can size a buffer or a loop beyond a few MB per simulation (the
/// valve's dead-time buffer holds at most
/// `max(valve_dead_time) * max(sample_rate)` = 10^4 commands).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rule {
    /// Smallest allowed value (inclusive).
    pub min: f64,
    /// Largest allowed value (inclusive).
    pub max: f64,
    allowed: &'static str,
}

impl Rule {
    /// Whether `value` lies in [min, max] (false for NaN).
    pub fn admits(self, value: f64) -> bool {
        value >= self.min && value <= self.max
    }

    /// The range as text, with the unit: "in [min, max] unit".
    pub fn allowed(self) -> &'static str {
        self.allowed
    }
}

/// Metadata of one parameter, for documentation and for other layers (the
/// Python package lists the defaults, units and ranges from this table).
#[derive(Debug, Clone, Copy)]
pub struct FieldInfo {
    pub name: &'static str,
    pub symbol: &'static str,
    pub unit: &'static str,
    pub default: f64,
    pub rule: Rule,
    pub source: &'static str,
}

/// The text of a range: "in [min, max] unit" (no unit for dimensionless "-").
macro_rules! allowed_range {
    ($min:literal, $max:literal, "-") => {
        concat!("in [", stringify!($min), ", ", stringify!($max), "]")
    };
    ($min:literal, $max:literal, $unit:tt) => {
        concat!("in [", stringify!($min), ", ", stringify!($max), "] ", $unit)
    };
}

macro_rules! define_params {
    ($( $field:ident : $symbol:literal, $unit:tt, $default:expr, [$min:literal, $max:literal], $source:literal; )*) => {
        /// Physical parameters of the plant, the proportional valve and the
        /// dead-zone inverse (one doc line per field: symbol \[unit\], default, source).
        #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct Params {
            $(
                #[doc = concat!($symbol, " \\[", $unit, "\\], default ", stringify!($default), ", ", allowed_range!($min, $max, $unit), "; ", $source, ".")]
                pub $field: f64,
            )*
        }

        impl Default for Params {
            fn default() -> Self {
                Self { $( $field: $default, )* }
            }
        }

        /// One entry per field of [`Params`], in declaration order.
        pub const FIELDS: &[FieldInfo] = &[
            $( FieldInfo {
                name: stringify!($field),
                symbol: $symbol,
                unit: $unit,
                default: $default,
                rule: Rule { min: $min, max: $max, allowed: allowed_range!($min, $max, $unit) },
                source: $source,
            }, )*
        ];

        impl Params {
            /// The field values in the order of [`FIELDS`].
            pub fn values(&self) -> Vec<f64> {
                vec![ $( self.$field, )* ]
            }

            /// Sets one field by name (used by file loaders and randomizers).
            pub fn set(&mut self, name: &str, value: f64) -> Result<()> {
                match name {
                    $( stringify!($field) => self.$field = value, )*
                    _ => return Err(Error::UnknownParameter { field: name.to_string() }),
                }
                Ok(())
            }

            /// Reads one field by name.
            pub fn get(&self, name: &str) -> Option<f64> {
                match name {
                    $( stringify!($field) => Some(self.$field), )*
                    _ => None,
                }
            }
        }
    };
}

define_params! {
    // The ranges span about two to four orders of magnitude around the
    // paper's values (lower bounds of 0 where 0 turns an effect off); the
    // cross-field constraints are checked in `validate`.
    // --- Table 1 -----------------------------------------------------------
    m: "m", "kg", 0.17, [1e-3, 10.0], "paper Table 1 (mass of all moving parts)";
    beta_e: "beta_e", "Pa", 1.7e9, [1e7, 1e10], "paper Table 1 (oil bulk modulus)";
    a_b: "A_B", "m^2", 6.362e-5, [1e-7, 1e-2], "paper Table 1";
    a_c: "A_C", "m^2", 9.0321e-5, [1e-7, 1e-2], "paper Table 1";
    a_d: "A_D", "m^2", 1.0367e-4, [1e-7, 1e-2], "paper Table 1";
    v_b: "V_B", "m^3", 1.2e-5, [1e-9, 1e-2], "paper Table 1";
    v_c: "V_C", "m^3", 1.3e-4, [1e-9, 1e-2], "paper Table 1";
    v_d: "V_D", "m^3", 1.8e-5, [1e-9, 1e-2], "paper Table 1";
    c_db: "C_dB", "m^2 per unit of A_vB", 2e-7, [1e-10, 1e-4], "paper Table 1";
    c_dc: "C_dC", "m^2 per unit of omega*x_v", 1e-7, [1e-10, 1e-4], "paper Table 1";
    c_dd: "C_dD", "m^2 per unit of A_vD", 2e-7, [1e-10, 1e-4], "paper Table 1";
    omega: "omega", "area units per valve unit", 12.489, [1e-2, 1e4], "paper Table 1";
    c_lb: "C_lB", "m^3/(s Pa)", 5e-13, [0.0, 1e-9], "paper Table 1";
    c_ld: "C_lD", "m^3/(s Pa)", 5e-13, [0.0, 1e-9], "paper Table 1";
    sigma0: "sigma_0", "N/m", 4.0e5, [1e-9, 1e9], "paper Table 1 (bristle stiffness)";
    sigma1: "sigma_1", "N s/m", 300.0, [0.0, 1e5], "paper Table 1 (bristle damping)";
    sigma2: "sigma_2", "N s/m", 10.0, [0.0, 1e5], "paper Table 1 (viscous damping)";
    // --- friction, eqs. (14)-(16), (22) -----------------------------------
    mu_d_pos: "mu_d+", "-", 1.04, [1e-2, 10.0], "paper section 3, eq. (15)";
    mu_d_neg: "mu_d-", "-", 0.45, [1e-2, 10.0], "paper section 3, eq. (15)";
    alpha0: "alpha_0", "m", 5e-5, [1e-9, 1e-2], "assumed: Coulomb friction sigma_0*alpha_0 ~ 20 N (docs/physics.md)";
    alpha1: "alpha_1", "m", 2.5e-5, [0.0, 1e-2], "assumed: static friction sigma_0*(alpha_0+alpha_1) ~ 30 N (docs/physics.md)";
    stribeck_velocity: "v_s", "m/s", 0.2, [1e-4, 10.0], "paper eq. (22)";
    // --- spring, eq. (17) ---------------------------------------------------
    spring_beta1: "beta_1", "N/m^2", 248.0, [0.0, 1e7], "paper section 3, eq. (17)";
    spring_beta2: "beta_2", "N/m", 23660.0, [1.0, 1e7], "paper section 3, eq. (17)";
    spring_beta3: "beta_3", "N", 26.69, [0.0, 1e5], "paper section 3, eq. (17)";
    spring_precompression: "x_0", "m", 0.0085, [0.0, 0.1], "paper section 3, eq. (17)";
    gravity: "g", "m/s^2", 9.81, [0.0, 100.0], "standard gravity, eq. (1)";
    // --- assumed plant values (docs/physics.md) ------------------------------
    rho: "rho", "kg/m^3", 850.0, [100.0, 1e4], "assumed: typical mineral oil";
    p_h: "P_h", "Pa", 10.0e6, [1e5, 1e8], "assumed: holding 12 mm needs ~6 MPa in C, opening at ~2 m/s needs margin";
    p_l: "P_l", "Pa", 0.5e6, [1e3, 1e8], "assumed: relief-valve level keeping B and D off cavitation";
    x_max: "x_max", "m", 0.012, [1e-4, 0.1], "assumed: largest lift of the paper's experiments, eq. (16)";
    a_vb: "A_vB", "area units", 60.0, [1e-2, 1e4], "assumed: the printed port cavitates chamber B at 2 m/s (docs/physics.md)";
    a_vd: "A_vD", "area units", 60.0, [1e-2, 1e4], "assumed: as A_vB (docs/physics.md)";
    laminar_dp: "dP_lam", "Pa", 1.0e4, [1.0, 1e6], "assumed: C1 laminar region of the orifice law (docs/physics.md)";
    p_min: "P_min", "Pa", 0.0, [0.0, 1e6], "assumed: cavitation floor, absolute pressure cannot go below ~0";
    stroke_end: "x_stroke", "m", 0.016, [1e-4, 0.1], "assumed: upper mechanical stop, beyond the largest lift so overshoot stays visible";
    // --- proportional valve -------------------------------------------------
    // The dead time is held in a buffer of one command per control tick; the
    // spool is advanced by its exact transition matrix, so any frequency is
    // stable, and up to 100 kHz its motion is still resolved by the
    // substeps' start, middle and end samples.
    valve_dead_time: "T_d", "s", 3e-4, [0.0, 1e-2], "assumed: high-response proportional valves have a few hundred us of dead time (docs/physics.md, The valve)";
    valve_natural_frequency: "f_n", "Hz", 200.0, [1.0, 1e5], "assumed: such valves have a 100-300 Hz spool (docs/physics.md, The valve)";
    valve_damping: "zeta", "-", 0.7, [0.1, 10.0], "assumed: a well-damped spool, as such valves are specified";
    spool_limit: "x_v'max", "valve units", 10.0, [1.0, 1e6], "paper section 3 (spool standardized to [-10, 10]; 1e6 takes the stops out)";
    dead_band_pos: "b+", "valve units", 2.55, [1e-3, 100.0], "paper eq. (13) (25.5 % positive dead zone)";
    dead_band_neg: "b-", "valve units", -2.5, [-100.0, -1e-3], "paper eq. (13) (-25 % negative dead zone)";
    // --- dead-zone inverse, Table 2 ----------------------------------------
    dzi_m_r: "m_r", "-", 1.0, [1e-2, 100.0], "paper Table 2";
    dzi_m_l: "m_l", "-", 1.0, [1e-2, 100.0], "paper Table 2";
    dzi_b_r: "b_r", "valve units", 2.55, [1e-3, 100.0], "paper Table 2";
    dzi_b_l: "b_l", "valve units", -2.5, [-100.0, -1e-3], "paper Table 2";
    dzi_eps: "epsilon", "valve units", 0.2, [1e-3, 10.0], "paper Table 2";
    // --- sampling ------------------------------------------------------------
    sample_rate: "sr", "1/s", 50000.0, [1e3, 1e6], "paper section 4.1 (50 kHz control)";
}

/// The fields of each cross-field constraint of [`Params::validate`], as its
/// [`Error::InconsistentParameters`] names them. Every constraint compares
/// fields linearly, so over a box of factor ranges it is tightest at a corner.
pub const CROSS_FIELD_CONSTRAINTS: [&[&str]; 4] =
    [&["p_l", "p_h"], &["p_min", "p_l"], &["dead_band_pos", "dead_band_neg", "spool_limit"], &["x_max", "stroke_end"]];

impl Params {
    /// Checks every field against its range and the cross-field constraints.
    /// The error names the first offending field and its allowed range.
    pub fn validate(&self) -> Result<()> {
        for (info, value) in FIELDS.iter().zip(self.values()) {
            if !info.rule.admits(value) {
                return Err(Error::InvalidParameter { field: info.name, value, allowed: info.rule.allowed() });
            }
        }
        let inconsistent =
            |fields: &'static [&'static str], reason: String| Err(Error::InconsistentParameters { fields, reason });
        let [pressures, low_pressures, dead_band, stroke] = CROSS_FIELD_CONSTRAINTS;
        if self.p_l >= self.p_h {
            return inconsistent(pressures, format!("P_l = {} Pa must be below P_h = {} Pa", self.p_l, self.p_h));
        }
        if self.p_min >= self.p_l {
            return inconsistent(
                low_pressures,
                format!("P_min = {} Pa must be below P_l = {} Pa", self.p_min, self.p_l),
            );
        }
        if self.dead_band_pos >= self.spool_limit || -self.dead_band_neg >= self.spool_limit {
            return inconsistent(
                dead_band,
                format!(
                    "the dead band [{}, {}] must lie inside the spool range +-{}",
                    self.dead_band_neg, self.dead_band_pos, self.spool_limit
                ),
            );
        }
        if self.x_max > self.stroke_end {
            return inconsistent(
                stroke,
                format!("x_max = {} m exceeds the stroke end {} m", self.x_max, self.stroke_end),
            );
        }
        Ok(())
    }

    /// Parses parameters from TOML (or JSON if `json`) text: the keys given
    /// replace those of `base`, the others keep `base`'s values; unknown keys
    /// are rejected.
    pub fn from_str_over(base: &Params, text: &str, json: bool, origin: &str) -> Result<Self> {
        let file_error = |message: String| Error::ParameterFile { path: origin.to_string(), message };
        // The struct parse names unknown keys; the map says which keys were given.
        let given: std::result::Result<BTreeMap<String, f64>, String> = if json {
            serde_json::from_str::<Params>(text).and_then(|_| serde_json::from_str(text)).map_err(|e| e.to_string())
        } else {
            toml::from_str::<Params>(text)
                .map_err(|e| e.to_string())
                .and_then(|_| toml::from_str(text).map_err(|e| e.to_string()))
        };
        let given = given.map_err(file_error)?;
        let mut params = *base;
        for (name, value) in given {
            params.set(&name, value)?;
        }
        params.validate()?;
        Ok(params)
    }

    /// Parses parameters from TOML (or JSON if `json`) text over the defaults.
    pub fn from_str_with_format(text: &str, json: bool, origin: &str) -> Result<Self> {
        Self::from_str_over(&Params::default(), text, json, origin)
    }

    /// Loads and validates a parameter file (TOML, or JSON for `.json`) over the defaults.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        Self::load_over(&Params::default(), path)
    }

    /// Loads a parameter file whose keys replace those of `base`.
    pub fn load_over(base: &Params, path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = read_bounded(path, MAX_PARAMETER_FILE_BYTES)
            .map_err(|e| Error::ParameterFile { path: path.display().to_string(), message: e.to_string() })?;
        Self::from_str_over(base, &text, is_json(path), &path.display().to_string())
    }

    /// Writes the parameters as TOML (or JSON for `.json`).
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let file_error = |message: String| Error::ParameterFile { path: path.display().to_string(), message };
        let text = if is_json(path) {
            serde_json::to_string_pretty(self).map_err(|e| file_error(e.to_string()))?
        } else {
            toml::to_string(self).map_err(|e| file_error(e.to_string()))?
        };
        std::fs::write(path, text).map_err(|e| file_error(e.to_string()))
    }

    /// Control period dt = 1/sr \[s\].
    pub fn control_period(&self) -> f64 {
        1.0 / self.sample_rate
    }

    /// The valve dead time in whole control ticks (commands change once per
    /// tick). For validated parameters at most
    /// [`MAX_DEAD_TIME_TICKS`] (10 ms at 1 MHz); the value is clamped to that
    /// too, so an unvalidated set cannot size the dead-time buffer beyond it.
    pub fn dead_time_ticks(&self) -> usize {
        let ticks = (self.valve_dead_time / self.control_period()).round();
        if ticks >= 1.0 {
            (ticks as usize).min(MAX_DEAD_TIME_TICKS)
        } else {
            0
        }
    }
}

/// The most control ticks of dead time a validated parameter set has: the
/// upper bounds of `valve_dead_time` and `sample_rate` (10 ms at 1 MHz).
pub const MAX_DEAD_TIME_TICKS: usize = 10_000;

/// The valve parameter files shipped with the crate (`crates/plant/params/`),
/// by name; each changes only the valve of the default parameters.
pub const VALVE_PRESETS: [(&str, &str); 4] = [
    ("default-valve", include_str!("../../params/default-valve.toml")),
    ("ideal-valve", include_str!("../../params/ideal-valve.toml")),
    ("slow-valve", include_str!("../../params/slow-valve.toml")),
    ("fast-valve", include_str!("../../params/fast-valve.toml")),
];

impl Params {
    /// The default parameters with the shipped valve file `name` (one of
    /// [`VALVE_PRESETS`]) applied.
    pub fn preset(name: &str) -> Result<Self> {
        let (_, text) = VALVE_PRESETS.iter().find(|(n, _)| *n == name).ok_or_else(|| Error::InvalidChoice {
            name: "valve",
            value: name.to_string(),
            allowed: "one of \"default-valve\", \"ideal-valve\", \"slow-valve\", \"fast-valve\"",
        })?;
        Self::from_str_with_format(text, false, &format!("params/{name}.toml"))
    }
}

/// The parameter table in Markdown: one row per field with its symbol, unit,
/// default, allowed range and source.
pub fn markdown_table() -> String {
    let mut out = String::from("| field | symbol | unit | default | allowed | source |\n|---|---|---|---|---|---|\n");
    for f in FIELDS {
        out.push_str(&format!(
            "| `{}` | {} | {} | {:e} | {} | {} |\n",
            f.name,
            f.symbol,
            f.unit,
            f.default,
            f.rule.allowed(),
            f.source
        ));
    }
    out
}

/// The largest parameter or gain file read: every field with a comment fits
/// in a few kB, and a bound keeps a wrong path (a log, a device) from filling memory.
pub const MAX_PARAMETER_FILE_BYTES: u64 = 1 << 20;

/// The text of the file at `path`, or an error if it is longer than `limit` bytes.
pub(crate) fn read_bounded(path: &Path, limit: u64) -> std::io::Result<String> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)?.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(std::io::Error::other(format!("longer than {limit} bytes, not a parameter or gain file")));
    }
    String::from_utf8(bytes).map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "not UTF-8 text"))
}

fn is_json(path: &Path) -> bool {
    path.extension().is_some_and(|ext| ext.eq_ignore_ascii_case("json"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_match_the_table() {
        let p = Params::default();
        p.validate().unwrap();
        for (info, value) in FIELDS.iter().zip(p.values()) {
            assert_eq!(info.default, value, "{}", info.name);
        }
        // Spot checks against the paper's printed numbers.
        assert_eq!(p.m, 0.17);
        assert_eq!(p.a_c, 9.0321e-5);
        assert_eq!(p.spring_beta2, 23660.0);
        assert_eq!(p.dzi_eps, 0.2);
    }

    /// The bounds whose value breaks a cross-field constraint of the
    /// defaults (the other field of the pair is named instead).
    const INCONSISTENT_AT_BOUND: [(&str, &str, &[&str]); 8] = [
        ("p_h", "min", &["p_l", "p_h"]),
        ("p_l", "max", &["p_l", "p_h"]),
        ("p_min", "max", &["p_min", "p_l"]),
        ("x_max", "max", &["x_max", "stroke_end"]),
        ("stroke_end", "min", &["x_max", "stroke_end"]),
        ("spool_limit", "min", &["dead_band_pos", "dead_band_neg", "spool_limit"]),
        ("dead_band_pos", "max", &["dead_band_pos", "dead_band_neg", "spool_limit"]),
        ("dead_band_neg", "min", &["dead_band_pos", "dead_band_neg", "spool_limit"]),
    ];

    #[test]
    fn every_field_is_accepted_at_its_bounds_and_rejected_just_outside_them() {
        for info in FIELDS {
            let rule = info.rule;
            assert!(rule.min <= info.default && info.default <= rule.max, "{}: default outside its range", info.name);
            assert!(rule.min.is_finite() && rule.max.is_finite() && rule.min < rule.max, "{}", info.name);
            for (bound, value) in [("min", rule.min), ("max", rule.max)] {
                let mut p = Params::default();
                p.set(info.name, value).unwrap();
                let expected = INCONSISTENT_AT_BOUND.iter().find(|(f, b, _)| *f == info.name && *b == bound);
                match (p.validate(), expected) {
                    (Ok(()), None) => {}
                    (Err(Error::InconsistentParameters { fields, .. }), Some((_, _, named))) if fields == *named => {}
                    (other, _) => panic!("{} at its {bound} {value}: got {other:?}", info.name),
                }
            }
            let outside =
                [rule.min.next_down(), rule.max.next_up(), f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1e300, 1e300];
            for bad in outside {
                let mut p = Params::default();
                p.set(info.name, bad).unwrap();
                match p.validate() {
                    Err(Error::InvalidParameter { field, allowed, .. }) => {
                        assert_eq!(field, info.name);
                        assert_eq!(allowed, rule.allowed());
                    }
                    other => panic!("{} = {bad}: expected rejection, got {other:?}", info.name),
                }
            }
        }
    }

    #[test]
    fn the_allowed_text_names_the_range_and_unit() {
        let dead_time = FIELDS.iter().find(|f| f.name == "valve_dead_time").unwrap();
        assert_eq!(dead_time.rule.allowed(), "in [0.0, 1e-2] s");
        let damping = FIELDS.iter().find(|f| f.name == "valve_damping").unwrap();
        assert_eq!(damping.rule.allowed(), "in [0.1, 10.0]");
        let mut p = Params::default();
        p.valve_dead_time = 1e30;
        let message = p.validate().unwrap_err().to_string();
        assert_eq!(
            message,
            "invalid parameter `valve_dead_time` = 1000000000000000000000000000000: must be in [0.0, 1e-2] s"
        );
    }

    #[test]
    fn the_dead_time_buffer_is_bounded_by_the_ranges() {
        let range = |name: &str| FIELDS.iter().find(|f| f.name == name).unwrap().rule;
        let longest = Params {
            valve_dead_time: range("valve_dead_time").max,
            sample_rate: range("sample_rate").max,
            ..Params::default()
        };
        longest.validate().unwrap();
        assert_eq!(longest.dead_time_ticks(), MAX_DEAD_TIME_TICKS);
        assert_eq!(Params::default().dead_time_ticks(), 15);
        for huge in [1e6, 1e12, 1e30, f64::INFINITY] {
            let p = Params { valve_dead_time: huge, ..Params::default() };
            assert!(p.validate().is_err());
            assert_eq!(p.dead_time_ticks(), MAX_DEAD_TIME_TICKS, "clamped even unvalidated");
        }
        assert_eq!(Params { valve_dead_time: f64::NAN, ..Params::default() }.dead_time_ticks(), 0);
    }

    #[test]
    fn the_shipped_valve_files_and_their_randomization_ranges_are_admitted() {
        // Training ranges (+-30 % dead time, +-25 % frequency) and the
        // evaluation's 1.5 times wider ones.
        for (name, _) in VALVE_PRESETS {
            let p = Params::preset(name).unwrap();
            for (dead_time, frequency) in [(1.0 - 0.45, 1.0 - 0.375), (1.0 + 0.45, 1.0 + 0.375)] {
                let q = Params {
                    valve_dead_time: p.valve_dead_time * dead_time,
                    valve_natural_frequency: p.valve_natural_frequency * frequency,
                    ..p
                };
                q.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
            }
        }
    }

    #[test]
    fn inconsistent_pressures_are_rejected() {
        let mut p = Params::default();
        p.p_l = 12e6;
        let err = p.validate().unwrap_err().to_string();
        assert!(err.contains("p_l, p_h"), "{err}");
    }

    #[test]
    fn file_round_trip_and_unknown_keys() {
        let dir = std::env::temp_dir().join(format!("fvvha-params-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut p = Params::default();
        p.m = 0.2;
        for name in ["p.toml", "p.json"] {
            let path = dir.join(name);
            p.save(&path).unwrap();
            assert_eq!(Params::load(&path).unwrap(), p);
        }
        let err = Params::from_str_with_format("m = 0.2\nmass = 1.0\n", false, "inline").unwrap_err();
        assert!(err.to_string().contains("unknown field `mass`"), "{err}");
        let err = Params::from_str_with_format("m = -0.2\n", false, "inline").unwrap_err();
        assert!(matches!(err, Error::InvalidParameter { field: "m", .. }), "{err}");
        assert_eq!(Params::default().set("mass", 1.0), Err(Error::UnknownParameter { field: "mass".into() }));
        let missing = Params::load(dir.join("missing.toml")).unwrap_err();
        assert!(missing.to_string().contains("missing.toml"), "{missing}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn files_beyond_the_size_limit_and_binary_files_are_rejected_unread() {
        let dir = std::env::temp_dir().join(format!("fvvha-params-limit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // A valid file padded with a comment: accepted at the limit, rejected one byte beyond it.
        let limit = MAX_PARAMETER_FILE_BYTES as usize;
        let padded = |len: usize| format!("m = 0.2\n#{}\n", "x".repeat(len - "m = 0.2\n#\n".len()));
        let path = dir.join("padded.toml");
        std::fs::write(&path, padded(limit)).unwrap();
        assert_eq!(Params::load(&path).unwrap().m, 0.2);
        std::fs::write(&path, padded(limit + 1)).unwrap();
        let err = Params::load(&path).unwrap_err();
        assert!(matches!(err, Error::ParameterFile { .. }) && err.to_string().contains("longer than"), "{err}");
        std::fs::write(&path, [0xff, 0xfe, 0x00]).unwrap();
        let err = Params::load(&path).unwrap_err();
        assert!(err.to_string().contains("UTF-8"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
