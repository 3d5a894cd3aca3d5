//! Parameters, gain sets, sensors, task configurations and the plant's
//! right-hand side, as Python mappings.

use std::collections::BTreeMap;

use fvvha_plant::physics::params::FIELDS;
use fvvha_plant::task::TaskArgs;
use fvvha_plant::{Error, Model, Params, PlantState};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{from_python, to_python};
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

/// The task configuration of the environment's keyword arguments `kwargs`
/// (names, defaults and checks: `TaskArgs` of the core), as a mapping.
#[pyfunction]
pub(crate) fn task_config<'py>(py: Python<'py>, kwargs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    guarded("task_config", || {
        let args: TaskArgs = from_python(kwargs, "arguments")?;
        to_python(py, &args.resolve().map_err(to_py)?)
    })
}

/// The default of every keyword argument of the environments, by name.
#[pyfunction]
pub(crate) fn default_task_args(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    guarded("default_task_args", || to_python(py, &TaskArgs::default()))
}

/// The gains of every analytic controller for the keyword arguments'
/// `gains` and `valve` (a shipped set for the valve, or a gain file).
#[pyfunction]
pub(crate) fn resolve_gains<'py>(py: Python<'py>, kwargs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    guarded("resolve_gains", || {
        let args: TaskArgs = from_python(kwargs, "arguments")?;
        to_python(py, &args.resolve_gains().map_err(to_py)?)
    })
}

/// Every nominal parameter for the keyword arguments' `params` and `valve`
/// (the valve file's parameters under a parameter file or mapping), validated.
#[pyfunction]
pub(crate) fn resolve_params<'py>(py: Python<'py>, kwargs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    guarded("resolve_params", || {
        let args: TaskArgs = from_python(kwargs, "arguments")?;
        to_python(py, &args.resolve_params().map_err(to_py)?)
    })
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
