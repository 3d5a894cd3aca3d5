//! Python bindings of `fvvha-plant`: the private extension module
//! `fvvha_gym._core`. It converts and forwards; the task, the plant and the
//! controllers live in the plant crate. Errors of the plant crate map one
//! variant to one Python exception class. No panic reaches Python: every
//! entry point (function, constructor, method and getter) runs its body in
//! `guarded`, which turns a panic into [`InternalError`] naming the
//! operation, so pyo3's `PanicException` (a `BaseException`) never escapes.

use std::any::Any;
use std::collections::BTreeMap;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use fvvha_plant::metrics::CycleMetrics;
use fvvha_plant::params::FIELDS;
use fvvha_plant::task::{Termination, GAIN_FACTOR_NAMES, MAX_CYCLES, OBSERVATION_NAMES, OBS_BOUND};
use fvvha_plant::{
    ControllerGains, Error, GainSet, Learned, Model, Params, PlantState, Policy, PolicyError, Task, TaskConfig,
    Trajectory,
};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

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

fn to_py(error: Error) -> PyErr {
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
        Error::Policy(PolicyError::ObservationLength { .. } | PolicyError::NonFiniteObservation { .. }) => {
            InvalidInputError::new_err(message)
        }
        Error::Policy(PolicyError::NonFiniteAction { .. }) => NumericalFailureError::new_err(message),
        Error::Policy(_) => PolicyFileError::new_err(message),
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
fn guarded<T>(operation: &'static str, body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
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
fn detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> Result<T, Error> + Send) -> PyResult<T> {
    let outcome = py.detach(|| {
        catch_unwind(AssertUnwindSafe(|| {
            injected_panic("detached");
            f()
        }))
    });
    match outcome {
        Ok(result) => result.map_err(to_py),
        Err(panic) => resume_unwind(panic),
    }
}

/// For the tests of the guards: the entry point `operation` (as the
/// [`InternalError`] names it, or "detached" for any work with the GIL
/// released) panics on its next calls until this is called with None.
#[pyfunction]
#[pyo3(name = "_inject_panic", signature = (operation))]
fn inject_panic(operation: Option<String>) {
    PANIC_INJECTION_ON.store(operation.is_some(), Ordering::Relaxed);
    if let Ok(mut target) = PANIC_INJECTION.lock() {
        *target = operation;
    }
}

/// The most environments of one batch and threads of its pool.
const MAX_ENVS: usize = 65_536;
const MAX_THREADS: usize = 1024;
/// The most control ticks of one `simulate` run (2000 s at 50 kHz) and
/// samples of its trajectory (80 MB of ten float64 channels).
const MAX_SIMULATED_TICKS: f64 = 1e8;
const MAX_RECORDED_SAMPLES: f64 = 1e6;
/// `simulate` runs its ticks in slices of this many, checking for
/// KeyboardInterrupt in between.
const SIMULATE_SLICE_TICKS: u64 = 100_000;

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
struct TaskBatch {
    tasks: Vec<Task>,
    autoreset: Autoreset,
    needs_reset: Vec<bool>,
    pool: Option<rayon::ThreadPool>,
}

const TERMINATION_NONE: i8 = 0;
const TERMINATION_LIFT_ERROR: i8 = 1;
const TERMINATION_NUMERICAL_FAILURE: i8 = 2;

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
fn termination_code(termination: Option<Termination>) -> (i8, Option<String>) {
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

fn params_map(p: &Params) -> BTreeMap<&'static str, f64> {
    FIELDS.iter().map(|f| f.name).zip(p.values()).collect()
}

fn params_from(values: Option<BTreeMap<String, f64>>) -> Result<Params, Error> {
    let mut params = Params::default();
    for (name, value) in values.unwrap_or_default() {
        params.set(&name, value)?;
    }
    params.validate()?;
    Ok(params)
}

/// The default parameters by name \[SI units of `parameter_info`\].
#[pyfunction]
fn default_params() -> PyResult<BTreeMap<&'static str, f64>> {
    guarded("default_params", || Ok(params_map(&Params::default())))
}

