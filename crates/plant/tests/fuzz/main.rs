//! Fuzzing of the parameter set, the simulation and task configuration and
//! the command sequence, from arbitrary bytes.
//!
//! This is a proptest suite, not a `cargo fuzz` (libFuzzer) target: libFuzzer
//! needs a nightly toolchain and the project builds on stable. The inputs
//! are still arbitrary byte strings, decoded the way a fuzz target would
//! decode them ([`Reader`]); proptest draws them from a fixed seed and
//! shrinks a failing one to a minimal case.
//!
//! Each case decodes a parameter set (a few fields or all of them: raw
//! 64-bit patterns including NaN and infinities, the bounds, just outside
//! them, values inside), then
//! * drives it through `validate` -> `ClosedLoop::new` -> up to 400 ticks
//!   with arbitrary commands (non-finite ones included), and
//! * drives it as the nominal plant of a `Task` with an arbitrary
//!   configuration (action mode, baseline, decimation, scenario,
//!   randomization, sensors, integrator, limits) through agent steps with
//!   arbitrary actions, resetting at each episode end,
//! * and parses the raw bytes as parameter text (TOML and JSON) and as a task
//!   configuration.
//!
//! The property: every input ends in `Ok` with a finite state (within the
//! stops and above the cavitation floor), a finite reward and an observation
//! within its bounds, or in a typed `Err`; no panic, no abort, and no
//! allocation above [`ALLOCATION_BOUND`] (a counting allocator checks both
//! the largest single allocation and the growth of live memory in a case).
//!
//! `cargo test --release -p fvvha-plant --test fuzz -- --nocapture` runs
//! `FVVHA_FUZZ_CASES` cases (default 3000) and prints what they reached;
//! `make fuzz` runs 100 000.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use fvvha_plant::closed_loop::batch::{tick_batch, BatchScratch};
use fvvha_plant::closed_loop::metrics::ValveEventSpec;
use fvvha_plant::closed_loop::sim::MAX_SUBSTEPS;
use fvvha_plant::control::{ControllerOptions, EstimatorConfig, EstimatorKind};
use fvvha_plant::physics::params::{FieldInfo, FIELDS, VALVE_PRESETS};
use fvvha_plant::physics::sensors::{Channel, SensorConfig};
use fvvha_plant::reference::CycleSpec;
use fvvha_plant::task::batch::StepScratch;
use fvvha_plant::task::{
    ObservationSet, RewardWeights, Termination, TrackingNormalization, MAX_CYCLES, MAX_DECIMATION, MAX_SCHEDULE_CYCLES,
    OBS_BOUND, RPM_RANGE,
};
use fvvha_plant::{
    physics::ode::Method, ActionMode, AnyController, ClosedLoop, ControllerGains, ControllerKind, Error, LiftSchedule,
    Params, Scenario, SimConfig, Task, TaskConfig,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};

mod allocator;
mod decode;

use allocator::{measured, ALLOCATION_BOUND};
use decode::*;

// --- what the cases reached ----------------------------------------------

struct Tally {
    cases: AtomicU64,
    valid_params: AtomicU64,
    loops_built: AtomicU64,
    loop_ticks: AtomicU64,
    loop_failures: AtomicU64,
    tasks_built: AtomicU64,
    task_steps: AtomicU64,
    task_failures: AtomicU64,
    episodes_ended: AtomicU64,
    rejected_commands: AtomicU64,
    typed_errors: AtomicU64,
    batched_ticks: AtomicU64,
    batched_steps: AtomicU64,
    largest_allocation: AtomicU64,
    largest_growth: AtomicU64,
}

impl Tally {
    fn add(counter: &AtomicU64, n: u64) {
        counter.fetch_add(n, Ordering::Relaxed);
    }
}

static TALLY: Tally = Tally {
    cases: AtomicU64::new(0),
    valid_params: AtomicU64::new(0),
    loops_built: AtomicU64::new(0),
    loop_ticks: AtomicU64::new(0),
    loop_failures: AtomicU64::new(0),
    tasks_built: AtomicU64::new(0),
    task_steps: AtomicU64::new(0),
    task_failures: AtomicU64::new(0),
    episodes_ended: AtomicU64::new(0),
    rejected_commands: AtomicU64::new(0),
    typed_errors: AtomicU64::new(0),
    batched_ticks: AtomicU64::new(0),
    batched_steps: AtomicU64::new(0),
    largest_allocation: AtomicU64::new(0),
    largest_growth: AtomicU64::new(0),
};

