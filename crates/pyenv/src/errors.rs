//! The Python exceptions, the mapping of the core's errors onto them, and
//! the guards that keep a panic from reaching Python.

use std::any::Any;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use fvvha_plant::{Error, PolicyError};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

create_exception!(
    _core,
    InvalidParameterError,
    PyValueError,
    "A plant parameter is unknown, out of range or inconsistent."
);
create_exception!(_core, InvalidInputError, PyValueError, "An action, option or configuration value is invalid.");
create_exception!(_core, ParameterFileError, PyValueError, "A parameter file could not be read or parsed.");
create_exception!(_core, GainFileError, PyValueError, "A gain file could not be read or parsed.");
create_exception!(_core, NumericalFailureError, PyRuntimeError, "The simulation produced a non-finite state.");
create_exception!(
    _core,
    PolicyFileError,
    PyValueError,
    "A policy file is missing, truncated, altered or inconsistent (shapes, non-finite weights)."
);

/// A core error as the Python exception of its kind.
pub(crate) trait IntoPyErr {
    fn into_py_err(self) -> PyErr;
}

impl IntoPyErr for Error {
    fn into_py_err(self) -> PyErr {
        to_py(self)
    }
}

impl IntoPyErr for PolicyError {
    fn into_py_err(self) -> PyErr {
        policy_to_py(self)
    }
}

pub(crate) fn to_py(error: Error) -> PyErr {
    let message = error.to_string();
    match error {
        Error::InvalidParameter { .. } | Error::InconsistentParameters { .. } | Error::UnknownParameter(_) => {
            InvalidParameterError::new_err(message)
        }
        Error::InvalidInput { .. } | Error::InvalidChoice { .. } | Error::Config(_) => {
            InvalidInputError::new_err(message)
        }
        Error::ParameterFile { .. } => ParameterFileError::new_err(message),
        Error::GainFile { .. } => GainFileError::new_err(message),
        Error::NumericalFailure { .. } => NumericalFailureError::new_err(message),
    }
}

/// A policy error as a Python exception; the task's own errors keep theirs.
pub(crate) fn policy_to_py(error: PolicyError) -> PyErr {
    let message = error.to_string();
    match error {
        PolicyError::Task(error) => to_py(error),
        PolicyError::ObservationLength { .. }
        | PolicyError::NonFiniteObservation { .. }
        | PolicyError::TaskMismatch { .. } => InvalidInputError::new_err(message),
        PolicyError::NonFiniteAction { .. } | PolicyError::EpisodeFailed { .. } => {
            NumericalFailureError::new_err(message)
        }
        _ => PolicyFileError::new_err(message),
    }
}

create_exception!(
    _core,
    InternalError,
    PyRuntimeError,
    "A defect of the simulation core (a Rust panic), caught and named by its operation; please report it."
);

/// The operation a test asks to panic ([`inject_panic`]); checked only while
/// [`PANIC_INJECTION_ON`] is set, so the normal path costs one atomic load.
static PANIC_INJECTION: Mutex<Option<String>> = Mutex::new(None);
static PANIC_INJECTION_ON: AtomicBool = AtomicBool::new(false);

/// Panics if a test asked `operation` to panic.
fn injected_panic(operation: &str) {
    if PANIC_INJECTION_ON.load(Ordering::Relaxed) {
        let target = PANIC_INJECTION.lock().map(|t| t.clone()).unwrap_or_default();
        if target.as_deref() == Some(operation) {
            panic!("panic injected into {operation}");
        }
    }
}

fn panic_text(panic: &(dyn Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".to_string())
}

/// Runs the body of the entry point `operation`, turning a panic into
/// [`InternalError`] with the operation's name.
pub(crate) fn guarded<T>(operation: &'static str, body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        injected_panic(operation);
        body()
    }));
    outcome.unwrap_or_else(|panic| {
        Err(InternalError::new_err(format!(
            "internal error in {operation} (please report it): {}",
            panic_text(panic.as_ref())
        )))
    })
}

/// Runs `f` with the GIL released. A panic is caught on the released side
/// and resumed with the GIL held again, for the entry point's [`guarded`].
pub(crate) fn detached<T: Send, E: IntoPyErr + Send>(
    py: Python<'_>,
    f: impl FnOnce() -> Result<T, E> + Send,
) -> PyResult<T> {
    let outcome = py.detach(|| {
        catch_unwind(AssertUnwindSafe(|| {
            injected_panic("detached");
            f()
        }))
    });
    match outcome {
        Ok(result) => result.map_err(IntoPyErr::into_py_err),
        Err(panic) => resume_unwind(panic),
    }
}

/// For the tests of the guards: the entry point `operation` (as the
/// [`InternalError`] names it, or "detached" for any work with the GIL
/// released) panics on its next calls until this is called with None.
#[pyfunction]
#[pyo3(name = "_inject_panic", signature = (operation))]
pub(crate) fn inject_panic(operation: Option<String>) {
    PANIC_INJECTION_ON.store(operation.is_some(), Ordering::Relaxed);
    if let Ok(mut target) = PANIC_INJECTION.lock() {
        *target = operation;
    }
}
