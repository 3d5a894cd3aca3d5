//! Python bindings of `fvvha-plant`: the private extension module
//! `fvvha_gym._core`. It converts and forwards; the task, the plant and the
//! controllers live in the plant crate. Errors of the plant crate map one
//! variant to one Python exception class. No panic reaches Python: every
//! entry point (function, constructor, method and getter) runs its body in
//! `guarded`, which turns a panic into `InternalError` naming the
//! operation, so pyo3's `PanicException` (a `BaseException`) never escapes.
//!
//! Configurations cross as Python objects read by the core's own serde
//! types (`convert.rs`), so every name, default and check is the core's;
//! results cross as named values (dicts with the core's names, `#[pyclass]`
//! results and enums), not positional tuples or numeric codes.
//!
//! One file per concern: `convert.rs` (Python objects and serde),
//! `errors.rs` (exceptions and guards), `params.rs` (parameters, gains,
//! task configurations), `batch.rs` (the task batch), `simulation.rs`
//! (`simulate`) and `policy.rs` (the native policy).

mod batch;
mod convert;
mod errors;
mod params;
mod policy;
mod results;
mod simulation;

use fvvha_plant::closed_loop::metrics::CycleMetrics;
use fvvha_plant::task::{Termination, DEFAULT_FAILURE_PENALTY, OBS_BOUND};
use fvvha_plant::Trajectory;
use pyo3::prelude::*;

use batch::{restore_batch, TaskBatch, FLAG_ROWS, VALUE_ROWS};
use errors::{
    inject_panic, invalid_type_class, GainFileError, InternalError, InvalidInputError, InvalidParameterError,
    NumericalFailureError, ParameterFileError, PolicyFileError, SnapshotError, ERROR_ATTRIBUTES,
};
use params::{
    default_params, default_task_args, parameter_info, plant_rhs, resolve_gains, resolve_params, task_config,
};
use policy::NativePolicy;
use results::{Autoreset, StepSummary};
use simulation::simulate;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<TaskBatch>()?;
    m.add_class::<Autoreset>()?;
    m.add_class::<StepSummary>()?;
    m.add_class::<NativePolicy>()?;
    m.add_function(wrap_pyfunction!(default_params, m)?)?;
    m.add_function(wrap_pyfunction!(parameter_info, m)?)?;
    m.add_function(wrap_pyfunction!(task_config, m)?)?;
    m.add_function(wrap_pyfunction!(default_task_args, m)?)?;
    m.add_function(wrap_pyfunction!(resolve_params, m)?)?;
    m.add_function(wrap_pyfunction!(resolve_gains, m)?)?;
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
    // After InvalidInputError has its attributes: the subclass inherits them.
    m.add("InvalidTypeError", invalid_type_class(py)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("OBS_BOUND", OBS_BOUND)?;
    m.add("DEFAULT_FAILURE_PENALTY", DEFAULT_FAILURE_PENALTY)?;
    m.add("CYCLE_METRIC_NAMES", CycleMetrics::NAMES.to_vec())?;
    m.add("TERMINATION_REASONS", Termination::NAMES.to_vec())?;
    m.add("TRAJECTORY_KEYS", Trajectory::CHANNEL_NAMES.to_vec())?;
    Ok(())
}