/// Fails the case unless `cond` holds (a comparison with NaN does not).
macro_rules! check {
    ($cond:expr, $($fmt:tt)*) => {{
        let holds: bool = $cond;
        if !holds {
            return Err(TestCaseError::fail(format!($($fmt)*)));
        }
    }};
}

// --- the property ---------------------------------------------------------

/// validate -> ClosedLoop::new -> ticks with arbitrary commands.
fn closed_loop_case(p: Params, r: &mut Reader) -> Result<(), TestCaseError> {
    let valid = p.validate();
    let kind = decode_kind(r);
    let gains = if r.bit() { ControllerGains::matched() } else { ControllerGains::printed() };
    let nominal = if r.bit() { p } else { Params::default() };
    let config = SimConfig {
        method: r.pick(&[Method::Rk4, Method::EtdRk4, Method::Heun, Method::Euler, Method::Ros2]),
        substeps: decode_substeps(r),
        noise_seed: r.u64(),
        sensors: decode_sensors(r),
        held_shortcut: r.u8() % 4 != 0,
        // Any limits: the spec only compares the metrics with them.
        spec: ValveEventSpec { landing_speed_limit: r.number(-1.0, 2.0), late_closing_limit_deg: r.number(-10.0, 1e3) },
    };
    let schedule = match LiftSchedule::steady(decode_cycle(r)) {
        Ok(s) => s,
        Err(_) => {
            Tally::add(&TALLY.typed_errors, 1);
            LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap()
        }
    };
    // Fewer ticks with many substeps, so that every case stays short.
    let budget = if config.substeps > 64 { 40 } else { 50 + usize::from(r.u16() % 351) };
    let options = decode_options(r);
    let built = AnyController::with_options(kind, nominal, &gains, options)
        .and_then(|c| ClosedLoop::new(p, c, schedule, config));
    let mut sim = match built {
        Ok(sim) => sim,
        Err(_) => {
            Tally::add(&TALLY.typed_errors, 1);
            return Ok(());
        }
    };
    check!(valid.is_ok(), "ClosedLoop::new accepted parameters validate rejects: {valid:?}");
    Tally::add(&TALLY.loops_built, 1);
    // A quarter of the loops also run as two copies ticked together, which
    // must report what the loop reports alone.
    let mut twins = (r.u8() % 4 == 0).then(|| (vec![sim.clone(), sim.clone()], BatchScratch::default()));
    let mut ticks = 0;
    while ticks < budget {
        let (u, hold) = (decode_command(r), 1 + usize::from(r.u8() % 40));
        for _ in 0..hold.min(budget - ticks) {
            let before = sim.ticks();
            let result = sim.tick(u);
            if let Some((twins, scratch)) = twins.as_mut() {
                let mut reports = [None, None];
                tick_batch(twins, &[u, u], &[true, true], &mut reports, scratch);
                let expected = format!("{:?}", Some(&result));
                check!(reports.iter().all(|got| format!("{:?}", got.as_ref()) == expected), "a batched tick differs");
                Tally::add(&TALLY.batched_ticks, 2);
            }
            match result {
                Ok(report) => {
                    ticks += 1;
                    let s = report.state;
                    check!(s.is_finite(), "non-finite state {s:?}");
                    check!(s.lift >= 0.0 && s.lift <= p.stroke_end, "lift {} outside the stops", s.lift);
                    check!(s.p_b >= p.p_min && s.p_c >= p.p_min && s.p_d >= p.p_min, "pressure below P_min: {s:?}");
                    check!(report.spool.abs() <= p.spool_limit, "spool {} beyond its stops", report.spool);
                    check!(
                        report.command.is_finite() && report.command.abs() <= p.spool_limit,
                        "command {}",
                        report.command
                    );
                }
                Err(Error::InvalidInput { name: "residual", .. }) => {
                    check!(!u.is_finite(), "a finite command {u} was rejected");
                    check!(sim.ticks() == before, "a rejected command advanced the loop");
                    Tally::add(&TALLY.rejected_commands, 1);
                    break;
                }
                Err(failure @ Error::NumericalFailure { .. }) => {
                    Tally::add(&TALLY.loop_failures, 1);
                    check!(sim.tick(0.0).as_ref().err() == Some(&failure), "the loop did not stay stopped");
                    Tally::add(&TALLY.loop_ticks, ticks as u64);
                    return Ok(());
                }
                Err(other) => check!(false, "unexpected error from a tick: {other}"),
            }
        }
    }
    Tally::add(&TALLY.loop_ticks, ticks as u64);
    Ok(())
}

