//! The Python exceptions, the mapping of the core's errors onto them, and
//! the guards that keep a panic from reaching Python.

use std::any::Any;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use fvvha_plant::{Error, PolicyError};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};
use pyo3::PyTypeInfo;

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

create_exception!(
    _core,
    SnapshotError,
    PyValueError,
    "A pickled environment state is truncated, altered or of another version."
);

/// The attributes every exception of this module carries (None where they do
/// not apply): `field` (the argument, parameter or configuration entry),
/// `fields` (all of them, for a constraint between several), `value`,
/// `allowed` and `path` (of a file).
pub(crate) const ERROR_ATTRIBUTES: [&str; 5] = ["field", "fields", "value", "allowed", "path"];

/// An offending value as Python sees it.
pub(crate) enum Value {
    None,
    Number(f64),
    Text(String),
    Pair(f64, f64),
    /// The Python object itself (an entry of a configuration).
    Object(Py<PyAny>),
}

/// What an error names, set as attributes on its Python exception.
#[derive(Default)]
pub(crate) struct Details {
    pub fields: Vec<String>,
    pub value: Option<Value>,
    pub allowed: Option<String>,
    pub path: Option<String>,
}

impl Details {
    pub(crate) fn field(field: impl Into<String>, value: Value, allowed: impl Into<String>) -> Self {
        Self { fields: vec![field.into()], value: Some(value), allowed: Some(allowed.into()), path: None }
    }
    fn fields(fields: &[&str], allowed: impl Into<String>) -> Self {
        Self {
            fields: fields.iter().map(|f| f.to_string()).collect(),
            allowed: Some(allowed.into()),
            ..Self::default()
        }
    }
    fn path(path: &str) -> Self {
        Self { path: Some(path.to_string()), ..Self::default() }
    }
}

/// The exception `T` with `message` and the attributes of `details`.
pub(crate) fn raise<T: PyTypeInfo>(message: String, details: Details) -> PyErr {
    Python::attach(|py| raise_as(&T::type_object(py), message, details))
}

/// The exception of class `class` with `message` and the attributes of `details`.
fn raise_as(class: &Bound<'_, PyType>, message: String, details: Details) -> PyErr {
    let py = class.py();
    {
        let error = PyErr::from_type(class.clone(), message);
        let exception = error.value(py);
        let value = match details.value {
            None | Some(Value::None) => py.None(),
            Some(Value::Number(v)) => v.into_pyobject(py).map(|v| v.into_any().unbind()).unwrap_or_else(|_| py.None()),
            Some(Value::Text(v)) => v.into_pyobject(py).map(|v| v.into_any().unbind()).unwrap_or_else(|_| py.None()),
            Some(Value::Object(object)) => object,
            Some(Value::Pair(a, b)) => {
                (a, b).into_pyobject(py).map(|v| v.into_any().unbind()).unwrap_or_else(|_| py.None())
            }
        };
        let fields = PyTuple::new(py, &details.fields).map(|t| t.into_any().unbind()).unwrap_or_else(|_| py.None());
        let attributes = [
            ("field", details.fields.first().map(|f| f.into_pyobject(py).map(|f| f.into_any().unbind())).transpose()),
            ("fields", Ok(Some(fields))),
            ("value", Ok(Some(value))),
            ("allowed", details.allowed.map(|a| a.into_pyobject(py).map(|a| a.into_any().unbind())).transpose()),
            ("path", details.path.map(|p| p.into_pyobject(py).map(|p| p.into_any().unbind())).transpose()),
        ];
        for (name, attribute) in attributes {
            let attribute = attribute.ok().flatten().unwrap_or_else(|| py.None());
            // Setting an attribute on a fresh exception cannot fail; if it did,
            // the exception would still carry its message.
            let _ = exception.setattr(name, attribute);
        }
        error
    }
}

/// `InvalidTypeError` (an `InvalidInputError` and a `TypeError`): a value
/// of the wrong type, naming `field`, its `value` and what is `allowed`.
pub(crate) fn invalid_type(field: &str, value: Value, allowed: &str, message: String) -> PyErr {
    Python::attach(|py| match invalid_type_class(py) {
        Ok(class) => raise_as(class, message, Details::field(field, value, allowed)),
        Err(error) => error,
    })
}

