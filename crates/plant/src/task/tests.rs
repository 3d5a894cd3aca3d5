//! The task's unit tests.

use super::*;
use crate::closed_loop::sim::MAX_SUBSTEPS;
use crate::control::{ControllerGains, ControllerKind};
use crate::reference::{CycleSpec, LiftSchedule};

fn task(config: TaskConfig) -> Task {
    Task::new(config).unwrap()
}

#[test]
fn same_seed_same_episode_and_continued_seeds_differ() {
    let config = TaskConfig { scenario: Scenario::random(), ..TaskConfig::default() };
    let mut a = task(config.clone());
    let mut b = task(config);
    a.reset(Some(7)).unwrap();
    b.reset(Some(7)).unwrap();
    for i in 0..50 {
        let action = [((i as f64) * 0.37).sin()];
        assert_eq!(a.step(&action).unwrap(), b.step(&action).unwrap());
        assert_eq!(a.observation(), b.observation());
    }
    a.reset(None).unwrap();
    let first = a.sim().schedule().cycles()[0];
    a.reset(Some(7)).unwrap();
    a.reset(None).unwrap();
    assert_eq!(a.sim().schedule().cycles()[0], first, "the seed stream restarts with the seed");
    b.reset(Some(8)).unwrap();
    assert_ne!(b.sim().schedule().cycles()[0], first);
}

#[test]
fn zero_residual_reproduces_the_baseline_and_episodes_truncate_after_the_cycles() {
    let mut t = task(TaskConfig { cycles: Some(1), ..TaskConfig::default() });
    let mut steps = 0;
    let outcome = loop {
        let o = t.step(&[0.0]).unwrap();
        steps += 1;
        if o.truncated || o.terminated.is_some() {
            break o;
        }
    };
    // 1200 r/min: 0.1 s per cycle = 5000 ticks = 500 steps of 10 ticks.
    assert_eq!(steps, 500);
    assert!(outcome.terminated.is_none());
    let cycle = outcome.completed_cycle.expect("the cycle completes on the last step");
    let mut reference = ClosedLoop::new(
        Params::default(),
        AnyController::new(ControllerKind::Bif, Params::default(), &ControllerGains::matched()).unwrap(),
        LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap(),
        SimConfig { noise_seed: t.sim().config().noise_seed, ..SimConfig::default() },
    )
    .unwrap();
    assert_eq!(reference.run_cycles(1, None).unwrap()[0], cycle);
}

#[test]
fn the_integral_flow_error_measures_the_valve_against_the_command_sent_residual_included() {
    // During the open phase of a cycle, a constant residual must not be
    // integrated by e_f as valve error (which would make x_vc cancel it).
    let max_abs_ef = |residual: f64| {
        let mut t = task(TaskConfig { cycles: Some(1), ..TaskConfig::default() });
        (0..300)
            .map(|_| {
                t.step(&[residual]).unwrap();
                t.sim().controller().as_backstepping().unwrap().integral_flow_error().abs()
            })
            .fold(0.0, f64::max)
    };
    let (without, with) = (max_abs_ef(0.0), max_abs_ef(0.5));
    // Integrated as valve error, the residual would add its own flow over
    // the 3000 ticks: 0.5 valve units at the mean valve flow gain.
    let p = Params::default();
    let flow_per_unit = crate::physics::plant::Model::new(p).unwrap().valve_flow_per_opening(0.5 * (p.p_h - p.p_l));
    let as_error = 0.5 * flow_per_unit * 3000.0 * p.control_period() / 1e-6;
    assert!(
        with - without < 0.5 * as_error,
        "e_f {with} cm^3 with a residual, {without} without, {as_error} if integrated"
    );
}

#[test]
fn a_chattering_limit_cycle_ends_the_episode_cleanly_with_its_reason() {
    // The printed gains on the real valve: a limit cycle between full
    // opening and full drain that overshoots the lift-error bound.
    let config = TaskConfig { gains: ControllerGains::printed(), max_lift_error_mm: 3.0, ..TaskConfig::default() };
    let mut t = task(config);
    let outcome = (0..1000).map(|_| t.step(&[0.0]).unwrap()).find(|o| o.terminated.is_some() || o.truncated);
    assert_eq!(outcome.and_then(|o| o.terminated), Some(Termination::LiftError));
    assert!(t.observation().iter().all(|v| v.is_finite() && v.abs() <= OBS_BOUND));
}