/// The parameters as the nominal plant of a task with a configuration that
/// is either valid throughout (half the cases) or arbitrary.
fn task_case(p: Params, r: &mut Reader) -> Result<(), TestCaseError> {
    let defaults = Params::default();
    let params: BTreeMap<String, f64> = FIELDS
        .iter()
        .zip(p.values().into_iter().zip(defaults.values()))
        .filter(|(_, (v, d))| v.to_bits() != d.to_bits())
        .map(|(f, (v, _))| (f.name.to_string(), v))
        .collect();
    let arbitrary = r.bit();
    // `number` within [lo, hi] for the valid configurations, anything for the arbitrary ones.
    let number =
        |r: &mut Reader, lo: f64, hi: f64| if arbitrary { r.number(lo, hi) } else { lo + (hi - lo) * r.unit() };
    let mut randomize = BTreeMap::new();
    for _ in 0..r.u8() % 4 {
        let name = if arbitrary && r.u8() == 0 { "nonsense" } else { FIELDS[usize::from(r.u8()) % FIELDS.len()].name };
        let (lo, hi) = (number(r, 0.7, 1.0), number(r, 1.0, 1.3));
        randomize.insert(name.to_string(), [lo, hi]);
    }
    let mut scenario = decode_scenario(r);
    if !arbitrary && scenario.validate().is_err() {
        scenario = Scenario::random();
    }
    let config = TaskConfig {
        action_mode: r.pick(&[ActionMode::Residual, ActionMode::Gains, ActionMode::ResidualGains]),
        baseline: decode_kind(r),
        gains: if r.bit() { ControllerGains::matched() } else { ControllerGains::printed() },
        decimation: match r.u8() % 32 {
            0 if arbitrary => 0,
            1 if arbitrary => MAX_DECIMATION + 1,
            _ => 1 + u64::from(r.u8() % 40),
        },
        residual_scale: number(r, 0.0, 10.0),
        gain_range: number(r, 1.0, 4.0),
        scenario,
        cycles: match r.u8() % 8 {
            0 if arbitrary => Some(0),
            1 if arbitrary => Some(MAX_CYCLES + 1),
            2 | 3 => Some(1 + u64::from(r.u8() % 4)),
            _ => None,
        },
        max_episode_steps: if r.bit() { Some(1 + u64::from(r.u8() % 60)) } else { None },
        randomize,
        nominal_share: number(r, 0.0, 1.0),
        sensors: if arbitrary { decode_sensors(r) } else { SensorConfig::default() },
        controller_options: decode_options(r),
        reward: if r.u8() % 4 == 0 {
            RewardWeights {
                tracking: number(r, 0.0, 1e6),
                effort: number(r, 0.0, 1e6),
                landing: number(r, 0.0, 1e6),
                closing: number(r, 0.0, 1e6),
                failure_penalty: number(r, 0.0, 1e6),
            }
        } else {
            RewardWeights::default()
        },
        tracking_normalization: r.pick(&[TrackingNormalization::PerStep, TrackingNormalization::PerCycle]),
        landing_speed_limit: if arbitrary && r.u8() == 0 { -number(r, 0.0, 1.0) } else { number(r, 0.0, 2.0) },
        late_closing_cost_weight: if r.bit() { 0.0 } else { r.number(0.0, 10.0) },
        late_closing_limit_deg: if arbitrary && r.u8() == 0 {
            720.0 + number(r, 0.0, 1e3)
        } else {
            number(r, 0.0, 100.0)
        },
        observation: r.pick(&[ObservationSet::Readings, ObservationSet::Extended]),
        params,
        max_lift_error_mm: number(r, 0.1, 20.0),
        method: r.pick(&[Method::Rk4, Method::EtdRk4, Method::Heun, Method::Euler, Method::Ros2]),
        substeps: if arbitrary { decode_substeps(r) } else { 1 + usize::from(r.u8() % 12) },
    };
    let heavy = config.substeps.max(1) as u64 * config.decimation.max(1);
    let mut task = match Task::new(config) {
        Ok(task) => task,
        Err(_) => {
            Tally::add(&TALLY.typed_errors, 1);
            return Ok(());
        }
    };
    Tally::add(&TALLY.tasks_built, 1);
    // A quarter of the tasks also run as two copies stepped together.
    let mut twins = (r.u8() % 4 == 0).then(|| (vec![task.clone(), task.clone()], StepScratch::default()));
    // About 400 ticks of 8 substeps, at least one step.
    let steps = (3200 / heavy).clamp(1, 200) as usize;
    let dim = task.action_dim();
    for _ in 0..steps {
        let action: Vec<f64> = (0..dim).map(|_| decode_action(r)).collect();
        let before = task.observation().to_vec();
        let result = task.step(&action);
        if let Some((twins, scratch)) = twins.as_mut() {
            let mut outcomes = Vec::new();
            Task::step_batch(twins, |_| &action, &[true, true], &mut outcomes, scratch);
            let expected = format!("{:?}", Some(&result));
            check!(outcomes.iter().all(|got| format!("{:?}", got.as_ref()) == expected), "a batched step differs");
            Tally::add(&TALLY.batched_steps, 2);
        }
        let outcome = match result {
            Ok(outcome) => outcome,
            Err(Error::InvalidInput { name: "action", .. }) => {
                check!(action.iter().any(|a| !a.is_finite()), "finite action {action:?} rejected");
                check!(task.observation() == &before[..], "a rejected action changed the observation");
                Tally::add(&TALLY.rejected_commands, 1);
                continue;
            }
            Err(other) => {
                // A finite action of a validated task always steps: its gain
                // factors' extremes were checked with the configuration.
                check!(false, "a finite action was refused: {other}");
                continue;
            }
        };
        Tally::add(&TALLY.task_steps, 1);
        let terms = [
            outcome.reward,
            outcome.tracking,
            outcome.effort,
            outcome.landing,
            outcome.closing,
            outcome.failure_penalty,
            outcome.cost,
            outcome.cost_landing,
            outcome.cost_late_closing,
        ];
        check!(terms.iter().all(|&t| (t as f32).is_finite()), "a reward or term non-finite in f32: {outcome:?}");
        check!(outcome.cost >= 0.0, "a negative landing cost: {outcome:?}");
        check!(
            task.observation().iter().all(|v| v.is_finite() && v.abs() <= OBS_BOUND),
            "observation out of bounds: {:?}",
            task.observation()
        );
        if matches!(outcome.terminated, Some(Termination::NumericalFailure(_))) {
            Tally::add(&TALLY.task_failures, 1);
        }
        if outcome.terminated.is_some() || outcome.truncated {
            Tally::add(&TALLY.episodes_ended, 1);
            let seed = if r.bit() { Some(r.u64()) } else { None };
            let reset = task.reset(seed);
            for twin in twins.iter_mut().flat_map(|(twins, _)| twins.iter_mut()) {
                check!(format!("{:?}", twin.reset(seed)) == format!("{reset:?}"), "a twin's reset differs");
            }
            if reset.is_err() {
                // Randomized fields drawn jointly can break a cross-field constraint: a typed error.
                Tally::add(&TALLY.typed_errors, 1);
                return Ok(());
            }
            check!(task.observation().iter().all(|v| v.is_finite()), "non-finite observation after reset");
        }
    }
    Ok(())
}