/// The class `InvalidTypeError(InvalidInputError, TypeError)`, made once.
pub(crate) fn invalid_type_class(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    static CLASS: PyOnceLock<Py<PyType>> = PyOnceLock::new();
    CLASS
        .get_or_try_init(py, || {
            let bases = PyTuple::new(py, [py.get_type::<InvalidInputError>(), py.get_type::<PyTypeError>()])?;
            let namespace = PyDict::new(py);
            namespace.set_item("__doc__", "An option or configuration value of the wrong type.")?;
            namespace.set_item("__module__", "fvvha_gym._core")?;
            let class = py.get_type::<PyType>().call1(("InvalidTypeError", bases, namespace))?;
            Ok::<_, PyErr>(class.cast_into::<PyType>()?.unbind())
        })
        .map(|class| class.bind(py))
}

/// `InvalidInputError` naming `field`, its `value` and what is `allowed`.
pub(crate) fn invalid_input(field: &str, value: Value, allowed: &str, message: String) -> PyErr {
    raise::<InvalidInputError>(message, Details::field(field, value, allowed))
}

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
        Error::InvalidParameter { field, value, allowed } => {
            raise::<InvalidParameterError>(message, Details::field(field, Value::Number(value), allowed))
        }
        Error::InconsistentParameters { fields, reason } => {
            raise::<InvalidParameterError>(message, Details::fields(fields, reason))
        }
        Error::UnknownParameter { field } => raise::<InvalidParameterError>(
            message,
            Details::field(field, Value::None, "a name of fvvha_gym.parameter_info()"),
        ),
        Error::InvalidInput { name, value, allowed } => {
            raise::<InvalidInputError>(message, Details::field(name, Value::Number(value), allowed))
        }
        Error::InvalidChoice { name, value, allowed } => {
            raise::<InvalidInputError>(message, Details::field(name, Value::Text(value), allowed))
        }
        Error::IncompatibleOptions { fields, reason } => {
            raise::<InvalidInputError>(message, Details::fields(fields, reason))
        }
        Error::InvalidRange { field, low, high, allowed } => raise::<InvalidInputError>(
            message,
            Details::field(format!("randomize.{field}"), Value::Pair(low, high), allowed),
        ),
        Error::InfeasibleRandomization { fields, corner, reason } => raise::<InvalidInputError>(
            message,
            Details {
                fields: fields.iter().map(|f| format!("randomize.{f}")).collect(),
                value: Some(Value::Text(corner)),
                allowed: Some(reason),
                path: None,
            },
        ),
        Error::ParameterFile { path, .. } => raise::<ParameterFileError>(message, Details::path(&path)),
        Error::GainFile { path, .. } => raise::<GainFileError>(message, Details::path(&path)),
        Error::NumericalFailure { .. } => raise::<NumericalFailureError>(message, Details::default()),
        Error::Snapshot { .. } => raise::<SnapshotError>(message, Details::default()),
        _ => raise::<InvalidInputError>(message, Details::default()),
    }
}

/// A policy error as a Python exception; the task's own errors keep theirs.
pub(crate) fn policy_to_py(error: PolicyError) -> PyErr {
    let message = error.to_string();
    match error {
        PolicyError::Task(error) => to_py(error),
        PolicyError::ObservationLength { expected, found } => raise::<InvalidInputError>(
            message,
            Details::field("obs", Value::Number(found as f64), format!("{expected} entries")),
        ),
        PolicyError::NonFiniteObservation { name, value, .. } => {
            raise::<InvalidInputError>(message, Details::field(format!("obs.{name}"), Value::Number(value), "finite"))
        }
        PolicyError::TaskMismatch { .. } => raise::<InvalidInputError>(message, Details::default()),
        PolicyError::NonFiniteAction { .. } | PolicyError::EpisodeFailed { .. } => {
            raise::<NumericalFailureError>(message, Details::default())
        }
        PolicyError::Io { path, .. }
        | PolicyError::Container { path, .. }
        | PolicyError::Metadata { path, .. }
        | PolicyError::MissingTensor { path, .. }
        | PolicyError::TensorShape { path, .. }
        | PolicyError::TensorValue { path, .. } => raise::<PolicyFileError>(message, Details::path(&path)),
        _ => raise::<PolicyFileError>(message, Details::default()),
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
