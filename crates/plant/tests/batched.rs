//! Loops ticked together ([`tick_batch`]) follow, bit for bit, the
//! trajectories they follow alone, whatever the batch holds: different
//! plants, noise seeds, residuals, integrators and substeps, and loops that
//! sit out some ticks.

use fvvha_plant::closed_loop::batch::tick_batch;
use fvvha_plant::physics::ode::Method;
use fvvha_plant::physics::sensors::SensorConfig;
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
        3 => (Method::Rk4, 8),
        7 => (Method::Ros2, 3),
        _ => (Method::Ros2, 2),
    };
    let sensors = if i % 2 == 0 { SensorConfig::realistic() } else { SensorConfig::ideal() };
    let config = SimConfig { method, substeps, seed: i as u64, sensors, ..SimConfig::default() };
    ClosedLoop::new(p, controller, schedule, config).unwrap()
}

fn residual(i: usize, tick: u64) -> f64 {
    0.3 * ((tick as f64) * 0.003 + i as f64).sin()
}

/// Loop `i` sits out tick `tick` (both runs skip it).
fn sits_out(i: usize, tick: u64) -> bool {
    (tick + 3 * i as u64) % 29 == 0
}

#[test]
fn a_batched_tick_is_bit_for_bit_the_single_tick() {
    let mut alone: Vec<ClosedLoop> = (0..LOOPS).map(closed_loop).collect();
    let mut together: Vec<ClosedLoop> = (0..LOOPS).map(closed_loop).collect();
    let mut reports = vec![None; LOOPS];
    let mut on_lanes = 0;
    let mut landings = 0;
    for tick in 0..TICKS {
        let residuals: Vec<f64> = (0..LOOPS).map(|i| residual(i, tick)).collect();
        let active: Vec<bool> = (0..LOOPS).map(|i| !sits_out(i, tick)).collect();
        on_lanes += tick_batch(&mut together, &residuals, &active, &mut reports);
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
    // Most ROS2 loop-substeps of a moving valve go through the lanes.
    let ros2_substeps = (LOOPS - 1) as u64 * TICKS * 2;
    assert!(on_lanes as u64 > ros2_substeps / 10, "{on_lanes} of about {ros2_substeps} ROS2 substeps on lanes");
}

#[test]
fn a_failing_loop_fails_alone() {
    let mut loops: Vec<ClosedLoop> = (0..5).map(closed_loop).collect();
    let mut reports = vec![None; 5];
    let residuals = [0.0, f64::NAN, 0.0, 0.0, 0.0];
    tick_batch(&mut loops, &residuals, &[true; 5], &mut reports);
    assert!(matches!(reports[1], Some(Err(_))), "{:?}", reports[1]);
    let mut single = closed_loop(0);
    let expected = single.tick(0.0);
    assert_eq!(format!("{:?}", reports[0]), format!("{:?}", Some(expected)));
    assert!(reports.iter().enumerate().all(|(i, r)| i == 1 || matches!(r, Some(Ok(_)))));
}
