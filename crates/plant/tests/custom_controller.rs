//! A controller of the user's own plugs into the closed loop through the
//! public `Controller` trait.

use fvvha_plant::physics::sensors::Readings;
use fvvha_plant::{ClosedLoop, Controller, CycleSpec, LiftSchedule, Params, SimConfig, Trajectory};

/// Proportional lift feedback: u = gain (x_1d - lift), clipped to the valve's range.
struct Proportional {
    gain: f64,
    resets: u32,
}

impl Controller for Proportional {
    fn reset(&mut self) {
        self.resets += 1;
    }
    fn command(&mut self, t: f64, readings: &Readings, schedule: &LiftSchedule) -> f64 {
        (self.gain * (schedule.sample(t).lift - readings.lift)).clamp(-10.0, 10.0)
    }
}

#[test]
fn a_user_controller_runs_the_loop_and_opens_the_valve() {
    let params = Params::default();
    let schedule = LiftSchedule::steady(CycleSpec::paper(120.0, 0.012)).unwrap();
    let controller = Proportional { gain: 5000.0, resets: 0 };
    let mut sim: ClosedLoop<Proportional> =
        ClosedLoop::new(params, controller, schedule, SimConfig::default()).unwrap();
    let mut trajectory = Trajectory::with_capacity(10_000, 10);
    let cycles = sim.run_cycles(1, Some(&mut trajectory)).unwrap();
    assert_eq!(cycles.len(), 1);
    let peak = trajectory.lift.iter().copied().fold(0.0, f64::max);
    // Crude as it is (it overshoots to the stroke end), it opens the valve and lets it close.
    assert!(peak > 0.8 * 0.012, "peak lift {peak} m for a 12 mm reference");
    assert!(trajectory.lift.last().unwrap() < &1e-3, "still open at the end of the cycle");
    sim.reset(1);
    assert_eq!(sim.controller().resets, 1);
}