#[test]
fn pure_rl_with_no_action_terminates_on_the_lift_error_bound() {
    let mut t = task(TaskConfig { baseline: ControllerKind::None, max_lift_error_mm: 2.0, ..TaskConfig::default() });
    let outcome = (0..1000).map(|_| t.step(&[0.0]).unwrap()).find(|o| o.terminated.is_some()).unwrap();
    assert_eq!(outcome.terminated, Some(Termination::LiftError));
    assert!((outcome.reference - outcome.lift) > 2e-3);
    assert!(t.observation().iter().all(|v| v.is_finite() && v.abs() <= OBS_BOUND));
}

#[test]
fn gain_actions_scale_the_baseline_gains() {
    let mut t = task(TaskConfig { action_mode: ActionMode::Gains, ..TaskConfig::default() });
    t.step(&[1.0, -1.0, 0.0, 0.5]).unwrap();
    let gains = *t.sim().controller().as_backstepping().unwrap().gains();
    let table = ControllerGains::matched().bif;
    assert_eq!(gains.k1, table.k1 * 2.0);
    assert_eq!((gains.k2s1, gains.k2s2), (table.k2s1 * 0.5, table.k2s2 * 0.5));
    assert_eq!(gains.kvs1, table.kvs1);
    assert_eq!(gains.kvc, table.kvc * 2f64.sqrt());
    assert_eq!(&t.observation()[16..], &[1.0, -1.0, 0.0, 0.5]);
    let wrong = TaskConfig { action_mode: ActionMode::Gains, baseline: ControllerKind::Pid, ..TaskConfig::default() };
    assert!(matches!(Task::new(wrong), Err(Error::IncompatibleOptions { fields: &["action_mode", "baseline"], .. })));
}

