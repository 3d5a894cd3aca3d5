//! `NativePolicy`: an exported policy evaluated in Rust.

use fvvha_plant::{Policy, PolicyError};
use numpy::ndarray::{Array2, ArrayView2};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::convert::to_python;
use crate::errors::{detached, guarded, invalid_input, policy_to_py, Value};

/// An exported policy (`python -m agents.export`), evaluated in Rust.
#[pyclass(module = "fvvha_gym._core")]
pub(crate) struct NativePolicy {
    pub(crate) policy: Policy,
}

#[pymethods]
impl NativePolicy {
    /// Loads and checks the policy file at `path`.
    #[new]
    fn new(path: std::path::PathBuf) -> PyResult<Self> {
        guarded("NativePolicy()", || Policy::load(&path).map(|policy| Self { policy }).map_err(policy_to_py))
    }

    #[getter]
    fn name(&self) -> PyResult<String> {
        guarded("NativePolicy.name", || Ok(self.policy.name().to_string()))
    }
    #[getter]
    fn algorithm(&self) -> PyResult<String> {
        guarded("NativePolicy.algorithm", || Ok(self.policy.metadata().algorithm.clone()))
    }
    #[getter]
    fn env_id(&self) -> PyResult<String> {
        guarded("NativePolicy.env_id", || Ok(self.policy.metadata().env_id.clone()))
    }
    /// The keyword arguments of the training run, as the file records them.
    #[getter]
    fn env_kwargs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded("NativePolicy.env_kwargs", || to_python(py, &self.policy.metadata().env_kwargs))
    }
    /// The resolved task configuration of the training run.
    #[getter]
    fn task_config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded("NativePolicy.task_config", || to_python(py, self.policy.task_config()))
    }
    #[getter]
    fn observation_names(&self) -> PyResult<Vec<String>> {
        guarded("NativePolicy.observation_names", || Ok(self.policy.observation_names().to_vec()))
    }
    #[getter]
    fn obs_dim(&self) -> PyResult<usize> {
        guarded("NativePolicy.obs_dim", || Ok(self.policy.obs_dim()))
    }
    #[getter]
    fn action_dim(&self) -> PyResult<usize> {
        guarded("NativePolicy.action_dim", || Ok(self.policy.action_dim()))
    }
    #[getter]
    fn layer_sizes(&self) -> PyResult<Vec<usize>> {
        guarded("NativePolicy.layer_sizes", || Ok(self.policy.layer_sizes()))
    }

    /// The actions of a batch of raw observations (rows, float32 or float64,
    /// read in place), with the GIL released; float64 actions.
    fn predict<'py>(
        &mut self,
        py: Python<'py>,
        observations: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guarded("NativePolicy.predict", || {
            if let Ok(observations) = observations.extract::<PyReadonlyArray2<'py, f64>>() {
                self.predict_rows(py, observations.as_array())
            } else if let Ok(observations) = observations.extract::<PyReadonlyArray2<'py, f32>>() {
                self.predict_rows(py, observations.as_array())
            } else {
                Err(invalid_input(
                    "obs",
                    Value::None,
                    "a 2-d float32 or float64 array",
                    "obs must be a 2-d float32 or float64 array".into(),
                ))
            }
        })
    }
}

impl NativePolicy {
    fn predict_rows<'py, T: Copy + Into<f64> + Sync>(
        &mut self,
        py: Python<'py>,
        observations: ArrayView2<'_, T>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (rows, columns) = observations.dim();
        let (obs_dim, action_dim) = (self.policy.obs_dim(), self.policy.action_dim());
        if columns != obs_dim {
            return Err(policy_to_py(PolicyError::ObservationLength { expected: obs_dim, found: columns }));
        }
        let policy = &mut self.policy;
        let actions = detached(py, move || -> Result<_, PolicyError> {
            let mut actions = Array2::<f64>::zeros((rows, action_dim));
            let mut row_values = vec![0.0; obs_dim];
            for (row, (observation, mut action)) in observations.rows().into_iter().zip(actions.rows_mut()).enumerate()
            {
                row_values.iter_mut().zip(observation).for_each(|(v, &o)| *v = o.into());
                match policy.act(&row_values) {
                    Ok(values) => action.iter_mut().zip(values).for_each(|(a, v)| *a = *v),
                    Err(e) => return Ok(Err((row, e))),
                }
            }
            Ok(Ok(actions))
        })?;
        actions.map(|actions| actions.into_pyarray(py)).map_err(|(row, e)| {
            let message = format!("observation row {row}: {e}");
            match e {
                PolicyError::NonFiniteObservation { name, value, .. } => {
                    invalid_input(&format!("obs.{name}"), Value::Number(value), "finite", message)
                }
                _ => invalid_input("obs", Value::None, "finite observations of the policy's length", message),
            }
        })
    }
}
