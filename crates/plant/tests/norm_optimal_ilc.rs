//! The norm-optimal ILC (`ilc_law = "norm-optimal"`) on the `-v2`
//! controller: it learns most of the headroom above BIF on the realistic
//! sensors and closes on time, its lifted model is a contraction on the
//! nominal plant, and the P-type law is untouched by it.

use fvvha_plant::closed_loop::lifted::{contraction, identify, identify_on};
use fvvha_plant::closed_loop::sim::{ClosedLoop, SimConfig};
use fvvha_plant::control::{AnyController, BifIlc, ControllerOptions, IlcLaw, IlcLawKind};
use fvvha_plant::physics::ode::Method;
use fvvha_plant::physics::sensors::SensorConfig;
use fvvha_plant::reference::{CycleSpec, LiftSchedule};
use fvvha_plant::{ControllerGains, ControllerKind, CycleMetrics, GainSet, Params};

const LEARNING_CYCLES: u64 = 80;
const SCORED: usize = 3;

fn options(kind: IlcLawKind) -> ControllerOptions {
    ControllerOptions { ilc_law: IlcLaw::of(kind), ..ControllerOptions::v2() }
}

fn config(sensors: SensorConfig, seed: u64) -> SimConfig {
    SimConfig { method: Method::Ros2, substeps: 2, sensors, noise_seed: seed, ..SimConfig::default() }
}

fn controller(kind: ControllerKind, law: IlcLawKind) -> AnyController {
    let gains = ControllerGains::shipped(GainSet::NoiseMatched, "default-valve").unwrap();
    AnyController::with_options(kind, Params::default(), &gains, options(law)).unwrap()
}

/// The last `SCORED` of `cycles` cycles of `kind` at 1200 r/min and 12 mm.
fn scored(kind: ControllerKind, law: IlcLawKind, cycles: u64, sensors: SensorConfig, seed: u64) -> Vec<CycleMetrics> {
    let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap();
    let mut sim = ClosedLoop::new(Params::default(), controller(kind, law), schedule, config(sensors, seed)).unwrap();
    let all = sim.run_cycles(cycles, None).unwrap();
    all[all.len() - SCORED..].to_vec()
}

fn rms_mm(cycles: &[CycleMetrics]) -> f64 {
    cycles.iter().map(|c| c.rms_error).sum::<f64>() / cycles.len() as f64 * 1e3
}

fn worst(cycles: &[CycleMetrics], of: impl Fn(&CycleMetrics) -> f64) -> f64 {
    cycles.iter().map(of).fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn it_learns_most_of_the_headroom_under_the_v2_sensors_and_closes_on_time() {
    let sensors = SensorConfig::realistic();
    for seed in 0..2 {
        let bif = scored(ControllerKind::Bif, IlcLawKind::PType, 6, sensors, seed);
        let ilc = scored(ControllerKind::BifIlc, IlcLawKind::NormOptimal, LEARNING_CYCLES, sensors, seed);
        let late = |c: &CycleMetrics| c.late_closing_ms.unwrap_or(f64::INFINITY);
        let landing = |c: &CycleMetrics| c.seating_velocity;
        let (ratio, ilc_late, bif_late) = (rms_mm(&ilc) / rms_mm(&bif), worst(&ilc, late), worst(&bif, late));
        eprintln!(
            "seed {seed}: RMS {:.3} against BIF's {:.3} mm ({ratio:.2}x); late closing {ilc_late:.1} against {bif_late:.1} ms; \
             landing {:.2} against {:.2} m/s",
            rms_mm(&ilc),
            rms_mm(&bif),
            worst(&ilc, landing),
            worst(&bif, landing)
        );
        assert!(ratio < 0.3, "seed {seed}: {ratio:.2}x BIF's RMS");
        assert!(ilc_late <= bif_late, "seed {seed}: closes {ilc_late} ms late, BIF {bif_late}");
        assert!(worst(&ilc, landing) <= worst(&bif, landing) + 0.05, "seed {seed}: lands harder than BIF");
    }
}

#[test]
fn the_p_type_law_is_the_default_and_unchanged() {
    let sensors = SensorConfig::realistic();
    let default = ControllerOptions::v2();
    assert_eq!(default.ilc_law, IlcLaw::of(IlcLawKind::PType));
    let gains = ControllerGains::shipped(GainSet::NoiseMatched, "default-valve").unwrap();
    let plain = AnyController::with_options(ControllerKind::BifIlc, Params::default(), &gains, default).unwrap();
    let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap();
    let mut sim = ClosedLoop::new(Params::default(), plain, schedule, config(sensors, 1)).unwrap();
    let AnyController::BifIlc(BifIlc { lifted, .. }) = sim.controller() else { unreachable!() };
    assert!(lifted.is_none(), "the P-type law identifies no model");
    let p_type = sim.run_cycles(4, None).unwrap();
    let explicit = scored(ControllerKind::BifIlc, IlcLawKind::PType, 4, sensors, 1);
    assert_eq!(&p_type[p_type.len() - SCORED..], &explicit[..]);
}

#[test]
fn the_nominal_model_contracts_on_the_nominal_plant_and_is_checked_on_the_mismatch_plants() {
    let AnyController::BifIlc(bif_ilc) = controller(ControllerKind::BifIlc, IlcLawKind::NormOptimal) else {
        unreachable!()
    };
    let spec = CycleSpec::paper(1200.0, 0.012);
    let ideal = config(SensorConfig::ideal(), 0);
    let model = identify(&bif_ilc, spec, &ideal).unwrap();
    let step = bif_ilc.law.learning_step;
    let nominal = contraction(&model, &model.g, step);
    assert!(nominal < 1.0, "||I + beta L G|| = {nominal} on the nominal plant");
    // The mismatch plants (docs/controllers.md reports each norm as found).
    let p = Params::default();
    for (name, truth) in [
        ("C_dC -20 %", Params { c_dc: p.c_dc * 0.8, ..p }),
        ("friction x1.5", Params { sigma0: p.sigma0 * 1.5, sigma1: p.sigma1 * 1.5, sigma2: p.sigma2 * 1.5, ..p }),
        ("mass +20 %", Params { m: p.m * 1.2, ..p }),
    ] {
        let truth_model = identify_on(&bif_ilc, &truth, spec, &ideal).unwrap();
        let norm = contraction(&model, &truth_model.g, step);
        eprintln!("{name}: ||I + beta L G_true|| = {norm:.3}");
        assert!(norm.is_finite());
    }
}