#[test]
fn bad_actions_and_configs_are_rejected_by_name() {
    let mut t = task(TaskConfig::default());
    let before = t.observation().to_vec();
    assert!(matches!(t.step(&[f64::NAN]), Err(Error::InvalidInput { name: "action", .. })));
    assert!(matches!(t.step(&[0.0, 0.0]), Err(Error::InvalidInput { name: "action", .. })));
    assert_eq!(t.observation(), &before[..]);
    let mut config = TaskConfig::default();
    config.randomize.insert("nonsense".into(), [0.9, 1.1]);
    assert!(matches!(Task::new(config), Err(Error::UnknownParameter { .. })));
    let mut config = TaskConfig::default();
    config.randomize.insert("m".into(), [-1.0, 1.1]);
    assert!(matches!(Task::new(config), Err(Error::InvalidRange { field, .. }) if field == "m"));
    let mut config = TaskConfig::default();
    config.params.insert("m".into(), -1.0);
    assert!(matches!(Task::new(config), Err(Error::InvalidParameter { field: "m", .. })));
    assert!(
        matches!(TaskConfig::from_json(r#"{"decimaton": 3}"#), Err(Error::ConfigSyntax { message }) if message.contains("decimaton"))
    );
}

#[test]
fn everything_that_sizes_a_loop_or_a_buffer_is_bounded_by_name() {
    let rejected = |config: TaskConfig, name: &str, limit: String| match Task::new(config) {
        Err(Error::InvalidInput { name: got, allowed, .. }) => {
            assert_eq!(got, name);
            assert!(allowed.contains(&limit), "{name}: {allowed:?} should name {limit}");
        }
        other => panic!("{name}: expected InvalidInput, got {other:?}"),
    };
    let base = TaskConfig::default;
    for decimation in [0, MAX_DECIMATION + 1, u64::MAX] {
        rejected(TaskConfig { decimation, ..base() }, "decimation", MAX_DECIMATION.to_string());
    }
    for substeps in [0, MAX_SUBSTEPS + 1, usize::MAX] {
        rejected(TaskConfig { substeps, ..base() }, "substeps", MAX_SUBSTEPS.to_string());
    }
    for cycles in [0, MAX_CYCLES + 1, u64::MAX] {
        rejected(TaskConfig { cycles: Some(cycles), ..base() }, "cycles", MAX_CYCLES.to_string());
    }
    for steps in [0, MAX_EPISODE_STEPS + 1] {
        let config = TaskConfig { max_episode_steps: Some(steps), ..base() };
        rejected(config, "max_episode_steps", MAX_EPISODE_STEPS.to_string());
    }
    let cycles = vec![CycleSpec::paper(1200.0, 0.01); MAX_SCHEDULE_CYCLES + 1];
    let config = TaskConfig { scenario: Scenario::Schedule { cycles }, ..base() };
    rejected(config, "scenario.cycles", MAX_SCHEDULE_CYCLES.to_string());
    for rpm in [RPM_RANGE[0] * 0.99, RPM_RANGE[1] * 1.01, 1e-300, f64::NAN] {
        let limit = format!("[{}, {}]", RPM_RANGE[0], RPM_RANGE[1]);
        rejected(TaskConfig { scenario: Scenario::Steady { rpm, lift_mm: 8.0 }, ..base() }, "scenario.rpm", limit);
        let random = Scenario::Random { rpm: [120.0, rpm], lift_mm: [5.0, 12.0], duration_deg: [220.0, 300.0] };
        let limit = format!("[{}, {}]", RPM_RANGE[0], RPM_RANGE[1]);
        rejected(TaskConfig { scenario: random, ..base() }, "scenario.rpm", limit);
    }
    // The largest of each is accepted and steps.
    let cycles = vec![CycleSpec::paper(RPM_RANGE[1], 0.01); MAX_SCHEDULE_CYCLES];
    let config = TaskConfig {
        decimation: MAX_DECIMATION,
        cycles: Some(MAX_CYCLES),
        max_episode_steps: Some(MAX_EPISODE_STEPS),
        scenario: Scenario::Schedule { cycles },
        ..base()
    };
    let mut t = task(config);
    assert!(t.observation().iter().all(|v| v.is_finite()));
    t.step(&[0.0]).unwrap();
    let slowest = Scenario::Steady { rpm: RPM_RANGE[0], lift_mm: 8.0 };
    task(TaskConfig { substeps: MAX_SUBSTEPS, scenario: slowest, ..base() }).step(&[0.0]).unwrap();
}

#[test]
fn randomization_draws_a_true_plant_per_episode_and_keeps_the_nominal_controller() {
    let mut config = TaskConfig::default();
    config.randomize.insert("m".into(), [0.8, 1.2]);
    let mut t = task(config);
    let mut masses = Vec::new();
    for seed in 0..5 {
        t.reset(Some(seed)).unwrap();
        masses.push(t.sim().params().m);
        assert_eq!(t.sim().controller().as_backstepping().unwrap().nominal().m, Params::default().m);
    }
    let m0 = Params::default().m;
    assert!(masses.iter().all(|&m| (0.8 * m0..=1.2 * m0).contains(&m)));
    assert!(masses.windows(2).all(|w| w[0] != w[1]));
}

#[test]
fn a_nominal_share_of_episodes_keeps_the_nominal_plant_reproducibly() {
    let masses = |nominal_share: f64| {
        let mut config = TaskConfig { nominal_share, ..TaskConfig::default() };
        config.randomize.insert("m".into(), [0.8, 1.2]);
        let mut t = task(config);
        t.reset(Some(3)).unwrap();
        (0..200)
            .map(|_| {
                t.reset(None).unwrap();
                t.sim().params().m
            })
            .collect::<Vec<_>>()
    };
    let m0 = Params::default().m;
    let nominal = |ms: &[f64]| ms.iter().filter(|&&m| m == m0).count();
    let half = masses(0.5);
    assert_eq!(half, masses(0.5), "the same seed draws the same episodes");
    assert!((70..=130).contains(&nominal(&half)), "{} of 200 episodes nominal", nominal(&half));
    assert!(half.iter().all(|&m| (0.8 * m0..=1.2 * m0).contains(&m)));
    assert_eq!(nominal(&masses(0.0)), 0);
    assert_eq!(nominal(&masses(1.0)), 200);
    for share in [-0.1, 1.5, f64::NAN] {
        let config = TaskConfig { nominal_share: share, ..TaskConfig::default() };
        assert!(matches!(Task::new(config), Err(Error::InvalidInput { name: "nominal_share", .. })));
    }
}

#[test]
fn a_corner_of_the_randomization_that_breaks_a_constraint_is_refused_naming_both_fields() {
    let mut config = TaskConfig::default();
    config.randomize.insert("x_max".into(), [1.0, 1.3]);
    config.randomize.insert("stroke_end".into(), [0.8, 1.0]);
    match Task::new(config.clone()) {
        Err(Error::InfeasibleRandomization { fields, corner, .. }) => {
            assert_eq!(fields, ["x_max", "stroke_end"]);
            assert_eq!(corner, "stroke_end x 0.8, x_max x 1.3");
        }
        other => panic!("expected the infeasible corner, got {other:?}"),
    }
    // Each end alone is a valid plant: only the corner is infeasible.
    for (name, range) in [("x_max", [1.0, 1.3]), ("stroke_end", [0.8, 1.0])] {
        let alone = TaskConfig { randomize: [(name.to_string(), range)].into(), ..TaskConfig::default() };
        assert!(Task::new(alone).is_ok(), "{name}");
    }
}

#[test]
fn a_configuration_that_validates_starts_every_episode() {
    // Ranges on the fields of every cross-field constraint, some infeasible at
    // a corner: whatever validates must never fail to start an episode.
    let names = ["p_l", "p_h", "p_min", "x_max", "stroke_end", "dead_band_pos", "spool_limit"];
    let mut draws = Rng::new(3);
    let (mut accepted, mut refused) = (0, 0);
    for _ in 0..60 {
        let mut config = TaskConfig { scenario: Scenario::random(), cycles: Some(1), ..TaskConfig::default() };
        for name in names {
            if draws.uniform() < 0.5 {
                let low = 0.5 + 0.5 * draws.uniform();
                config.randomize.insert(name.into(), [low, low + 0.6 * draws.uniform()]);
            }
        }
        let Ok(mut t) = Task::new(config) else {
            refused += 1;
            continue;
        };
        accepted += 1;
        for seed in 0..40 {
            t.reset(Some(seed)).expect("a validated configuration starts every episode");
        }
    }
    assert!(accepted > 5 && refused > 5, "both kinds drawn: {accepted} accepted, {refused} refused");
}

#[test]
fn a_snapshot_continues_exactly_as_the_original_and_a_damaged_one_is_refused() {
    let mut config = TaskConfig {
        baseline: ControllerKind::BifIlc,
        action_mode: ActionMode::ResidualGains,
        scenario: Scenario::random(),
        sensors: crate::physics::sensors::SensorConfig::realistic(),
        controller_options: crate::control::ControllerOptions::v2(),
        observation: ObservationSet::Extended,
        ..TaskConfig::default()
    };
    config.randomize.insert("m".into(), [0.8, 1.2]);
    let mut original = task(config);
    original.reset(Some(11)).unwrap();
    let action = |i: usize| [0.3 * (i as f64 * 0.1).sin(), 0.2, -0.1, 0.0, 0.4];
    for i in 0..700 {
        original.step(&action(i)).unwrap();
    }
    let bytes = original.snapshot();
    let mut copy = Task::from_snapshot(&bytes).unwrap();
    for i in 700..1400 {
        assert_eq!(copy.step(&action(i)).unwrap(), original.step(&action(i)).unwrap(), "step {i}");
        assert_eq!(copy.observation(), original.observation());
    }
    copy.reset(None).unwrap();
    original.reset(None).unwrap();
    assert_eq!(copy.sim().params(), original.sim().params(), "the seed stream is part of the snapshot");
    let mut altered = bytes.clone();
    *altered.last_mut().unwrap() ^= 1;
    for damaged in [&bytes[..bytes.len() - 1], &altered[..], &bytes[..20], b"not a snapshot"] {
        assert!(matches!(Task::from_snapshot(damaged), Err(Error::Snapshot { .. })));
    }
}

/// The `extended` observation's entries by name, of a task's current observation.
fn entry(t: &Task, name: &str) -> f32 {
    let names = t.observation_names();
    t.observation()[names.iter().position(|n| *n == name).unwrap()]
}

#[test]
fn the_extended_observation_adds_its_entries_before_the_gains() {
    for (mode, gains) in [(ActionMode::Residual, 0), (ActionMode::ResidualGains, GAIN_FACTORS)] {
        let t = task(TaskConfig { action_mode: mode, observation: ObservationSet::Extended, ..TaskConfig::default() });
        let names = t.observation_names();
        assert_eq!(names.len(), t.obs_dim());
        assert_eq!(t.obs_dim(), OBSERVATION_NAMES.len() + EXTENDED_OBSERVATION_NAMES.len() + gains);
        assert_eq!(&names[OBSERVATION_NAMES.len()..][..EXTENDED_OBSERVATION_NAMES.len()], EXTENDED_OBSERVATION_NAMES);
    }
    let plain = task(TaskConfig::default());
    assert_eq!(plain.observation_names(), OBSERVATION_NAMES, "the readings set is the ids before -v3's");
}

#[test]
fn the_previous_cycle_s_error_is_read_at_the_same_crank_angle_and_ahead() {
    let mut history = ErrorHistory::new();
    for bin in 0..720 {
        history.record(0, bin as f64 + 0.5, bin as f64 * 1e-6);
    }
    history.record(1, 0.2, 1.0);
    for (crank_deg, ahead) in [(3.7, 0), (3.7, 20), (710.0, 20), (0.0, 5)] {
        let expected = ((crank_deg as usize + ahead) % 720) as f64 * 1e-6;
        assert_eq!(history.previous_at(crank_deg, ahead), expected, "{crank_deg} + {ahead}");
    }
    history.clear();
    assert_eq!(history.previous_at(3.7, 0), 0.0, "a new episode starts with no previous cycle");
}

#[test]
fn on_a_steady_cycle_the_previous_error_is_today_s_error_and_the_estimates_follow_the_options() {
    let config = TaskConfig { observation: ObservationSet::Extended, ..TaskConfig::default() };
    let mut t = task(config);
    let (mut squared_error, mut squared_difference, mut first_cycle_previous) = (0.0f32, 0.0f32, 0.0f32);
    let mut closed_time = Vec::new();
    for _ in 0..1500 {
        t.step(&[0.0]).unwrap();
        let cycle = t.sim().current_cycle().index;
        if cycle == 0 {
            first_cycle_previous = first_cycle_previous.max(entry(&t, "previous_error").abs());
        }
        if cycle == 2 {
            let error = entry(&t, "lift_error");
            squared_error += error * error;
            squared_difference += (entry(&t, "previous_error") - error).powi(2);
            closed_time.push((entry(&t, "reference"), entry(&t, "reference_closed_time")));
        }
        // Ideal sensors read as they are: the pressure estimates are the readings.
        assert_eq!(entry(&t, "estimated_p_b"), entry(&t, "p_b"));
        assert_eq!(entry(&t, "estimated_p_d"), entry(&t, "p_d"));
    }
    assert_eq!(first_cycle_previous, 0.0, "no previous cycle in the first");
    // The cycle repeats: last cycle's error at this angle is today's, to a
    // fraction of the error (it is a 1-deg mean of ticks, today's one sample,
    // and BIF's delay adapts from cycle to cycle).
    let (rms_error, rms_difference) = (squared_error.sqrt(), squared_difference.sqrt());
    assert!(rms_difference < 0.2 * rms_error, "{rms_error} {rms_difference}");
    let open = closed_time.iter().filter(|(reference, _)| *reference > 0.0);
    assert!(
        open.clone().count() > 100 && open.clone().all(|(_, closed)| *closed == 0.0),
        "0 while the reference is open"
    );
    let after: Vec<f32> =
        closed_time.iter().skip_while(|(r, _)| *r == 0.0).filter(|(r, _)| *r == 0.0).map(|c| c.1).collect();
    assert!(after.windows(2).all(|w| w[1] > w[0]) && after.len() > 10, "it grows once the reference closed");
    // 20 steps of 0.2 ms: 4 ms, 0.4 of the 10-ms scale, after the first sample.
    assert!((after[20] - after[0] - 0.4).abs() < 1e-4, "{} {}", after[0], after[20]);

    let mut model = task(TaskConfig {
        observation: ObservationSet::Extended,
        sensors: crate::physics::sensors::SensorConfig::realistic(),
        controller_options: crate::control::ControllerOptions::v2(),
        ..TaskConfig::default()
    });
    let differs = (0..300).any(|_| {
        model.step(&[0.0]).unwrap();
        entry(&model, "estimated_p_b") != entry(&model, "p_b")
    });
    assert!(differs, "the model estimator's P_B is its own, not the noisy reading");
}
