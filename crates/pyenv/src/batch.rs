//! `TaskBatch`: `num_envs` RL tasks stepped together on a thread pool with
//! the GIL released, behind the single and vector environments.

use std::collections::BTreeMap;

use fvvha_plant::closed_loop::metrics::CycleMetrics;
use fvvha_plant::task::batch::StepScratch;
use fvvha_plant::task::{StepOutcome, Termination};
use fvvha_plant::{Error, Task, TaskConfig};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use rayon::prelude::*;

use crate::convert::from_python;
use crate::errors::{detached, guarded, invalid_input, to_py, Value};
use crate::params::params_map;
use crate::results::{cycle_info, Autoreset, StepSummary};

/// The most environments of one batch and threads of its pool.
const MAX_ENVS: usize = 65_536;
const MAX_THREADS: usize = 1024;

/// `num_envs` tasks stepped together, in parallel, with the GIL released.
#[pyclass(module = "fvvha_gym._core")]
pub(crate) struct TaskBatch {
    tasks: Vec<Task>,
    autoreset: Autoreset,
    /// Per task, its episode ended: NEXT_STEP resets it on the next step;
    /// without autoreset, steps leave it alone until it is reset.
    ended: Vec<bool>,
    /// The threads asked for (None: every core), to rebuild the pool of a copy.
    num_threads: Option<usize>,
    pool: Option<rayon::ThreadPool>,
    /// The actions of a step as f64, kept between steps (num_envs x action_dim).
    actions: Vec<f64>,
    outputs: Outputs,
    /// What each thread's share of the tasks keeps during a step, reused.
    scratch: Vec<StepScratch>,
}

/// The arrays `step_into` writes in place, created once per batch.
struct Outputs {
    /// (num_envs, obs_dim) float32.
    obs: Py<PyArray2<f32>>,
    /// (VALUE_ROWS.len(), num_envs) float64: one row per name of [`VALUE_ROWS`].
    values: Py<PyArray2<f64>>,
    /// (FLAG_ROWS.len(), num_envs) bool: one row per name of [`FLAG_ROWS`].
    flags: Py<PyArray2<bool>>,
    /// (num_envs, cycle metrics): the completed cycle's metrics, NaN where none.
    cycle: Py<PyArray2<f64>>,
    /// (num_envs, obs_dim) float32: the final observation of an episode that
    /// SAME_STEP reset.
    final_obs: Py<PyArray2<f32>>,
}

/// The rows of `outputs["values"]`: the step's values by name.
pub(crate) const VALUE_ROWS: [&str; StepOutcome::VALUE_NAMES.len()] = StepOutcome::VALUE_NAMES;
/// The rows of `outputs["flags"]`, in the order of [`StepFlags::row`]:
/// `stepped` is false for a task that the step reset (NEXT_STEP) or left
/// alone (its episode ended, no autoreset).
pub(crate) const FLAG_ROWS: [&str; 5] = ["terminated", "truncated", "stepped", "cycle", "final"];

/// The flags of one task's step.
struct StepFlags {
    terminated: bool,
    truncated: bool,
    stepped: bool,
    cycle: bool,
    final_obs: bool,
}

impl StepFlags {
    /// The column of `outputs["flags"]`, in the order of [`FLAG_ROWS`].
    fn row(&self) -> [bool; 5] {
        [self.terminated, self.truncated, self.stepped, self.cycle, self.final_obs]
    }
}

impl Outputs {
    fn new(py: Python<'_>, n: usize, obs_dim: usize) -> Self {
        Self {
            obs: PyArray2::zeros(py, (n, obs_dim), false).unbind(),
            values: PyArray2::zeros(py, (VALUE_ROWS.len(), n), false).unbind(),
            flags: PyArray2::from_owned_array(py, Array2::from_elem((FLAG_ROWS.len(), n), false)).unbind(),
            cycle: PyArray2::from_owned_array(py, Array2::from_elem((n, CycleMetrics::NAMES.len()), f64::NAN)).unbind(),
            final_obs: PyArray2::zeros(py, (n, obs_dim), false).unbind(),
        }
    }
}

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
        for_each(py, &mut self.tasks, &mut self.ended, self.pool.as_ref(), f)
    }
}