/// Every parameter: symbol, unit, default, allowed range (as text and as
/// min/max) and source.
#[pyfunction]
fn parameter_info(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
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
fn load_params(path: std::path::PathBuf, base: Option<BTreeMap<String, f64>>) -> PyResult<BTreeMap<&'static str, f64>> {
    guarded("load_params", || {
        let base = params_from(base).map_err(to_py)?;
        Params::load_over(&base, &path).map(|p| params_map(&p)).map_err(to_py)
    })
}

/// The default parameters with the shipped valve file `name` applied.
#[pyfunction]
fn valve_params(name: &str) -> PyResult<BTreeMap<&'static str, f64>> {
    guarded("valve_params", || Params::preset(name).map(|p| params_map(&p)).map_err(to_py))
}

/// The shipped gain set `set` ("printed", "matched" or "noise-matched") for the valve file `valve`, as JSON.
#[pyfunction]
fn shipped_gains(set: &str, valve: &str) -> PyResult<String> {
    guarded("shipped_gains", || {
        let set: GainSet = set.parse().map_err(to_py)?;
        let gains = ControllerGains::shipped(set, valve).map_err(to_py)?;
        Ok(serde_json::to_string(&gains).expect("gains serialize"))
    })
}

/// The sensors `spec` ("ideal", "default" or a sensor file, TOML), as JSON.
#[pyfunction]
fn sensors(spec: &str) -> PyResult<String> {
    guarded("sensors", || {
        let sensors = fvvha_plant::sensors::SensorConfig::resolve(spec).map_err(to_py)?;
        Ok(serde_json::to_string(&sensors).expect("sensors serialize"))
    })
}

/// A validated gain file (TOML), as JSON.
#[pyfunction]
fn load_gains(path: std::path::PathBuf) -> PyResult<String> {
    guarded("load_gains", || {
        let gains = ControllerGains::load(&path).map_err(to_py)?;
        Ok(serde_json::to_string(&gains).expect("gains serialize"))
    })
}

/// Validates a parameter mapping (unknown names and invalid values raise).
#[pyfunction]
fn validate_params(params: BTreeMap<String, f64>) -> PyResult<BTreeMap<&'static str, f64>> {
    guarded("validate_params", || params_from(Some(params)).map(|p| params_map(&p)).map_err(to_py))
}

/// The plant's right-hand side d(state)/dt at valve opening `valve_opening`
/// (eqs. 1-11, 14-17, 22). State order: lift \[m\], velocity \[m/s\], P_B, P_C,
/// P_D \[Pa\], LuGre bristle deflection \[m\].
#[pyfunction]
#[pyo3(signature = (state, valve_opening, params=None))]
fn plant_rhs<'py>(
    py: Python<'py>,
    state: [f64; 6],
    valve_opening: f64,
    params: Option<BTreeMap<String, f64>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    guarded("plant_rhs", || {
        if let Some(bad) = state.iter().chain([&valve_opening]).find(|v| !v.is_finite()) {
            return Err(InvalidInputError::new_err(format!("plant_rhs inputs must be finite, got {bad}")));
        }
        let model = params_from(params).and_then(Model::new).map_err(to_py)?;
        let rate = fvvha_plant::plant_rhs(&PlantState::from_array(&state), valve_opening, &model);
        Ok(PyArray1::from_slice(py, &rate.to_array()))
    })
}

/// Runs the task's baseline controller, or with `policy` the baseline plus
/// the policy acting every `decimation` ticks, from the start of episode
/// `seed` for `cycles` engine cycles (None: the task's episode length) and
/// returns the trajectory, one sample every `record_every` ticks, the
/// per-cycle metrics and, with a policy, how the episode ended. At most 10^8
/// ticks and 10^6 recorded samples; the run stops for KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (config, cycles=None, seed=0, record_every=1, policy=None))]
fn simulate<'py>(
    py: Python<'py>,
    config: &str,
    cycles: Option<u64>,
    seed: u64,
    record_every: u64,
    policy: Option<PyRef<'py, NativePolicy>>,
) -> PyResult<Bound<'py, PyDict>> {
    guarded("simulate", || {
        let policy = policy.map(|p| p.policy.clone());
        run_simulation(py, config, cycles, seed, record_every, policy)
    })
}