/// The raw bytes as parameter files and as a task configuration.
fn parser_case(bytes: &[u8]) {
    let text = String::from_utf8_lossy(bytes);
    for json in [false, true] {
        if let Ok(p) = Params::from_str_with_format(&text, json, "fuzz input") {
            assert!(p.validate().is_ok());
        }
    }
    if let Ok(config) = TaskConfig::from_json(&text) {
        let _ = Task::new(config).map(|mut t| t.step(&vec![0.0; t.action_dim()]));
    }
}

fn case(bytes: &[u8]) -> Result<(), TestCaseError> {
    let (result, largest, growth) = measured(|| {
        parser_case(bytes);
        let mut r = Reader::new(bytes);
        let p = decode_params(&mut r);
        if p.validate().is_ok() {
            Tally::add(&TALLY.valid_params, 1);
        }
        closed_loop_case(p, &mut r)?;
        task_case(p, &mut r)
    });
    Tally::add(&TALLY.cases, 1);
    TALLY.largest_allocation.fetch_max(largest as u64, Ordering::Relaxed);
    TALLY.largest_growth.fetch_max(growth as u64, Ordering::Relaxed);
    result?;
    check!(largest <= ALLOCATION_BOUND, "an allocation of {largest} bytes");
    check!(growth <= ALLOCATION_BOUND, "live memory grew by {growth} bytes");
    Ok(())
}

