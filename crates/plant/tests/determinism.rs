//! Same seed, same trajectory; a clone is a complete snapshot.

use fvvha_plant::physics::sensors::{Channel, SensorConfig};
use fvvha_plant::{
    AnyController, ClosedLoop, ControllerGains, ControllerKind, CycleSpec, LiftSchedule, Params, SimConfig, Trajectory,
};

fn noisy_loop(seed: u64) -> ClosedLoop {
    let p = Params::default();
    let sensors = SensorConfig {
        lift: Channel { noise_std: 2e-6, quantum: 1e-6 },
        p_c: Channel { noise_std: 2e3, quantum: 0.0 },
        ..SensorConfig::default()
    };
    let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.010)).unwrap();
    let controller = AnyController::new(ControllerKind::Bif, p, &ControllerGains::matched()).unwrap();
    ClosedLoop::new(p, controller, schedule, SimConfig { noise_seed: seed, sensors, ..SimConfig::default() }).unwrap()
}

fn record(sim: &mut ClosedLoop, ticks: u64) -> Trajectory {
    let mut t = Trajectory::with_capacity(ticks as usize, 1);
    sim.run(ticks, Some(&mut t)).unwrap();
    t
}

#[test]
fn same_seed_same_trajectory_other_seed_other_noise() {
    let a = record(&mut noisy_loop(3), 3000);
    let b = record(&mut noisy_loop(3), 3000);
    assert_eq!(a, b);
    let c = record(&mut noisy_loop(4), 3000);
    assert_ne!(a.command, c.command);
}

#[test]
fn a_clone_continues_exactly_like_the_original_and_reset_restarts() {
    let mut sim = noisy_loop(11);
    sim.run(1700, None).unwrap();
    let mut snapshot = sim.clone();
    let a = record(&mut sim, 2000);
    let b = record(&mut snapshot, 2000);
    assert_eq!(a, b);
    sim.reset(11);
    let again = record(&mut sim, 1000);
    let fresh = record(&mut noisy_loop(11), 1000);
    assert_eq!(again, fresh);
}
