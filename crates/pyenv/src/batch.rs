//! `TaskBatch`: `num_envs` RL tasks stepped together on a thread pool with
//! the GIL released, behind the single and vector environments.

use std::collections::BTreeMap;

use fvvha_plant::closed_loop::metrics::CycleMetrics;
use fvvha_plant::task::{Termination, GAIN_FACTOR_NAMES, OBSERVATION_NAMES};
use fvvha_plant::{Error, Task, TaskConfig};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use crate::errors::{detached, guarded, to_py, InvalidInputError};
use crate::params::params_map;

/// The most environments of one batch and threads of its pool.
const MAX_ENVS: usize = 65_536;
const MAX_THREADS: usize = 1024;

/// When an environment of the batch resets itself after its episode ended.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Autoreset {
    /// Never: the caller resets (single environments).
    Disabled,
    /// Gymnasium's NEXT_STEP: the step after the end returns the reset.
    NextStep,
    /// SB3's and Gymnasium's SAME_STEP: the ending step returns the reset
    /// observation and the final one separately.
    SameStep,
}

/// `num_envs` tasks stepped together, in parallel, with the GIL released.
#[pyclass(module = "fvvha_gym._core")]
pub(crate) struct TaskBatch {
    tasks: Vec<Task>,
    autoreset: Autoreset,
    needs_reset: Vec<bool>,
    pool: Option<rayon::ThreadPool>,
}

const TERMINATION_NONE: i8 = 0;
pub(crate) const TERMINATION_LIFT_ERROR: i8 = 1;
pub(crate) const TERMINATION_NUMERICAL_FAILURE: i8 = 2;

impl TaskBatch {
    fn obs_dim(&self) -> usize {
        self.tasks[0].obs_dim()
    }

    fn observations(&self) -> Array2<f32> {
        let d = self.obs_dim();
        let mut obs = Array2::zeros((self.tasks.len(), d));
        for (mut row, task) in obs.rows_mut().into_iter().zip(&self.tasks) {
            row.as_slice_mut()
                .expect("rows of a standard-layout array are contiguous")
                .copy_from_slice(task.observation());
        }
        obs
    }

    /// Runs `f` over all tasks on the batch's pool, or on the calling thread
    /// with one thread or a batch too small to share: handing work to the pool
    /// costs tens of microseconds, more than a few environments' steps gain.
    fn for_each<R: Send>(
        &mut self,
        py: Python<'_>,
        f: impl Fn(usize, &mut Task, &mut bool) -> Result<R, Error> + Send + Sync,
    ) -> PyResult<Vec<R>> {
        let (tasks, flags) = (&mut self.tasks, &mut self.needs_reset);
        let pool = self.pool.as_ref().filter(|pool| tasks.len() >= 4 * pool.current_num_threads());
        detached(py, move || match pool {
            Some(pool) => pool.install(|| {
                tasks.par_iter_mut().zip(flags.par_iter_mut()).enumerate().map(|(i, (t, r))| f(i, t, r)).collect()
            }),
            None => tasks.iter_mut().zip(flags.iter_mut()).enumerate().map(|(i, (t, r))| f(i, t, r)).collect(),
        })
    }
}

#[pymethods]
impl TaskBatch {
    /// One task per JSON configuration; `autoreset` is "disabled",
    /// "next_step" or "same_step"; `num_threads` None uses every core.
    #[new]
    #[pyo3(signature = (configs, autoreset, num_threads=None))]
    fn new(configs: Vec<String>, autoreset: &str, num_threads: Option<usize>) -> PyResult<Self> {
        guarded("TaskBatch()", || Self::build(configs, autoreset, num_threads))
    }

