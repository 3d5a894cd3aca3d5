//! Bad input gives a typed error naming the problem; no panic, no silent NaN.

use fvvha_plant::control::{Backstepping, BacksteppingConfig, BacksteppingGains};
use fvvha_plant::physics::sensors::{Channel, SensorConfig};
use fvvha_plant::{
    AnyController, ClosedLoop, ControllerGains, ControllerKind, CycleSpec, Error, LiftSchedule, Params, SimConfig,
};

fn schedule() -> LiftSchedule {
    LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap()
}

#[test]
fn non_finite_residuals_are_rejected_and_the_state_is_kept() {
    let p = Params::default();
    let mut sim = ClosedLoop::new(
        p,
        AnyController::new(ControllerKind::Bif, p, &ControllerGains::matched()).unwrap(),
        schedule(),
        SimConfig::default(),
    )
    .unwrap();
    sim.run(100, None).unwrap();
    let before = sim.clone();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        match sim.tick(bad) {
            Err(Error::InvalidInput { name: "residual", .. }) => {}
            other => panic!("expected InvalidInput for {bad}, got {other:?}"),
        }
    }
    assert_eq!(sim, before, "a rejected input changes nothing");
    sim.tick(0.0).unwrap();
}

#[test]
fn invalid_parameters_sensors_gains_and_options_are_named() {
    let mut p = Params::default();
    p.v_c = -1.0;
    let err = ClosedLoop::new(p, AnyController::None, schedule(), SimConfig::default()).unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { field: "v_c", .. }), "{err}");
    assert!(err.to_string().contains("v_c") && err.to_string().contains("in [1e-9, 1e-2] m^3"), "{err}");

    let p = Params::default();
    let sensors = SensorConfig { p_b: Channel { noise_std: f64::NAN, quantum: 0.0 }, ..SensorConfig::default() };
    let err =
        ClosedLoop::new(p, AnyController::None, schedule(), SimConfig { sensors, ..SimConfig::default() }).unwrap_err();
    assert!(err.to_string().contains("sensor_noise.p_b"), "{err}");

    let err = ClosedLoop::new(p, AnyController::None, schedule(), SimConfig { substeps: 0, ..SimConfig::default() })
        .unwrap_err();
    assert!(err.to_string().contains("substeps"), "{err}");

    let mut bif = Backstepping::new(BacksteppingConfig::bif(ControllerGains::matched().bif), p).unwrap();
    let err = bif.set_gains(BacksteppingGains { kvc: f64::NAN, ..BacksteppingGains::TABLE3 }).unwrap_err();
    assert!(err.to_string().contains("kvc"), "{err}");
    assert_eq!(*bif.gains(), ControllerGains::matched().bif, "rejected gains are not applied");

    let err = "lqr".parse::<ControllerKind>().unwrap_err();
    assert!(err.to_string().contains("controller"), "{err}");
}

#[test]
fn a_numerical_blow_up_stops_with_the_tick_and_state() {
    // The smallest chamber C, 1e-9 m^3, fed through the open valve has a
    // pressure mode of 1e7 1/s and more: RK4 at 2.5 us diverges, and the loop
    // must say so instead of returning NaN.
    let mut p = Params::default();
    p.v_c = 1e-9;
    let mut sim = ClosedLoop::new(p, AnyController::None, schedule(), SimConfig::default()).unwrap();
    let mut failure = None;
    for _ in 0..5000 {
        match sim.tick(5.0) {
            Ok(report) => assert!(report.state.is_finite(), "a non-finite state escaped: {report:?}"),
            Err(e) => {
                failure = Some(e);
                break;
            }
        }
    }
    let failure = failure.expect("the blow-up is reported");
    assert!(matches!(failure, Error::NumericalFailure { .. }), "{failure}");
    assert!(failure.to_string().contains("tick"), "{failure}");
    assert_eq!(sim.tick(0.0).unwrap_err(), failure, "the loop stays stopped");
}

#[test]
fn bad_estimators_seat_logic_settings_and_sensor_files_are_named() {
    use fvvha_plant::control::{ControllerOptions, EstimatorConfig, EstimatorKind};
    let p = Params::default();
    let gains = ControllerGains::matched();
    for (estimator, name) in [
        (EstimatorConfig { cutoff_hz: -1.0, ..EstimatorConfig::of(EstimatorKind::Lowpass) }, "estimator.cutoff_hz"),
        (EstimatorConfig { cutoff_hz: f64::NAN, ..EstimatorConfig::default() }, "estimator.cutoff_hz"),
        (
            EstimatorConfig { pressure_correction: 1e7, ..EstimatorConfig::of(EstimatorKind::Model) },
            "estimator.pressure_correction",
        ),
    ] {
        for kind in [ControllerKind::Bif, ControllerKind::Pid, ControllerKind::BifIlc] {
            let options = ControllerOptions { estimator, seat_logic: true, ..ControllerOptions::default() };
            let err = AnyController::with_options(kind, p, &gains, options).unwrap_err();
            assert!(matches!(err, Error::InvalidInput { name: n, .. } if n == name), "{kind:?}: {err}");
        }
    }
    let err = "kalman".parse::<EstimatorKind>().unwrap_err();
    assert!(err.to_string().contains("\"measured\", \"lowpass\", \"model\""), "{err}");
    let config = BacksteppingConfig { seat_drain_opening: -0.3, ..BacksteppingConfig::bif(gains.bif) };
    let err = Backstepping::new(config, p).unwrap_err();
    assert!(matches!(err, Error::InvalidInput { name: "seat_drain_opening", .. }), "{err}");

    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("sensors-{}.toml", std::process::id()));
    std::fs::write(&path, "[lift]\nnoise = 1e-6\n").unwrap();
    let err = SensorConfig::resolve(path.to_str().unwrap()).unwrap_err();
    std::fs::remove_file(&path).unwrap();
    assert!(matches!(err, Error::ParameterFile { .. }) && err.to_string().contains("noise"), "{err}");
    let err = SensorConfig::resolve("noisy").unwrap_err();
    assert!(matches!(err, Error::InvalidChoice { name: "sensor_noise", .. }), "{err}");
}
