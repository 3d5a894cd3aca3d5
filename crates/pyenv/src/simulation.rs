//! `simulate`: the task's baseline, or a native policy on top of it, run
//! for whole cycles and returned as a trajectory and per-cycle metrics.

use std::collections::BTreeMap;

use fvvha_plant::closed_loop::metrics::CycleMetrics;
use fvvha_plant::task::MAX_CYCLES;
use fvvha_plant::{Learned, Policy, PolicyError, Task, TaskConfig, Trajectory};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::batch::termination_code;
use crate::errors::{detached, guarded, invalid_input, to_py, Value};
use crate::policy::NativePolicy;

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
        return Err(invalid_input(
            "cycles",
            Value::Number(cycles as f64),
            "an integer in [1, 10000]",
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
    let mut config = TaskConfig::from_json(config).map_err(to_py)?;
    if cycles.is_some() {
        config.cycles = cycles;
    }
    let mut run = detached(py, move || -> Result<Run, PolicyError> {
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
        return Err(invalid_input("cycles", Value::Number(cycles as f64), "at most 1e8 control ticks in all", format!(
            "simulate: {cycles} cycles of this scenario are {ticks:.3e} control ticks; at most {MAX_SIMULATED_TICKS:.0e}"
        )));
    }
    // A policy's episode ends with an agent step, up to decimation - 1 ticks later.
    let samples = ((ticks + decimation as f64) / record_every as f64).ceil();
    if samples > MAX_RECORDED_SAMPLES {
        return Err(invalid_input(
            "record_every",
            Value::Number(record_every as f64),
            "at most 1e6 samples in all",
            format!(
                "simulate: recording every {record_every} of {ticks:.3e} ticks is {samples:.3e} samples; at most \
             {MAX_RECORDED_SAMPLES:.0e} (raise record_every)"
            ),
        ));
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