    #[getter]
    fn num_envs(&self) -> PyResult<usize> {
        guarded("TaskBatch.num_envs", || Ok(self.tasks.len()))
    }
    #[getter]
    fn num_threads(&self) -> PyResult<usize> {
        guarded("TaskBatch.num_threads", || Ok(self.pool.as_ref().map_or(1, |p| p.current_num_threads())))
    }
    #[getter(obs_dim)]
    fn py_obs_dim(&self) -> PyResult<usize> {
        guarded("TaskBatch.obs_dim", || Ok(self.obs_dim()))
    }
    #[getter]
    fn action_dim(&self) -> PyResult<usize> {
        guarded("TaskBatch.action_dim", || Ok(self.tasks[0].action_dim()))
    }
    #[getter]
    fn observation_names(&self) -> PyResult<Vec<&'static str>> {
        guarded("TaskBatch.observation_names", || {
            let gains = if self.obs_dim() > OBSERVATION_NAMES.len() { &GAIN_FACTOR_NAMES[..] } else { &[] };
            Ok(OBSERVATION_NAMES.iter().chain(gains).copied().collect())
        })
    }
    /// Engine cycles per episode of each environment.
    #[getter]
    fn cycles(&self) -> PyResult<Vec<u64>> {
        guarded("TaskBatch.cycles", || Ok(self.tasks.iter().map(Task::cycles).collect()))
    }
    /// The true (possibly randomized) plant parameters of each environment's episode.
    fn true_params(&self) -> PyResult<Vec<BTreeMap<&'static str, f64>>> {
        guarded("TaskBatch.true_params", || Ok(self.tasks.iter().map(|t| params_map(t.sim().params())).collect()))
    }
    /// Cycle specifications of each environment's episode (rpm, max_lift \[m\], ...).
    fn schedules(&self) -> PyResult<Vec<Vec<[f64; 5]>>> {
        guarded("TaskBatch.schedules", || {
            let spec = |c: &fvvha_plant::CycleSpec| [c.rpm, c.max_lift, c.open_angle, c.duration, c.ramp];
            Ok(self.tasks.iter().map(|t| t.sim().schedule().cycles().iter().map(spec).collect()).collect())
        })
    }

    /// Resets the environments whose `mask` entry is true (all when None);
    /// `seeds[i]` None continues environment i's seed stream. Returns the
    /// observations of every environment.
    #[pyo3(signature = (seeds, mask=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<Option<u64>>,
        mask: Option<Vec<bool>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        guarded("TaskBatch.reset", || {
            let n = self.tasks.len();
            if seeds.len() != n || mask.as_ref().is_some_and(|m| m.len() != n) {
                return Err(InvalidInputError::new_err(format!("seeds and mask need one entry per environment ({n})")));
            }
            let mask = mask.unwrap_or_else(|| vec![true; n]);
            self.for_each(py, |i, task, needs_reset| {
                if mask[i] {
                    *needs_reset = false;
                    task.reset(seeds[i])?;
                }
                Ok(())
            })?;
            Ok(self.observations().into_pyarray(py))
        })
    }

    /// The step of a batch of one environment without autoreset (the single
    /// environment's fast path: no arrays but the observation).
    fn step_one<'py>(&mut self, py: Python<'py>, action: Vec<f64>) -> PyResult<SingleStep<'py>> {
        guarded("TaskBatch.step_one", || {
            if self.tasks.len() != 1 || self.autoreset != Autoreset::Disabled {
                return Err(InvalidInputError::new_err("step_one needs a batch of one environment without autoreset"));
            }
            let task = &mut self.tasks[0];
            let o = detached(py, || task.step(&action))?;
            let obs = PyArray1::from_slice(py, task.observation());
            let values = [o.tracking, o.effort, o.seating, o.lift, o.reference, o.command];
            let cycle = o.completed_cycle.map(|c| c.to_array());
            let (code, message) = termination_code(o.terminated);
            Ok((obs, o.reward, code != TERMINATION_NONE, o.truncated, values, cycle, code, message))
        })
    }

    /// Steps every environment with its row of `actions` (shape
    /// num_envs x action_dim). Returns a dict of arrays, one entry per
    /// environment: obs, reward, terminated, truncated, the reward terms,
    /// lift/reference/command, cycle metrics with their mask, termination
    /// codes and messages, and the autoreset mask / final observations.
    fn step<'py>(&mut self, py: Python<'py>, actions: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyDict>> {
        guarded("TaskBatch.step", || self.step_all(py, actions))
    }
}

impl TaskBatch {
    fn build(configs: Vec<String>, autoreset: &str, num_threads: Option<usize>) -> PyResult<Self> {
        if configs.is_empty() || configs.len() > MAX_ENVS {
            return Err(InvalidInputError::new_err(format!(
                "num_envs must be in [1, {MAX_ENVS}], got {}",
                configs.len()
            )));
        }
        let autoreset = match autoreset {
            "disabled" => Autoreset::Disabled,
            "next_step" => Autoreset::NextStep,
            "same_step" => Autoreset::SameStep,
            other => {
                return Err(InvalidInputError::new_err(format!(
                    "autoreset must be \"disabled\", \"next_step\" or \"same_step\", not {other:?}"
                )))
            }
        };
        let pool = match num_threads {
            Some(n) if n == 0 || n > MAX_THREADS => {
                return Err(InvalidInputError::new_err(format!("num_threads must be in [1, {MAX_THREADS}], got {n}")))
            }
            Some(1) => None,
            Some(n) => Some(n),
            None => (rayon::current_num_threads() > 1).then(|| rayon::current_num_threads().min(MAX_THREADS)),
        };
        let tasks = configs
            .iter()
            .map(|c| TaskConfig::from_json(c).and_then(Task::new))
            .collect::<Result<Vec<_>, _>>()
            .map_err(to_py)?;
        if tasks.iter().any(|t| t.obs_dim() != tasks[0].obs_dim() || t.action_dim() != tasks[0].action_dim()) {
            return Err(InvalidInputError::new_err("all environments of a batch need the same action_mode"));
        }
        let pool = pool
            .map(|n| rayon::ThreadPoolBuilder::new().num_threads(n).build())
            .transpose()
            .map_err(|e| PyRuntimeError::new_err(format!("could not start the thread pool: {e}")))?;
        Ok(Self { needs_reset: vec![false; tasks.len()], tasks, autoreset, pool })
    }

