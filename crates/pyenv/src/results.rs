//! The typed results and modes that cross the boundary with a batch's
//! steps: the autoreset mode, a vector step's summary, a cycle's metrics.

use fvvha_plant::closed_loop::metrics::CycleMetrics;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// When an environment of the batch resets itself after its episode ended
/// (Gymnasium's `AutoresetMode`).
#[pyclass(eq, eq_int, frozen, from_py_object, module = "fvvha_gym._core")]
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Autoreset {
    /// Never: the caller resets (single environments).
    Disabled,
    /// Gymnasium's NEXT_STEP: the step after the end returns the reset.
    NextStep,
    /// SB3's and Gymnasium's SAME_STEP: the ending step returns the reset
    /// observation and the final one separately.
    SameStep,
}

/// What `__reduce__` returns: a callable and its arguments.
type Reduced<'py> = (Bound<'py, PyAny>, (Bound<'py, PyAny>, &'static str));

#[pymethods]
impl Autoreset {
    /// Pickled by name, as the class attribute it is.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Reduced<'py>> {
        let name = match self {
            Self::Disabled => "Disabled",
            Self::NextStep => "NextStep",
            Self::SameStep => "SameStep",
        };
        Ok((py.import("builtins")?.getattr("getattr")?, (py.get_type::<Self>().into_any(), name)))
    }
}

/// What `TaskBatch.step_into` returns besides the arrays it writes.
#[pyclass(frozen, get_all, module = "fvvha_gym._core")]
#[derive(Default)]
pub(crate) struct StepSummary {
    /// Some environment completed an engine cycle.
    pub(crate) any_cycle: bool,
    /// Some environment's episode was reset by SAME_STEP (its final
    /// observation is in `outputs["final_obs"]`).
    pub(crate) any_final: bool,
    /// Every environment stepped (none was reset by NEXT_STEP or left alone).
    pub(crate) all_stepped: bool,
    /// Per environment, why its episode terminated (one of
    /// `TERMINATION_REASONS`); None when no episode terminated.
    pub(crate) terminations: Option<Vec<Option<&'static str>>>,
    /// Per environment, the message of its numerical failure; None when no
    /// episode failed.
    pub(crate) failures: Option<Vec<Option<String>>>,
}

/// `info["cycle"]`: the metrics by name, a metric the cycle could not
/// measure (NaN in the core) as None.
pub(crate) fn cycle_info<'py>(py: Python<'py>, metrics: &CycleMetrics) -> PyResult<Bound<'py, PyDict>> {
    let info = PyDict::new(py);
    for (name, value) in CycleMetrics::NAMES.into_iter().zip(metrics.to_array()) {
        if value.is_nan() {
            info.set_item(name, py.None())?;
        } else {
            info.set_item(name, value)?;
        }
    }
    Ok(info)
}