/// [`TaskBatch::for_each`] on the batch's parts, so that `f` may borrow its other fields.
fn for_each<R: Send>(
    py: Python<'_>,
    tasks: &mut [Task],
    flags: &mut [bool],
    pool: Option<&rayon::ThreadPool>,
    f: impl Fn(usize, &mut Task, &mut bool) -> Result<R, Error> + Send + Sync,
) -> PyResult<Vec<R>> {
    let pool = pool.filter(|pool| tasks.len() >= 4 * pool.current_num_threads());
    detached(py, move || match pool {
        Some(pool) => pool.install(|| {
            tasks.par_iter_mut().zip(flags.par_iter_mut()).enumerate().map(|(i, (t, r))| f(i, t, r)).collect()
        }),
        None => tasks.iter_mut().zip(flags.iter_mut()).enumerate().map(|(i, (t, r))| f(i, t, r)).collect(),
    })
}

#[pymethods]
impl TaskBatch {
    /// One task per configuration (a mapping, as `task_config` gives it);
    /// `num_threads` None uses every core.
    #[new]
    #[pyo3(signature = (configs, autoreset, num_threads=None))]
    fn new(
        py: Python<'_>,
        configs: Vec<Bound<'_, PyAny>>,
        autoreset: Autoreset,
        num_threads: Option<usize>,
    ) -> PyResult<Self> {
        guarded("TaskBatch()", || {
            if configs.is_empty() || configs.len() > MAX_ENVS {
                let n = configs.len();
                return Err(invalid_input(
                    "num_envs",
                    Value::Number(n as f64),
                    "in [1, 65536]",
                    format!("num_envs must be in [1, {MAX_ENVS}], got {n}"),
                ));
            }
            let tasks = configs
                .iter()
                .map(|c| from_python::<TaskConfig>(c, "config").and_then(|c| Task::new(c).map_err(to_py)))
                .collect::<PyResult<Vec<_>>>()?;
            Self::build(py, tasks, autoreset, num_threads)
        })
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
        guarded("TaskBatch.observation_names", || Ok(self.tasks[0].observation_names()))
    }
    /// Engine cycles per episode of each environment.
    #[getter]
    fn cycles(&self) -> PyResult<Vec<u64>> {
        guarded("TaskBatch.cycles", || Ok(self.tasks.iter().map(Task::cycles).collect()))
    }
    /// Agent steps of each environment's longest episode.
    #[getter]
    fn longest_episode_steps(&self) -> PyResult<Vec<u64>> {
        guarded("TaskBatch.longest_episode_steps", || Ok(self.tasks.iter().map(Task::longest_episode_steps).collect()))
    }
    /// Per environment, whether its episode ended (and, without autoreset,
    /// waits for a reset).
    #[getter]
    fn ended(&self) -> PyResult<Vec<bool>> {
        guarded("TaskBatch.ended", || Ok(self.ended.clone()))
    }
    /// The arrays that `step_into` writes in place: `obs`, `values` (rows
    /// `VALUE_ROWS`), `flags` (rows `FLAG_ROWS`), `cycle` (columns
    /// `CYCLE_METRIC_NAMES`) and `final_obs`; the same arrays for the life
    /// of the batch.
    #[getter]
    fn outputs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guarded("TaskBatch.outputs", || {
            let out = PyDict::new(py);
            let o = &self.outputs;
            out.set_item("obs", o.obs.bind(py))?;
            out.set_item("values", o.values.bind(py))?;
            out.set_item("flags", o.flags.bind(py))?;
            out.set_item("cycle", o.cycle.bind(py))?;
            out.set_item("final_obs", o.final_obs.bind(py))?;
            Ok(out)
        })
    }
    /// The true (possibly randomized) plant parameters of each environment's episode.
    fn true_params(&self) -> PyResult<Vec<BTreeMap<&'static str, f64>>> {
        guarded("TaskBatch.true_params", || Ok(self.tasks.iter().map(|t| params_map(t.sim().params())).collect()))
    }

    /// Resets the environments whose `mask` entry is true (all when None);
    /// `seeds[i]` None continues environment i's seed stream. Every masked
    /// environment's episode is built before any starts, so an error resets
    /// none. Returns the observations of every environment.
    #[pyo3(signature = (seeds, mask=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<Option<u64>>,
        mask: Option<Vec<bool>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        guarded("TaskBatch.reset", || {
            let n = self.tasks.len();
            for (name, length) in [("seeds", Some(seeds.len())), ("mask", mask.as_ref().map(Vec::len))] {
                if let Some(length) = length.filter(|&l| l != n) {
                    return Err(invalid_input(
                        name,
                        Value::Number(length as f64),
                        "one entry per environment",
                        format!("{name} needs one entry per environment ({n}), got {length}"),
                    ));
                }
            }
            let mask = mask.unwrap_or_else(|| vec![true; n]);
            let episodes = self.for_each(py, |i, task, _| mask[i].then(|| task.next_episode(seeds[i])).transpose())?;
            for ((task, ended), episode) in self.tasks.iter_mut().zip(&mut self.ended).zip(episodes) {
                if let Some(episode) = episode {
                    task.begin(episode);
                    *ended = false;
                }
            }
            Ok(self.observations().into_pyarray(py))
        })
    }

    /// The step of a batch of one environment without autoreset, as
    /// Gymnasium's `Env.step` returns it: `(obs, reward, terminated,
    /// truncated, info)` (the single environment's fast path).
    fn step_one<'py>(&mut self, py: Python<'py>, action: Vec<f64>) -> PyResult<SingleStep<'py>> {
        guarded("TaskBatch.step_one", || {
            if self.tasks.len() != 1 || self.autoreset != Autoreset::Disabled {
                return Err(invalid_input(
                    "step_one",
                    Value::None,
                    "a batch of one environment without autoreset",
                    "step_one needs a batch of one environment without autoreset".into(),
                ));
            }
            let task = &mut self.tasks[0];
            let o = detached(py, || task.step(&action))?;
            let obs = PyArray1::from_slice(py, task.observation());
            let info = PyDict::new(py);
            // The reward itself is not an info value.
            for (name, value) in VALUE_ROWS.into_iter().zip(o.values()).skip(1) {
                info.set_item(name, value)?;
            }
            if let Some(cycle) = &o.completed_cycle {
                info.set_item("cycle", cycle_info(py, cycle)?)?;
            }
            if let Some(termination) = &o.terminated {
                info.set_item("termination_reason", termination.name())?;
                if let Termination::NumericalFailure(message) = termination {
                    info.set_item("failure", message)?;
                }
            }
            Ok((obs, o.reward, o.terminated.is_some(), o.truncated, info))
        })
    }

    /// New copies of the last step's observations, rewards and termination
    /// and truncation flags (`outputs["obs"]`, the reward row of
    /// `outputs["values"]`, the first two rows of `outputs["flags"]`), made
    /// in one call: cheaper than four copies made in Python.
    fn copied_outputs<'py>(&self, py: Python<'py>) -> PyResult<CopiedOutputs<'py>> {
        guarded("TaskBatch.copied_outputs", || {
            let o = &self.outputs;
            // SAFETY: read only, with the GIL held and no Python code running.
            let (obs, values, flags) =
                unsafe { (o.obs.bind(py).as_array(), o.values.bind(py).as_array(), o.flags.bind(py).as_array()) };
            let row =
                |a: numpy::ndarray::ArrayView1<'_, bool>| PyArray1::from_slice(py, a.as_slice().expect("contiguous"));
            Ok((
                numpy::PyArray2::from_array(py, &obs),
                PyArray1::from_slice(py, values.row(0).as_slice().expect("contiguous")),
                row(flags.row(0)),
                row(flags.row(1)),
            ))
        })
    }

    /// Steps every environment with its row of `actions` (float32 or float64,
    /// num_envs x action_dim) and writes the results into `outputs` in place.
    /// Every action is checked before any environment steps, so an error
    /// changes none. Returns the step's [`StepSummary`].
    fn step_into(&mut self, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<StepSummary> {
        guarded("TaskBatch.step_into", || self.step_all(py, actions))
    }

    /// Pickling: every task's snapshot (its complete state), not a replay.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, BatchState<'py>)> {
        guarded("TaskBatch.__reduce__", || {
            let restore = py.import("fvvha_gym._core")?.getattr("_restore_batch")?;
            let snapshots = self.tasks.iter().map(|t| PyBytes::new(py, &t.snapshot())).collect();
            Ok((restore, (snapshots, self.autoreset, self.num_threads, self.ended.clone())))
        })
    }

    /// A copy that continues exactly as this batch (the tasks cloned).
    fn __deepcopy__(&self, py: Python<'_>, _memo: &Bound<'_, PyAny>) -> PyResult<Self> {
        guarded("TaskBatch.__deepcopy__", || {
            let mut copy = Self::build(py, self.tasks.clone(), self.autoreset, self.num_threads)?;
            copy.ended.clone_from(&self.ended);
            Ok(copy)
        })
    }
}