fn env_number(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

#[test]
fn arbitrary_parameters_configurations_and_commands_end_in_ok_or_a_typed_error() {
    let total = env_number("FVVHA_FUZZ_CASES", 3000);
    let threads = env_number("FVVHA_FUZZ_THREADS", std::thread::available_parallelism().map_or(1, |n| n.get() as u64))
        .clamp(1, 64);
    let seed = env_number("FVVHA_FUZZ_SEED", 2026);
    let start = Instant::now();
    std::thread::scope(|scope| {
        let runs: Vec<_> = (0..threads)
            .map(|i| {
                let cases = (total / threads + u64::from(i < total % threads)) as u32;
                scope.spawn(move || {
                    let config = Config {
                        cases,
                        rng_seed: RngSeed::Fixed(seed + i),
                        failure_persistence: None,
                        max_shrink_iters: 4096,
                        ..Config::default()
                    };
                    TestRunner::new(config).run(&prop::collection::vec(any::<u8>(), 0..1024), |bytes| case(&bytes))
                })
            })
            .collect();
        for run in runs {
            if let Err(failure) = run.join().expect("the runner itself does not panic") {
                panic!("fuzz case failed: {failure}");
            }
        }
    });
    let t = &TALLY;
    let n = |c: &AtomicU64| c.load(Ordering::Relaxed);
    println!(
        "fuzz: {} cases in {:.1} s on {threads} threads (seed {seed}): {} valid parameter sets; \
         {} closed loops ran {} ticks ({} numerical failures); {} tasks ran {} steps ({} numerical failures, \
         {} episode ends); {} loop-ticks and {} task steps batched, each as alone; \
         {} non-finite commands or actions rejected; {} other typed errors; \
         largest allocation {} bytes, largest growth {} bytes; 0 panics",
        n(&t.cases),
        start.elapsed().as_secs_f64(),
        n(&t.valid_params),
        n(&t.loops_built),
        n(&t.loop_ticks),
        n(&t.loop_failures),
        n(&t.tasks_built),
        n(&t.task_steps),
        n(&t.task_failures),
        n(&t.episodes_ended),
        n(&t.batched_ticks),
        n(&t.batched_steps),
        n(&t.rejected_commands),
        n(&t.typed_errors),
        n(&t.largest_allocation),
        n(&t.largest_growth),
    );
    assert_eq!(n(&t.cases), total);
}

/// The inputs that once got through: a dead time of 1e30 s overflowed the
/// size of the dead-time buffer (a panic), 1e6 to 1e12 s aborted the process
/// allocating it, and 3600 s held 1.4 GB. Each is now a typed error naming
/// the field, before anything is allocated; the longest accepted dead time at
/// the highest sample rate runs within the allocation bound.
#[test]
fn the_dead_times_that_once_panicked_or_aborted_are_typed_errors() {
    let schedule = || LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap();
    for dead_time in [1e30, 1e12, 1e9, 1e6, 3600.0, f64::INFINITY] {
        let p = Params { valve_dead_time: dead_time, ..Params::default() };
        let ((built, task), largest, _) = measured(|| {
            let built = ClosedLoop::new(p, AnyController::None, schedule(), SimConfig::default()).map(|_| ());
            let params = BTreeMap::from([("valve_dead_time".to_string(), dead_time)]);
            (built, Task::new(TaskConfig { params, ..TaskConfig::default() }).map(|_| ()))
        });
        for result in [built, task] {
            match result {
                Err(Error::InvalidParameter { field: "valve_dead_time", allowed, .. }) => {
                    assert_eq!(allowed, "in [0.0, 1e-2] s")
                }
                other => panic!("dead time {dead_time}: expected InvalidParameter, got {other:?}"),
            }
        }
        assert!(largest < 1 << 16, "dead time {dead_time}: an allocation of {largest} bytes before the rejection");
    }
    let longest = Params { valve_dead_time: 1e-2, sample_rate: 1e6, ..Params::default() };
    let (ticks, largest, growth) = measured(|| {
        let mut sim = ClosedLoop::new(longest, AnyController::None, schedule(), SimConfig::default()).unwrap();
        (0..100).map(|_| sim.tick(5.0).unwrap().spool).filter(|&spool| spool != 0.0).count()
    });
    assert_eq!(ticks, 0, "the command is still in the 10 000 ticks of dead time");
    assert!(largest <= ALLOCATION_BOUND && growth <= ALLOCATION_BOUND, "{largest} bytes at once, {growth} in all");
}
