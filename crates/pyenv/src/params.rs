//! Parameters, gain sets, sensors and the plant's right-hand side, as Python
//! mappings and JSON.

use std::collections::BTreeMap;

use fvvha_plant::physics::params::FIELDS;
use fvvha_plant::{ControllerGains, Error, GainSet, Model, Params, PlantState};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{guarded, invalid_input, to_py, Value};

pub(crate) fn params_map(p: &Params) -> BTreeMap<&'static str, f64> {
    FIELDS.iter().map(|f| f.name).zip(p.values()).collect()
}

pub(crate) fn params_from(values: Option<BTreeMap<String, f64>>) -> Result<Params, Error> {
    let mut params = Params::default();
    for (name, value) in values.unwrap_or_default() {
        params.set(&name, value)?;
    }
    params.validate()?;
    Ok(params)
}

/// The default parameters by name \[SI units of `parameter_info`\].
#[pyfunction]
pub(crate) fn default_params() -> PyResult<BTreeMap<&'static str, f64>> {
    guarded("default_params", || Ok(params_map(&Params::default())))
}

/// Every parameter: symbol, unit, default, allowed range (as text and as
/// min/max) and source.
#[pyfunction]
pub(crate) fn parameter_info(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    guarded("parameter_info", || {
        let out = PyDict::new(py);
        for f in FIELDS {
            let entry = PyDict::new(py);
            entry.set_item("symbol", f.symbol)?;
            entry.set_item("unit", f.unit)?;
            entry.set_item("default", f.default)?;
            entry.set_item("allowed", f.rule.allowed())?;
            entry.set_item("min", f.rule.min)?;
            entry.set_item("max", f.rule.max)?;
            entry.set_item("source", f.source)?;
            out.set_item(f.name, entry)?;
        }
        Ok(out)
    })
}

/// Loads and validates a parameter file (TOML, or JSON for `.json`); its
/// keys replace those of `base` (default: the default parameters).
#[pyfunction]
#[pyo3(signature = (path, base=None))]
pub(crate) fn load_params(
    path: std::path::PathBuf,
    base: Option<BTreeMap<String, f64>>,
) -> PyResult<BTreeMap<&'static str, f64>> {
    guarded("load_params", || {
        let base = params_from(base).map_err(to_py)?;
        Params::load_over(&base, &path).map(|p| params_map(&p)).map_err(to_py)
    })
}

/// The default parameters with the shipped valve file `name` applied.
#[pyfunction]
pub(crate) fn valve_params(name: &str) -> PyResult<BTreeMap<&'static str, f64>> {
    guarded("valve_params", || Params::preset(name).map(|p| params_map(&p)).map_err(to_py))
}

/// The shipped gain set `set` ("printed", "matched" or "noise-matched") for the valve file `valve`, as JSON.
#[pyfunction]
pub(crate) fn shipped_gains(set: &str, valve: &str) -> PyResult<String> {
    guarded("shipped_gains", || {
        let set: GainSet = set.parse().map_err(to_py)?;
        let gains = ControllerGains::shipped(set, valve).map_err(to_py)?;
        Ok(serde_json::to_string(&gains).expect("gains serialize"))
    })
}

/// The sensors `spec` ("ideal", "default" or a sensor file, TOML), as JSON.
#[pyfunction]
pub(crate) fn sensors(spec: &str) -> PyResult<String> {
    guarded("sensors", || {
        let sensors = fvvha_plant::physics::sensors::SensorConfig::resolve(spec).map_err(to_py)?;
        Ok(serde_json::to_string(&sensors).expect("sensors serialize"))
    })
}

/// A validated gain file (TOML), as JSON.
#[pyfunction]
pub(crate) fn load_gains(path: std::path::PathBuf) -> PyResult<String> {
    guarded("load_gains", || {
        let gains = ControllerGains::load(&path).map_err(to_py)?;
        Ok(serde_json::to_string(&gains).expect("gains serialize"))
    })
}

/// Validates a parameter mapping (unknown names and invalid values raise).
#[pyfunction]
pub(crate) fn validate_params(params: BTreeMap<String, f64>) -> PyResult<BTreeMap<&'static str, f64>> {
    guarded("validate_params", || params_from(Some(params)).map(|p| params_map(&p)).map_err(to_py))
}

/// The plant's right-hand side d(state)/dt at valve opening `valve_opening`
/// (eqs. 1-11, 14-17, 22). State order: lift \[m\], velocity \[m/s\], P_B, P_C,
/// P_D \[Pa\], LuGre bristle deflection \[m\].
#[pyfunction]
#[pyo3(signature = (state, valve_opening, params=None))]
pub(crate) fn plant_rhs<'py>(
    py: Python<'py>,
    state: [f64; 6],
    valve_opening: f64,
    params: Option<BTreeMap<String, f64>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    guarded("plant_rhs", || {
        if let Some(bad) = state.iter().chain([&valve_opening]).find(|v| !v.is_finite()) {
            return Err(invalid_input(
                "state",
                Value::Number(*bad),
                "finite",
                format!("plant_rhs inputs must be finite, got {bad}"),
            ));
        }
        let model = params_from(params).and_then(Model::new).map_err(to_py)?;
        let rate = fvvha_plant::plant_rhs(&PlantState::from_array(&state), valve_opening, &model);
        Ok(PyArray1::from_slice(py, &rate.to_array()))
    })
}