fn run_simulation<'py>(
    py: Python<'py>,
    config: &str,
    cycles: Option<u64>,
    seed: u64,
    record_every: u64,
    policy: Option<Policy>,
) -> PyResult<Bound<'py, PyDict>> {
    if let Some(cycles) = cycles.filter(|c| !(1..=MAX_CYCLES).contains(c)) {
        return Err(InvalidInputError::new_err(format!(
            "cycles must be an integer in [1, {MAX_CYCLES}], got {cycles}"
        )));
    }
    if record_every == 0 {
        return Err(InvalidInputError::new_err("record_every must be an integer >= 1, got 0"));
    }
    let mut config = TaskConfig::from_json(config).map_err(to_py)?;
    if cycles.is_some() {
        config.cycles = cycles;
    }
    let mut run = detached(py, move || {
        let mut run = match policy {
            Some(policy) => Run::Learned(Box::new(Learned::new(policy, config)?)),
            None => Run::Baseline(Box::new(Task::new(config)?)),
        };
        run.task_mut().reset(Some(seed))?;
        Ok(run)
    })?;
    let task = run.task_mut();
    let cycles = task.cycles();
    let decimation = task.config().decimation;
    // The ticks of ClosedLoop::run_cycles from the start of the episode.
    let sim = task.sim_mut();
    let ticks = (sim.schedule().cycle_start(cycles) / sim.params().control_period()).round() + 1.0;
    if ticks.is_nan() || ticks > MAX_SIMULATED_TICKS {
        return Err(InvalidInputError::new_err(format!(
            "simulate: {cycles} cycles of this scenario are {ticks:.3e} control ticks; at most {MAX_SIMULATED_TICKS:.0e}"
        )));
    }
    // A policy's episode ends with an agent step, up to decimation - 1 ticks later.
    let samples = ((ticks + decimation as f64) / record_every as f64).ceil();
    if samples > MAX_RECORDED_SAMPLES {
        return Err(InvalidInputError::new_err(format!(
            "simulate: recording every {record_every} of {ticks:.3e} ticks is {samples:.3e} samples; at most \
             {MAX_RECORDED_SAMPLES:.0e} (raise record_every)"
        )));
    }
    let ticks = ticks as u64;
    let mut trajectory = Trajectory::with_capacity(samples as usize, record_every);
    let mut metrics = Vec::new();
    let mut termination = None;
    match &mut run {
        Run::Baseline(task) => {
            let sim = task.sim_mut();
            let mut done = 0;
            while done < ticks {
                let slice = SIMULATE_SLICE_TICKS.min(ticks - done);
                let (sim, recorder) = (&mut *sim, &mut trajectory);
                metrics.extend(detached(py, move || sim.run(slice, Some(recorder)))?);
                done += slice;
                py.check_signals()?;
            }
        }
        Run::Learned(learned) => {
            let steps_per_slice = (SIMULATE_SLICE_TICKS / decimation).max(1);
            loop {
                let (learned, recorder, metrics) = (&mut **learned, &mut trajectory, &mut metrics);
                let ended = detached(py, move || {
                    for _ in 0..steps_per_slice {
                        let outcome = learned.step(Some(&mut *recorder))?;
                        metrics.extend(outcome.completed_cycle);
                        if outcome.terminated.is_some() || outcome.truncated {
                            return Ok(Some(outcome.terminated));
                        }
                    }
                    Ok(None)
                })?;
                if let Some(ended) = ended {
                    termination = ended;
                    break;
                }
                py.check_signals()?;
            }
        }
    }
    let out = PyDict::new(py);
    let t = trajectory;
    for (key, values) in [
        ("time", t.time),
        ("lift", t.lift),
        ("velocity", t.velocity),
        ("p_b", t.p_b),
        ("p_c", t.p_c),
        ("p_d", t.p_d),
        ("spool", t.spool),
        ("reference", t.reference),
        ("command", t.command),
        ("baseline_command", t.baseline_command),
    ] {
        out.set_item(key, values.into_pyarray(py))?;
    }
    let rows: Vec<BTreeMap<&'static str, f64>> =
        metrics.iter().map(|m| CycleMetrics::NAMES.iter().copied().zip(m.to_array()).collect()).collect();
    out.set_item("cycles", rows)?;
    let (code, message) = termination_code(termination);
    out.set_item("termination", code)?;
    out.set_item("failure", message)?;
    Ok(out)
}