    fn step_all<'py>(&mut self, py: Python<'py>, actions: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyDict>> {
        let n = self.tasks.len();
        let actions = actions.as_array();
        let shape = actions.shape();
        let action_dim = self.tasks[0].action_dim();
        if shape != [n, action_dim] {
            return Err(InvalidInputError::new_err(format!(
                "action has shape {shape:?}, expected [{n}, {action_dim}] (num_envs x action_dim)"
            )));
        }
        let rows: Vec<Vec<f64>> = actions.rows().into_iter().map(|r| r.to_vec()).collect();
        for (i, (task, a)) in self.tasks.iter().zip(&rows).enumerate() {
            task.check_action(a).map_err(|e| InvalidInputError::new_err(format!("environment {i}: {e}")))?;
        }
        let autoreset = self.autoreset;
        let d = self.obs_dim();
        let results = self.for_each(py, |i, task, needs_reset| {
            if *needs_reset {
                *needs_reset = false;
                task.reset(None)?;
                return Ok((None, None)); // the NEXT_STEP reset step
            }
            let outcome = task.step(&rows[i])?;
            let done = outcome.terminated.is_some() || outcome.truncated;
            let mut final_obs = None;
            if done && autoreset == Autoreset::NextStep {
                *needs_reset = true;
            } else if done && autoreset == Autoreset::SameStep {
                final_obs = Some(task.observation().to_vec());
                task.reset(None)?;
            }
            Ok((Some(outcome), final_obs))
        })?;

        let f64s = || Array1::<f64>::zeros(n);
        let bools = || Array1::<bool>::from_elem(n, false);
        let (mut reward, mut tracking, mut effort, mut seating) = (f64s(), f64s(), f64s(), f64s());
        let (mut lift, mut reference, mut command) = (f64s(), f64s(), f64s());
        let (mut terminated, mut truncated, mut was_reset, mut cycle_mask, mut final_mask) =
            (bools(), bools(), bools(), bools(), bools());
        let mut codes = Array1::<i8>::zeros(n);
        let mut cycle = Array2::<f64>::from_elem((n, CycleMetrics::NAMES.len()), f64::NAN);
        let mut final_obs = Array2::<f32>::zeros((n, d));
        let mut messages: Vec<Option<String>> = vec![None; n];
        for (i, (row, last)) in results.into_iter().enumerate() {
            if let Some(last) = last {
                final_mask[i] = true;
                final_obs.row_mut(i).iter_mut().zip(last).for_each(|(o, v)| *o = v);
            }
            let Some(o) = row else {
                was_reset[i] = true;
                continue;
            };
            (reward[i], tracking[i], effort[i], seating[i]) = (o.reward, o.tracking, o.effort, o.seating);
            (lift[i], reference[i], command[i]) = (o.lift, o.reference, o.command);
            truncated[i] = o.truncated;
            terminated[i] = o.terminated.is_some();
            (codes[i], messages[i]) = termination_code(o.terminated);
            if let Some(c) = o.completed_cycle {
                cycle_mask[i] = true;
                cycle.row_mut(i).iter_mut().zip(c.to_array()).for_each(|(o, v)| *o = v);
            }
        }
        let out = PyDict::new(py);
        out.set_item("obs", self.observations().into_pyarray(py))?;
        for (key, values) in [
            ("reward", reward),
            ("tracking", tracking),
            ("effort", effort),
            ("seating", seating),
            ("lift", lift),
            ("reference", reference),
            ("command", command),
        ] {
            out.set_item(key, values.into_pyarray(py))?;
        }
        for (key, values) in [
            ("terminated", terminated),
            ("truncated", truncated),
            ("was_reset", was_reset),
            ("cycle_mask", cycle_mask),
            ("final_mask", final_mask),
        ] {
            out.set_item(key, values.into_pyarray(py))?;
        }
        out.set_item("termination", codes.into_pyarray(py))?;
        out.set_item("cycle", cycle.into_pyarray(py))?;
        out.set_item("final_obs", final_obs.into_pyarray(py))?;
        out.set_item("failure", messages)?;
        Ok(out)
    }
}

/// The termination as a code for Python and, for a numerical failure, its message.
pub(crate) fn termination_code(termination: Option<Termination>) -> (i8, Option<String>) {
    match termination {
        None => (TERMINATION_NONE, None),
        Some(Termination::LiftError) => (TERMINATION_LIFT_ERROR, None),
        Some(Termination::NumericalFailure(message)) => (TERMINATION_NUMERICAL_FAILURE, Some(message)),
    }
}

/// What `TaskBatch.step_one` returns: obs, reward, terminated, truncated,
/// (tracking, effort, seating, lift, reference, command), the completed
/// cycle's metrics, the termination code and a failure message.
type SingleStep<'py> = (
    Bound<'py, PyArray1<f32>>,
    f64,
    bool,
    bool,
    [f64; 6],
    Option<[f64; CycleMetrics::NAMES.len()]>,
    i8,
    Option<String>,
);
