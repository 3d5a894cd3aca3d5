//! Loops ticked together ([`tick_batch`]) and tasks stepped together
//! ([`Task::step_batch`]) follow, bit for bit, the trajectories they follow
//! alone, whatever the batch holds: different plants, noise seeds,
//! residuals, actions, integrators and substeps, and members that sit out.

use fvvha_plant::closed_loop::batch::{set_avx, tick_batch, BatchScratch};
use fvvha_plant::control::ControllerOptions;
use fvvha_plant::physics::ode::Method;
use fvvha_plant::physics::sensors::SensorConfig;
use fvvha_plant::task::batch::StepScratch;
use fvvha_plant::task::{ActionMode, ObservationSet, Scenario, Task, TaskConfig};
use fvvha_plant::{
    AnyController, ClosedLoop, ControllerGains, ControllerKind, CycleSpec, LiftSchedule, Params, SimConfig,
};

const LOOPS: usize = 11;
const TICKS: u64 = 7000; // more than one 1200 r/min cycle: opening, landing, seated

fn closed_loop(i: usize) -> ClosedLoop {
    let mut p = Params::default();
    let scale = 1.0 + 0.04 * (i as f64 - 5.0);
    p.m *= scale;
    p.beta_e *= 2.0 - scale;
    p.v_c *= scale;
    let lift = 0.008 + 0.0004 * i as f64;
    let schedule = LiftSchedule::steady(CycleSpec::paper(1000.0 + 40.0 * i as f64, lift)).unwrap();
    let controller = AnyController::new(ControllerKind::Bif, p, &ControllerGains::matched()).unwrap();
    let (method, substeps) = match i {
        // Three RK4 loops share lanes, one with substeps of its own.
        3 | 9 => (Method::Rk4, 8),
        10 => (Method::Rk4, 4),
        7 => (Method::Ros2, 3),
        _ => (Method::Ros2, 2),
    };
    let sensors = if i % 2 == 0 { SensorConfig::realistic() } else { SensorConfig::ideal() };
    let config = SimConfig { method, substeps, noise_seed: i as u64, sensors, ..SimConfig::default() };
    ClosedLoop::new(p, controller, schedule, config).unwrap()
}

fn residual(i: usize, tick: u64) -> f64 {
    0.3 * ((tick as f64) * 0.003 + i as f64).sin()
}

/// Loop `i` sits out tick `tick` (both runs skip it).
fn sits_out(i: usize, tick: u64) -> bool {
    (tick + 3 * i as u64) % 29 == 0
}

/// On the SSE2 lanes and on the AVX lanes (where the processor has AVX),
/// one after the other in this one test: the switch is global.
#[test]
fn a_batched_tick_is_bit_for_bit_the_single_tick() {
    for avx in [false, true] {
        set_avx(avx);
        batched_ticks_are_the_single_ticks();
    }
}

fn batched_ticks_are_the_single_ticks() {
    let mut alone: Vec<ClosedLoop> = (0..LOOPS).map(closed_loop).collect();
    let mut together: Vec<ClosedLoop> = (0..LOOPS).map(closed_loop).collect();
    let (mut reports, mut scratch) = (vec![None; LOOPS], BatchScratch::default());
    let mut on_lanes = 0;
    let mut landings = 0;
    for tick in 0..TICKS {
        let residuals: Vec<f64> = (0..LOOPS).map(|i| residual(i, tick)).collect();
        let active: Vec<bool> = (0..LOOPS).map(|i| !sits_out(i, tick)).collect();
        on_lanes += tick_batch(&mut together, &residuals, &active, &mut reports, &mut scratch);
        for i in 0..LOOPS {
            let expected = active[i].then(|| alone[i].tick(residuals[i]));
            let got = &reports[i];
            // Debug prints every f64 exactly (shortest round trip, signed zeros).
            assert_eq!(format!("{got:?}"), format!("{expected:?}"), "loop {i}, tick {tick}");
            landings += usize::from(matches!(expected, Some(Ok(r)) if r.landing.is_some()));
        }
        assert_eq!(format!("{:?}", together), format!("{:?}", alone), "tick {tick}");
    }
    assert!(landings >= LOOPS - 1, "only {landings} landings: the seat contact went untested");
    // The lanes are exercised: groups of three or four moving loops of one
    // method go on them (fewer step alone), here a few percent of the substeps.
    let substeps = (0..LOOPS).map(|i| closed_loop(i).config().substeps as u64).sum::<u64>() * TICKS;
    assert!(on_lanes as u64 > substeps / 50, "{on_lanes} of {substeps} substeps on lanes");
}