type CopiedOutputs<'py> =
    (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<bool>>);

/// What `TaskBatch.__reduce__` passes to [`restore_batch`].
type BatchState<'py> = (Vec<Bound<'py, PyBytes>>, Autoreset, Option<usize>, Vec<bool>);

/// Unpickles a batch from its tasks' snapshots; reads no files.
#[pyfunction]
#[pyo3(name = "_restore_batch")]
pub(crate) fn restore_batch(
    py: Python<'_>,
    snapshots: Vec<Bound<'_, PyBytes>>,
    autoreset: Autoreset,
    num_threads: Option<usize>,
    ended: Vec<bool>,
) -> PyResult<TaskBatch> {
    guarded("_restore_batch", || {
        if snapshots.is_empty() || snapshots.len() > MAX_ENVS || ended.len() != snapshots.len() {
            return Err(to_py(Error::Snapshot { message: "the batch state is incomplete".into() }));
        }
        let tasks = snapshots
            .iter()
            .map(|s| Task::from_snapshot(s.as_bytes()))
            .collect::<Result<Vec<_>, _>>()
            .map_err(to_py)?;
        let mut batch = TaskBatch::build(py, tasks, autoreset, num_threads)?;
        batch.ended = ended;
        Ok(batch)
    })
}

impl TaskBatch {
    fn build(py: Python<'_>, tasks: Vec<Task>, autoreset: Autoreset, num_threads: Option<usize>) -> PyResult<Self> {
        let pool = match num_threads {
            Some(n) if n == 0 || n > MAX_THREADS => {
                return Err(invalid_input(
                    "num_threads",
                    Value::Number(n as f64),
                    "in [1, 1024]",
                    format!("num_threads must be in [1, {MAX_THREADS}], got {n}"),
                ))
            }
            Some(1) => None,
            Some(n) => Some(n),
            None => (rayon::current_num_threads() > 1).then(|| rayon::current_num_threads().min(MAX_THREADS)),
        };
        if tasks.iter().any(|t| t.obs_dim() != tasks[0].obs_dim() || t.action_dim() != tasks[0].action_dim()) {
            return Err(invalid_input(
                "action_mode",
                Value::None,
                "the same action_mode for every environment",
                "all environments of a batch need the same action_mode".into(),
            ));
        }
        let pool = pool
            .map(|n| rayon::ThreadPoolBuilder::new().num_threads(n).build())
            .transpose()
            .map_err(|e| PyRuntimeError::new_err(format!("could not start the thread pool: {e}")))?;
        let (n, obs_dim, action_dim) = (tasks.len(), tasks[0].obs_dim(), tasks[0].action_dim());
        Ok(Self {
            ended: vec![false; n],
            actions: vec![0.0; n * action_dim],
            outputs: Outputs::new(py, n, obs_dim),
            scratch: Vec::new(),
            tasks,
            autoreset,
            num_threads,
            pool,
        })
    }

