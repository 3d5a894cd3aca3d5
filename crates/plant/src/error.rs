//! Layer 0: the typed errors of the physics, reference, control, closed-loop,
//! experiment and task layers. Every variant names what was wrong, so the
//! binding layer can map each one to a precise Python exception. The learned
//! policy has its own error type ([`crate::policy::PolicyError`]), which wraps
//! this one; this one does not name it.

use std::borrow::Cow;

use thiserror::Error;

/// Everything that can go wrong in this crate. Variants may be added, so
/// matches need a wildcard arm.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is outside its physically meaningful range.
    #[error("invalid parameter `{field}` = {value}: must be {allowed}")]
    InvalidParameter { field: &'static str, value: f64, allowed: &'static str },
    /// Parameters are individually valid but inconsistent with each other:
    /// `fields` are those of the violated constraint.
    #[error("inconsistent parameters {}: {reason}", fields.join(", "))]
    InconsistentParameters { fields: &'static [&'static str], reason: String },
    /// A run-time input (command, reference, schedule entry, option) is
    /// invalid. `allowed` is a fixed text, or one built from the bounds the
    /// check uses (so that it cannot drift from them).
    #[error("invalid input `{name}` = {value}: must be {allowed}")]
    InvalidInput { name: &'static str, value: f64, allowed: Cow<'static, str> },
    /// A named choice (gain set, valve file, controller) that does not exist.
    #[error("invalid `{name}` = {value:?}: must be {allowed}")]
    InvalidChoice { name: &'static str, value: String, allowed: &'static str },
    /// A gain or controller-settings file could not be read, parsed or written.
    #[error("gain file `{path}`: {message}")]
    GainFile { path: String, message: String },
    /// A parameter name that the parameter set does not have.
    #[error("unknown parameter `{field}`")]
    UnknownParameter { field: String },
    /// A parameter file could not be read, parsed or written.
    #[error("parameter file `{path}`: {message}")]
    ParameterFile { path: String, message: String },
    /// A task configuration that is not valid JSON of the configuration's
    /// shape (an unknown key, a wrong type); `message` is the parser's.
    #[error("invalid configuration: {message}")]
    ConfigSyntax { message: String },
    /// Configuration entries (`fields`) that are valid alone but not together.
    #[error("invalid configuration: {reason}")]
    IncompatibleOptions { fields: &'static [&'static str], reason: String },
    /// A randomization range of one parameter that is not a factor range.
    #[error("invalid configuration: randomize[{field:?}] = [{low}, {high}]: must be {allowed}")]
    InvalidRange { field: String, low: f64, high: f64, allowed: &'static str },
    /// A corner of the randomization ranges that gives an invalid plant:
    /// `fields` are the randomized parameters of the violated constraint.
    #[error("invalid configuration: randomize: the corner {corner} is infeasible: {reason}")]
    InfeasibleRandomization { fields: Vec<String>, corner: String, reason: String },
    /// An analysis or experiment asked of a setup it does not apply to.
    #[error("invalid configuration: {reason}")]
    Unsupported { operation: &'static str, reason: String },
    /// A state snapshot that could not be encoded or decoded.
    #[error("snapshot: {message}")]
    Snapshot { message: String },
    /// The simulation produced a non-finite state.
    #[error("numerical failure at tick {tick} (t = {time:.6} s): {state}")]
    NumericalFailure { tick: u64, time: f64, state: String },
}

pub type Result<T> = std::result::Result<T, Error>;

/// The text of the closed range [low, high] with its unit (none if empty),
/// for an [`Error::InvalidInput`] built from the bounds its check uses. A
/// bound is written as `%g` would (1000, 0.01, 1e6): in decimal unless its
/// magnitude is below 1e-4 or at least 1e6.
pub(crate) fn closed_range(low: f64, high: f64, unit: &str) -> Cow<'static, str> {
    let number = |x: f64| {
        let magnitude = x.abs();
        if magnitude != 0.0 && !(1e-4..1e6).contains(&magnitude) {
            format!("{x:e}")
        } else {
            x.to_string()
        }
    };
    let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
    format!("in [{}, {}]{unit}", number(low), number(high)).into()
}

/// The text "an integer in [1, max]" of a count bounded by `max`.
pub(crate) fn count_range(max: impl std::fmt::Display) -> Cow<'static, str> {
    format!("an integer in [1, {max}]").into()
}

/// Rejects a non-finite run-time input with the input's name.
pub(crate) fn require_finite(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::InvalidInput { name, value, allowed: "finite".into() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_texts_write_their_bounds_as_the_checks_have_them() {
        assert_eq!(closed_range(0.0, 1e3, "valve units"), "in [0, 1000] valve units");
        assert_eq!(closed_range(0.0, 1e6, ""), "in [0, 1e6]");
        assert_eq!(closed_range(0.01, 90.0, "deg CA"), "in [0.01, 90] deg CA");
        assert_eq!(closed_range(-1e-9, 2.5e7, "m"), "in [-1e-9, 2.5e7] m");
        assert_eq!(count_range(10_000u64), "an integer in [1, 10000]");
    }
}
