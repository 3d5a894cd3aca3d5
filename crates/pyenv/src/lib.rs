//! Python bindings of `fvvha-plant`: the private extension module
//! `fvvha_gym._core`. It converts and forwards; the task, the plant and the
//! controllers live in the plant crate. Errors of the plant crate map one
//! variant to one Python exception class. No panic reaches Python: every
//! entry point (function, constructor, method and getter) runs its body in
//! `guarded`, which turns a panic into `InternalError` naming the
//! operation, so pyo3's `PanicException` (a `BaseException`) never escapes.
//!
//! One file per concern: `errors.rs` (exceptions and guards), `params.rs`
//! (parameters, gains, sensors), `batch.rs` (the task batch), `simulation.rs`
//! (`simulate`) and `policy.rs` (the native policy).

mod batch;
mod errors;
mod params;
mod policy;
mod simulation;

use fvvha_plant::closed_loop::metrics::CycleMetrics;
use fvvha_plant::task::{DEFAULT_FAILURE_PENALTY, OBS_BOUND};
use pyo3::prelude::*;

use batch::{restore_batch, TaskBatch, FLAG_ROWS, TERMINATION_LIFT_ERROR, TERMINATION_NUMERICAL_FAILURE, VALUE_ROWS};
use errors::{
    inject_panic, GainFileError, InternalError, InvalidInputError, InvalidParameterError, NumericalFailureError,
    ParameterFileError, PolicyFileError, SnapshotError, ERROR_ATTRIBUTES,
};
use params::{
    default_params, load_gains, load_params, parameter_info, plant_rhs, sensors, shipped_gains, validate_params,
    valve_params,
};
use policy::NativePolicy;
use simulation::simulate;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<TaskBatch>()?;
    m.add_class::<NativePolicy>()?;
    m.add_function(wrap_pyfunction!(default_params, m)?)?;
    m.add_function(wrap_pyfunction!(parameter_info, m)?)?;
    m.add_function(wrap_pyfunction!(load_params, m)?)?;
    m.add_function(wrap_pyfunction!(valve_params, m)?)?;
    m.add_function(wrap_pyfunction!(shipped_gains, m)?)?;
    m.add_function(wrap_pyfunction!(load_gains, m)?)?;
    m.add_function(wrap_pyfunction!(sensors, m)?)?;
    m.add_function(wrap_pyfunction!(validate_params, m)?)?;
    m.add_function(wrap_pyfunction!(plant_rhs, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(inject_panic, m)?)?;
    m.add_function(wrap_pyfunction!(restore_batch, m)?)?;
    m.add("VALUE_ROWS", VALUE_ROWS.to_vec())?;
    m.add("FLAG_ROWS", FLAG_ROWS.to_vec())?;
    for (name, class) in [
        ("InvalidParameterError", py.get_type::<InvalidParameterError>()),
        ("InvalidInputError", py.get_type::<InvalidInputError>()),
        ("ParameterFileError", py.get_type::<ParameterFileError>()),
        ("GainFileError", py.get_type::<GainFileError>()),
        ("NumericalFailureError", py.get_type::<NumericalFailureError>()),
        ("PolicyFileError", py.get_type::<PolicyFileError>()),
        ("SnapshotError", py.get_type::<SnapshotError>()),
        ("InternalError", py.get_type::<InternalError>()),
    ] {
        // Every instance answers every attribute: None unless it was raised naming it.
        for attribute in ERROR_ATTRIBUTES {
            class.setattr(attribute, py.None())?;
        }
        m.add(name, class)?;
    }
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("OBS_BOUND", OBS_BOUND)?;
    m.add("DEFAULT_FAILURE_PENALTY", DEFAULT_FAILURE_PENALTY)?;
    m.add("CYCLE_METRIC_NAMES", CycleMetrics::NAMES.to_vec())?;
    m.add("TERMINATION_LIFT_ERROR", TERMINATION_LIFT_ERROR)?;
    m.add("TERMINATION_NUMERICAL_FAILURE", TERMINATION_NUMERICAL_FAILURE)?;
    Ok(())
}