    /// Copies `actions` (float32 or float64, num_envs x action_dim) into the
    /// batch's action buffer and checks every row, before anything steps.
    fn read_actions(&mut self, actions: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.tasks.len();
        let action_dim = self.tasks[0].action_dim();
        let shape_error = |shape: String| {
            invalid_input(
                "action",
                Value::Text(shape.clone()),
                "an array of shape (num_envs, action_dim)",
                format!("action has shape {shape}, expected [{n}, {action_dim}] (num_envs x action_dim)"),
            )
        };
        // SAFETY (both views): the GIL is held and no Python code runs while
        // the actions are copied out, so nothing writes the array meanwhile;
        // numpy's borrow tracking would cost more than the copy.
        if let Ok(array) = actions.cast::<PyArray2<f64>>() {
            let view = unsafe { array.as_array() };
            if view.shape() != [n, action_dim] {
                return Err(shape_error(format!("{:?}", view.shape())));
            }
            self.actions.iter_mut().zip(view.iter()).for_each(|(a, &v)| *a = v);
        } else if let Ok(array) = actions.cast::<PyArray2<f32>>() {
            let view = unsafe { array.as_array() };
            if view.shape() != [n, action_dim] {
                return Err(shape_error(format!("{:?}", view.shape())));
            }
            self.actions.iter_mut().zip(view.iter()).for_each(|(a, &v)| *a = v.into());
        } else {
            return Err(invalid_input(
                "action",
                Value::None,
                "a 2-d float32 or float64 array",
                "action must be a 2-d float32 or float64 array".into(),
            ));
        }
        for (i, (task, row)) in self.tasks.iter().zip(self.actions.chunks_exact(action_dim)).enumerate() {
            if let Err(Error::InvalidInput { value, allowed, .. }) = task.check_action(row) {
                return Err(invalid_input(
                    &format!("action[{i}]"),
                    Value::Number(value),
                    &allowed,
                    format!("environment {i}: invalid input `action` = {value}: must be {allowed}"),
                ));
            }
        }
        Ok(())
    }