#[test]
fn a_failing_loop_fails_alone() {
    let mut loops: Vec<ClosedLoop> = (0..5).map(closed_loop).collect();
    let mut reports = vec![None; 5];
    let residuals = [0.0, f64::NAN, 0.0, 0.0, 0.0];
    tick_batch(&mut loops, &residuals, &[true; 5], &mut reports, &mut BatchScratch::default());
    assert!(matches!(reports[1], Some(Err(_))), "{:?}", reports[1]);
    let mut single = closed_loop(0);
    let expected = single.tick(0.0);
    assert_eq!(format!("{:?}", reports[0]), format!("{:?}", Some(expected)));
    assert!(reports.iter().enumerate().all(|(i, r)| i == 1 || matches!(r, Some(Ok(_)))));
}

/// `-v2`-like tasks (randomized plants, realistic sensors, the model
/// estimator and seat logic, ROS2 x2) and one `-v1`-like (RK4 x8), in
/// several action modes, whose episodes end and restart at different steps.
fn task(i: usize) -> Task {
    let mut config = TaskConfig {
        action_mode: [ActionMode::Residual, ActionMode::Gains, ActionMode::ResidualGains][i % 3],
        scenario: Scenario::random(),
        sensors: SensorConfig::realistic(),
        controller_options: ControllerOptions::v2(),
        method: Method::Ros2,
        substeps: 2,
        max_episode_steps: Some(150 + 40 * i as u64),
        observation: [ObservationSet::Readings, ObservationSet::Extended][i % 2],
        ..TaskConfig::default()
    };
    for (name, low, high) in [("m", 0.8, 1.2), ("beta_e", 0.7, 1.3), ("v_c", 0.8, 1.2)] {
        config.randomize.insert(name.into(), [low, high]);
    }
    if i == 4 {
        (config.method, config.substeps, config.controller_options) = (Method::Rk4, 8, ControllerOptions::default());
    }
    let mut task = Task::new(config).unwrap();
    task.reset(Some(100 + i as u64)).unwrap();
    task
}

fn action(task: &Task, i: usize, step: usize) -> Vec<f64> {
    (0..task.action_dim()).map(|j| ((step * 7 + i * 5 + j * 3) as f64 * 0.37).sin() * 0.8).collect()
}

#[test]
fn tasks_stepped_together_step_bit_for_bit_as_alone() {
    const TASKS: usize = 9;
    let mut alone: Vec<Task> = (0..TASKS).map(task).collect();
    let mut together: Vec<Task> = (0..TASKS).map(task).collect();
    let (mut outcomes, mut scratch) = (Vec::new(), StepScratch::default());
    let mut ends = 0;
    for step in 0..900 {
        let actions: Vec<Vec<f64>> = (0..TASKS).map(|i| action(&alone[i], i, step)).collect();
        let stepping: Vec<bool> = (0..TASKS).map(|i| (step + i) % 13 != 0).collect();
        Task::step_batch(&mut together, |i| &actions[i], &stepping, &mut outcomes, &mut scratch);
        for i in 0..TASKS {
            let expected = stepping[i].then(|| alone[i].step(&actions[i]));
            assert_eq!(format!("{:?}", outcomes[i]), format!("{expected:?}"), "task {i}, step {step}");
            let bits = |t: &Task| t.observation().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&together[i]), bits(&alone[i]), "task {i}, step {step}");
            if let Some(Ok(outcome)) = expected {
                if outcome.terminated.is_some() || outcome.truncated {
                    ends += 1;
                    alone[i].reset(None).unwrap();
                    together[i].reset(None).unwrap();
                }
            }
        }
    }
    assert_eq!(
        format!("{:?}", together.iter().map(Task::sim).collect::<Vec<_>>()),
        format!("{:?}", alone.iter().map(Task::sim).collect::<Vec<_>>())
    );
    assert!(ends >= TASKS, "only {ends} episode ends: the restarts went untested");
}

#[test]
fn a_bad_action_in_a_batch_is_refused_by_name_and_steps_nothing() {
    let mut tasks: Vec<Task> = [0, 3, 6].into_iter().map(task).collect(); // residual actions
    let before = format!("{:?}", tasks[1].sim());
    let actions = [vec![0.0], vec![f64::NAN], vec![0.0]];
    let mut outcomes = Vec::new();
    Task::step_batch(&mut tasks, |i| &actions[i], &[true; 3], &mut outcomes, &mut StepScratch::default());
    let message = format!("{:?}", outcomes[1]);
    assert!(message.contains("action"), "{message}");
    assert_eq!(format!("{:?}", tasks[1].sim()), before);
    assert!(matches!(outcomes[0], Some(Ok(_))) && matches!(outcomes[2], Some(Ok(_))));
}
