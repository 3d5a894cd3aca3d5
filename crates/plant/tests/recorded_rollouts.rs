//! The `-v0` environments (ideal valve, printed gains) reproduce exactly the
//! rollout recorded before the real valve became the default, the `-v1`
//! task (real valve, matched gains, the readings as they are, no seat logic)
//! the rollouts recorded before the estimator and the seat logic existed,
//! and the `-v2` task (realistic sensors, model estimator, seat logic,
//! noise-matched gains, ROS2 x2) those recorded with its agents' release,
//! before the equations became generic over lanes.

use fvvha_plant::control::ControllerOptions;
use fvvha_plant::physics::ode::Method;
use fvvha_plant::physics::params::FIELDS;
use fvvha_plant::physics::sensors::{Channel, SensorConfig};
use fvvha_plant::task::{ActionMode, Scenario, Task, TaskConfig};
use fvvha_plant::{ControllerGains, GainSet, Params};

/// 600 steps from seed 42 with a fixed action pattern: the summed reward, the
/// true lift and the observation at the end.
fn rollout(config: TaskConfig) -> (f64, f64, Vec<f32>) {
    let mut task = Task::new(config).unwrap();
    task.reset(Some(42)).unwrap();
    let mut reward = 0.0;
    let dim = task.action_dim();
    for i in 0..600 {
        let action: Vec<f64> = (0..dim).map(|j| (f64::from(i * 7 + j as i32 * 3) * 0.37).sin() * 0.5).collect();
        reward += task.step(&action).unwrap().reward;
    }
    (reward, task.sim().state().lift, task.observation().to_vec())
}

#[test]
fn a_v0_rollout_is_bit_for_bit_the_recorded_one() {
    let ideal = Params::preset("ideal-valve").unwrap();
    let mut config = TaskConfig {
        action_mode: ActionMode::ResidualGains,
        scenario: Scenario::random(),
        gains: ControllerGains::printed(),
        params: FIELDS.iter().map(|f| f.name.to_string()).zip(ideal.values()).collect(),
        ..TaskConfig::default()
    };
    for (name, low, high) in [("m", 0.8, 1.2), ("beta_e", 0.7, 1.3), ("c_dc", 0.85, 1.15)] {
        config.randomize.insert(name.into(), [low, high]);
    }
    config.sensors = SensorConfig { lift: Channel { noise_std: 5e-6, quantum: 0.0 }, ..SensorConfig::default() };
    let mut task = Task::new(config).unwrap();
    task.reset(Some(42)).unwrap();
    let mut reward = 0.0;
    for i in 0..400 {
        let action: Vec<f64> = (0..5).map(|j| (f64::from(i * 7 + j * 3) * 0.37).sin() * 0.5).collect();
        reward += task.step(&action).unwrap().reward;
    }
    // Recorded with the ideal valve as the default plant and Tables 3-4 as the only gains.
    assert_eq!(reward, -0.636484214509841);
    assert_eq!(task.sim().state().lift, 0.005508687958998948);
    let recorded: [f32; 20] = [
        0.0031449113,
        0.5509403,
        0.55062574,
        0.55062574,
        0.55062574,
        0.55062574,
        0.0,
        0.050025478,
        0.41564846,
        0.050024603,
        -0.31694475,
        0.56069845,
        0.8162339,
        -0.57772166,
        0.43514508,
        0.55062574,
        -0.40260127,
        -0.4445959,
        0.0072119078,
        0.4510096,
    ];
    assert_eq!(task.observation(), &recorded[..]);
}

#[test]
fn v1_rollouts_are_bit_for_bit_the_recorded_ones() {
    let steady = TaskConfig { residual_scale: 5.0, ..TaskConfig::default() };
    let recorded: [f32; 16] = [
        -0.85511285,
        0.87413675,
        0.959648,
        0.9901011,
        1.0321786,
        1.0918963,
        0.78409255,
        0.04901905,
        0.6302703,
        0.053031728,
        0.46787986,
        -0.2570901,
        0.95066744,
        0.3102119,
        1.0,
        1.2,
    ];
    assert_eq!(rollout(steady), (-298.90938065017866, 0.008760510275756165, recorded.to_vec()));

    let mut randomized = TaskConfig {
        action_mode: ActionMode::ResidualGains,
        scenario: Scenario::random(),
        residual_scale: 5.0,
        ..TaskConfig::default()
    };
    for (name, low, high) in [("m", 0.8, 1.2), ("valve_dead_time", 0.7, 1.3), ("mu_d_pos", 0.7, 1.3)] {
        randomized.randomize.insert(name.into(), [low, high]);
    }
    randomized.sensors = SensorConfig {
        lift: Channel { noise_std: 5e-6, quantum: 0.0 },
        p_b: Channel { noise_std: 5e3, quantum: 0.0 },
        ..SensorConfig::default()
    };
    let recorded: [f32; 20] = [
        -0.0031735154,
        -0.00031735154,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.049758047,
        0.05,
        0.05,
        -0.306841,
        -1.0,
        -0.13833217,
        -0.9903859,
        0.43514508,
        0.55062574,
        0.27117392,
        0.49684304,
        0.17068005,
        -0.34505334,
    ];
    assert_eq!(rollout(randomized), (-8219.428328160971, 0.0, recorded.to_vec()));
}

/// The `-v2` task's dynamics, controller and sensors.
fn v2(action_mode: ActionMode, scenario: Scenario) -> TaskConfig {
    TaskConfig {
        action_mode,
        scenario,
        gains: ControllerGains::shipped(GainSet::NoiseMatched, "default-valve").unwrap(),
        sensors: SensorConfig::realistic(),
        controller_options: ControllerOptions::v2(),
        method: Method::Ros2,
        substeps: 2,
        residual_scale: 1.0,
        ..TaskConfig::default()
    }
}

#[test]
fn v2_rollouts_are_bit_for_bit_the_recorded_ones() {
    let steady = v2(ActionMode::Residual, TaskConfig::default().scenario);
    let recorded: [f32; 16] = [
        -0.2964315,
        0.9300049,
        0.959648,
        0.9901011,
        1.0321786,
        1.0918963,
        0.78409255,
        0.04924774,
        0.66947937,
        0.055122375,
        0.43624878,
        -0.30439246,
        0.95066744,
        0.3102119,
        1.0,
        1.2,
    ];
    assert_eq!(rollout(steady), (-386.10126825438704, 0.00932471794883204, recorded.to_vec()));

    let mut randomized = v2(ActionMode::ResidualGains, Scenario::random());
    for (name, low, high) in [("m", 0.8, 1.2), ("beta_e", 0.7, 1.3), ("v_c", 0.8, 1.2), ("mu_d_pos", 0.7, 1.5)] {
        randomized.randomize.insert(name.into(), [low, high]);
    }
    let recorded: [f32; 20] = [
        -1.3876778,
        0.5701172,
        0.70888495,
        0.71299225,
        0.71908766,
        0.7290681,
        0.10311309,
        0.05039215,
        0.37158966,
        0.049743652,
        0.26055908,
        0.36732978,
        0.94725007,
        0.3204955,
        0.16509026,
        0.9127713,
        0.27117392,
        0.49684304,
        0.17068005,
        -0.34505334,
    ];
    assert_eq!(rollout(randomized), (-319.53414828342545, 0.0057080858686684435, recorded.to_vec()));
}