    fn step_all(&mut self, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<StepSummary> {
        self.read_actions(actions)?;
        let autoreset = self.autoreset;
        // NEXT_STEP: the step after an episode ended starts the next one;
        // all are built before any starts (see `reset`).
        let restarting: Vec<bool> = self.ended.iter().map(|&ended| ended && autoreset == Autoreset::NextStep).collect();
        if restarting.contains(&true) {
            let episodes =
                self.for_each(py, |i, task, _| restarting[i].then(|| task.next_episode(None)).transpose())?;
            for ((task, ended), episode) in self.tasks.iter_mut().zip(&mut self.ended).zip(episodes) {
                if let Some(episode) = episode {
                    task.begin(episode);
                    *ended = false;
                }
            }
        }
        let action_dim = self.tasks[0].action_dim();
        let actions = &self.actions;
        let autoreset_task = |task: &mut Task, ended: &mut bool, outcome: StepOutcome| -> Result<_, Error> {
            let done = outcome.terminated.is_some() || outcome.truncated;
            let mut final_obs = None;
            if done && autoreset == Autoreset::SameStep {
                final_obs = Some(task.observation().to_vec());
                task.reset(None)?;
            } else if done {
                *ended = true;
            }
            Ok(Some((outcome, final_obs)))
        };
        // Each thread steps one contiguous share of the tasks together
        // (`Task::step_batch`: their plants share SIMD lanes).
        let step_share = |offset: usize, tasks: &mut [Task], ended: &mut [bool], scratch: &mut StepScratch| {
            let stepping: Vec<bool> = (0..tasks.len()).map(|k| !(restarting[offset + k] || ended[k])).collect();
            let action_of = |k: usize| &actions[(offset + k) * action_dim..(offset + k + 1) * action_dim];
            let mut outcomes = Vec::with_capacity(tasks.len());
            Task::step_batch(tasks, action_of, &stepping, &mut outcomes, scratch);
            let shares = tasks.iter_mut().zip(ended.iter_mut()).zip(outcomes);
            shares
                .map(|((task, ended), outcome)| match outcome {
                    None => Ok(None),
                    Some(outcome) => autoreset_task(task, ended, outcome?),
                })
                .collect::<Result<Vec<_>, Error>>()
        };
        let n = self.tasks.len();
        let pool = self.pool.as_ref().filter(|pool| n >= 4 * pool.current_num_threads());
        let share = n.div_ceil(pool.map_or(1, |pool| pool.current_num_threads()));
        self.scratch.resize_with(n.div_ceil(share), StepScratch::default);
        let (tasks, ended, scratch) = (&mut self.tasks, &mut self.ended, &mut self.scratch);
        let shares = detached(py, move || match pool {
            Some(pool) => pool.install(|| {
                let parts = tasks.par_chunks_mut(share).zip(ended.par_chunks_mut(share)).zip(scratch.par_iter_mut());
                parts.enumerate().map(|(c, ((t, e), s))| step_share(c * share, t, e, s)).collect::<Result<Vec<_>, _>>()
            }),
            None => step_share(0, tasks, ended, &mut scratch[0]).map(|results| vec![results]),
        })?;
        self.write_outputs(py, shares.into_iter().flatten().collect())
    }

    /// Writes a step's results into the output arrays.
    fn write_outputs(
        &mut self,
        py: Python<'_>,
        results: Vec<Option<(StepOutcome, Option<Vec<f32>>)>>,
    ) -> PyResult<StepSummary> {
        let o = &self.outputs;
        let (obs, values, flags) = (o.obs.bind(py), o.values.bind(py), o.flags.bind(py));
        let (cycle, final_obs) = (o.cycle.bind(py), o.final_obs.bind(py));
        // SAFETY: the arrays were created by this batch, have the shapes of
        // `Outputs::new`, and no other view of them exists while the GIL is
        // held (Python code cannot run between here and the end of this
        // function); this skips numpy's borrow tracking, a few hundred
        // nanoseconds per array and step.
        let (mut obs, mut values, mut flags) =
            unsafe { (obs.as_array_mut(), values.as_array_mut(), flags.as_array_mut()) };
        let (mut cycle, mut final_obs) = unsafe { (cycle.as_array_mut(), final_obs.as_array_mut()) };
        let mut summary = StepSummary { all_stepped: true, ..StepSummary::default() };
        let n = self.tasks.len();
        for (i, (task, result)) in self.tasks.iter().zip(results).enumerate() {
            obs.row_mut(i).iter_mut().zip(task.observation()).for_each(|(o, &v)| *o = v);
            let Some((outcome, last)) = result else {
                summary.all_stepped = false;
                values.column_mut(i).fill(0.0);
                flags.column_mut(i).fill(false);
                cycle.row_mut(i).fill(f64::NAN);
                continue;
            };
            values.column_mut(i).iter_mut().zip(outcome.values()).for_each(|(v, x)| *v = x);
            let completed = outcome.completed_cycle.map(|c| c.to_array());
            let step_flags = StepFlags {
                terminated: outcome.terminated.is_some(),
                truncated: outcome.truncated,
                stepped: true,
                cycle: completed.is_some(),
                final_obs: last.is_some(),
            };
            flags.column_mut(i).iter_mut().zip(step_flags.row()).for_each(|(f, x)| *f = x);
            match completed {
                Some(metrics) => cycle.row_mut(i).iter_mut().zip(metrics).for_each(|(c, x)| *c = x),
                None => cycle.row_mut(i).fill(f64::NAN),
            }
            if let Some(last) = last {
                final_obs.row_mut(i).iter_mut().zip(last).for_each(|(o, v)| *o = v);
            }
            if let Some(termination) = &outcome.terminated {
                summary.terminations.get_or_insert_with(|| vec![None; n])[i] = Some(termination.name());
                if let Termination::NumericalFailure(message) = termination {
                    summary.failures.get_or_insert_with(|| vec![None; n])[i] = Some(message.clone());
                }
            }
            summary.any_cycle |= step_flags.cycle;
            summary.any_final |= step_flags.final_obs;
        }
        Ok(summary)
    }
}

/// What `TaskBatch.step_one` returns: Gymnasium's step.
type SingleStep<'py> = (Bound<'py, PyArray1<f32>>, f64, bool, bool, Bound<'py, PyDict>);
