//! `simulate`: the task's baseline, or a native policy on top of it, run
//! for whole cycles and returned as a trajectory and per-cycle metrics.

use fvvha_plant::closed_loop::metrics::CycleMetrics;
use fvvha_plant::task::{Termination, MAX_CYCLES};
use fvvha_plant::{Learned, PolicyError, Task, TaskConfig, Trajectory};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::from_python;
use crate::errors::{detached, guarded, invalid_input, Value};
use crate::policy::NativePolicy;
use crate::results::cycle_info;

/// The most control ticks of one `simulate` run (2000 s at 50 kHz) and
/// samples of its trajectory (80 MB of ten float64 channels).
const MAX_SIMULATED_TICKS: f64 = 1e8;
const MAX_RECORDED_SAMPLES: f64 = 1e6;
/// `simulate` runs its ticks in slices of this many, checking for
/// KeyboardInterrupt in between.
const SIMULATE_SLICE_TICKS: u64 = 100_000;

/// Runs the task's baseline controller, or with `policy` the baseline plus
/// the policy acting every `decimation` ticks, from the start of episode
/// `seed` for `cycles` engine cycles (None: the task's episode length) and
/// returns the trajectory, one sample every `record_every` ticks, the
/// per-cycle metrics and, with a policy, how the episode ended. At most 10^8
/// ticks and 10^6 recorded samples; the run stops for KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (config, cycles=None, seed=0, record_every=1, policy=None))]
pub(crate) fn simulate<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    cycles: Option<u64>,
    seed: u64,
    record_every: u64,
    policy: Option<PyRef<'py, NativePolicy>>,
) -> PyResult<Bound<'py, PyDict>> {
    guarded("simulate", || {
        let mut config: TaskConfig = from_python(config, "config")?;
        check_request(cycles, record_every)?;
        if cycles.is_some() {
            config.cycles = cycles;
        }
        let policy = policy.map(|p| p.policy.clone());
        let mut run = detached(py, move || -> Result<Run, PolicyError> {
            let mut run = match policy {
                Some(policy) => Run::Learned(Box::new(Learned::new(policy, config)?)),
                None => Run::Baseline(Box::new(Task::new(config)?)),
            };
            run.task_mut().reset(Some(seed))?;
            Ok(run)
        })?;
        let (ticks, samples) = run_size(run.task_mut(), record_every)?;
        let mut trajectory = Trajectory::with_capacity(samples, record_every);
        let mut metrics = Vec::new();
        let termination = run.run(py, ticks, &mut trajectory, &mut metrics)?;
        let out = PyDict::new(py);
        out.set_item("trajectory", trajectory_dict(py, trajectory)?)?;
        let cycles = metrics.iter().map(|m| cycle_info(py, m)).collect::<PyResult<Vec<_>>>()?;
        out.set_item("cycles", cycles)?;
        out.set_item("termination", termination.as_ref().map(Termination::name))?;
        let failure = match termination {
            Some(Termination::NumericalFailure(message)) => Some(message),
            _ => None,
        };
        out.set_item("failure", failure)?;
        Ok(out)
    })
}

/// Refuses a cycle count beyond [`MAX_CYCLES`] and a zero `record_every`.
fn check_request(cycles: Option<u64>, record_every: u64) -> PyResult<()> {
    if let Some(cycles) = cycles.filter(|c| !(1..=MAX_CYCLES).contains(c)) {
        return Err(invalid_input(
            "cycles",
            Value::Number(cycles as f64),
            &format!("an integer in [1, {MAX_CYCLES}]"),
            format!("cycles must be an integer in [1, {MAX_CYCLES}], got {cycles}"),
        ));
    }
    if record_every == 0 {
        return Err(invalid_input(
            "record_every",
            Value::Number(0.0),
            "an integer >= 1",
            "record_every must be an integer >= 1, got 0".into(),
        ));
    }
    Ok(())
}

/// The control ticks of the task's cycles and the samples they record,
/// refused beyond [`MAX_SIMULATED_TICKS`] and [`MAX_RECORDED_SAMPLES`].
fn run_size(task: &mut Task, record_every: u64) -> PyResult<(u64, usize)> {
    let cycles = task.cycles();
    let decimation = task.config().decimation;
    // The ticks of ClosedLoop::run_cycles from the start of the episode.
    let sim = task.sim_mut();
    let ticks = (sim.schedule().cycle_start(cycles) / sim.params().control_period()).round() + 1.0;
    if ticks.is_nan() || ticks > MAX_SIMULATED_TICKS {
        return Err(invalid_input(
            "cycles",
            Value::Number(cycles as f64),
            &format!("at most {MAX_SIMULATED_TICKS:.0e} control ticks in all"),
            format!(
                "simulate: {cycles} cycles of this scenario are {ticks:.3e} control ticks; at most {MAX_SIMULATED_TICKS:.0e}"
            ),
        ));
    }
    // A policy's episode ends with an agent step, up to decimation - 1 ticks later.
    let samples = ((ticks + decimation as f64) / record_every as f64).ceil();
    if samples > MAX_RECORDED_SAMPLES {
        return Err(invalid_input(
            "record_every",
            Value::Number(record_every as f64),
            &format!("at most {MAX_RECORDED_SAMPLES:.0e} samples in all"),
            format!(
                "simulate: recording every {record_every} of {ticks:.3e} ticks is {samples:.3e} samples; at most \
                 {MAX_RECORDED_SAMPLES:.0e} (raise record_every)"
            ),
        ));
    }
    Ok((ticks as u64, samples as usize))
}

/// The recorded channels by name (SI units; commands in valve units).
fn trajectory_dict(py: Python<'_>, trajectory: Trajectory) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    for (name, values) in trajectory.into_channels() {
        out.set_item(name, values.into_pyarray(py))?;
    }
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

    /// Runs `ticks` ticks (the baseline) or the policy's episode, in slices
    /// of [`SIMULATE_SLICE_TICKS`] with the GIL released, checking for
    /// KeyboardInterrupt in between; returns how a policy's episode ended.
    fn run(
        &mut self,
        py: Python<'_>,
        ticks: u64,
        trajectory: &mut Trajectory,
        metrics: &mut Vec<CycleMetrics>,
    ) -> PyResult<Option<Termination>> {
        match self {
            Run::Baseline(task) => {
                let sim = task.sim_mut();
                let mut done = 0;
                while done < ticks {
                    let slice = SIMULATE_SLICE_TICKS.min(ticks - done);
                    let (sim, recorder) = (&mut *sim, &mut *trajectory);
                    metrics.extend(detached(py, move || sim.run(slice, Some(recorder)))?);
                    done += slice;
                    py.check_signals()?;
                }
                Ok(None)
            }
            Run::Learned(learned) => {
                let steps_per_slice = (SIMULATE_SLICE_TICKS / learned.task_mut().config().decimation).max(1);
                loop {
                    let (learned, recorder, metrics) = (&mut **learned, &mut *trajectory, &mut *metrics);
                    let ended = detached(py, move || -> Result<_, PolicyError> {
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
                        return Ok(ended);
                    }
                    py.check_signals()?;
                }
            }
        }
    }
}