/// What `simulate` runs: the baseline alone, or with a policy.
enum Run {
    Baseline(Box<Task>),
    Learned(Box<Learned>),
}

impl Run {
    fn task_mut(&mut self) -> &mut Task {
        match self {
            Self::Baseline(task) => task,
            Self::Learned(learned) => learned.task_mut(),
        }
    }
}

/// An exported policy (`python -m agents.export`), evaluated in Rust.
#[pyclass(module = "fvvha_gym._core")]
struct NativePolicy {
    policy: Policy,
}

#[pymethods]
impl NativePolicy {
    /// Loads and checks the policy file at `path`.
    #[new]
    fn new(path: std::path::PathBuf) -> PyResult<Self> {
        guarded("NativePolicy()", || Policy::load(&path).map(|policy| Self { policy }).map_err(|e| to_py(e.into())))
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
    /// The keyword arguments of the training run, as JSON.
    #[getter]
    fn env_kwargs(&self) -> PyResult<String> {
        guarded("NativePolicy.env_kwargs", || Ok(self.policy.metadata().env_kwargs.to_string()))
    }
    /// The resolved task configuration of the training run, as JSON.
    #[getter]
    fn task_config(&self) -> PyResult<String> {
        guarded("NativePolicy.task_config", || {
            Ok(serde_json::to_string(self.policy.task_config()).expect("the task configuration serializes"))
        })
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

    /// The actions of a batch of raw observations (rows), with the GIL released.
    fn predict<'py>(
        &mut self,
        py: Python<'py>,
        observations: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guarded("NativePolicy.predict", || {
            let (rows, columns) = observations.as_array().dim();
            let (obs_dim, action_dim) = (self.policy.obs_dim(), self.policy.action_dim());
            if columns != obs_dim {
                return Err(to_py(PolicyError::ObservationLength { expected: obs_dim, found: columns }.into()));
            }
            let values = observations
                .as_slice()
                .map_err(|_| InvalidInputError::new_err("observations must be a C-contiguous float64 array"))?;
            let policy = &mut self.policy;
            let actions = detached(py, move || {
                let mut actions = Array2::<f64>::zeros((rows, action_dim));
                for (row, (observation, mut action)) in values.chunks_exact(obs_dim).zip(actions.rows_mut()).enumerate()
                {
                    match policy.act(observation) {
                        Ok(values) => action.iter_mut().zip(values).for_each(|(a, v)| *a = *v),
                        Err(e) => return Ok(Err((row, e))),
                    }
                }
                Ok(Ok(actions))
            })?;
            match actions {
                Ok(actions) => Ok(actions.into_pyarray(py)),
                Err((row, e)) => Err(InvalidInputError::new_err(format!("observation row {row}: {e}"))),
            }
        })
    }
}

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
    m.add("InvalidParameterError", py.get_type::<InvalidParameterError>())?;
    m.add("InvalidInputError", py.get_type::<InvalidInputError>())?;
    m.add("ParameterFileError", py.get_type::<ParameterFileError>())?;
    m.add("GainFileError", py.get_type::<GainFileError>())?;
    m.add("NumericalFailureError", py.get_type::<NumericalFailureError>())?;
    m.add("PolicyFileError", py.get_type::<PolicyFileError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add("OBS_BOUND", OBS_BOUND)?;
    m.add("CYCLE_METRIC_NAMES", CycleMetrics::NAMES.to_vec())?;
    m.add("TERMINATION_LIFT_ERROR", TERMINATION_LIFT_ERROR)?;
    m.add("TERMINATION_NUMERICAL_FAILURE", TERMINATION_NUMERICAL_FAILURE)?;
    Ok(())
}
