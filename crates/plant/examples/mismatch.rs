//! Case 1 (1200 r/min, 12 mm) when the true plant differs from the
//! controllers' nominal model, and with sensor noise: what the paper's rig had
//! and the nominal simulation lacks. Prints a Markdown table of the worst of 5
//! cycles after a settling cycle (BIF+ILC: the last of 30 learning cycles).
//!
//! `cargo run --release -p fvvha-plant --example mismatch`

use fvvha_plant::experiments::cases::{Case, PAPER_CONTROLLERS};
use fvvha_plant::physics::sensors::{Channel, SensorConfig};
use fvvha_plant::{AnyController, ClosedLoop, ControllerGains, LiftSchedule, Params, SimConfig};

fn main() {
    let nominal = Params::default();
    let noisy = SensorConfig {
        lift: Channel { noise_std: 5e-6, quantum: 1e-6 },
        p_b: Channel { noise_std: 5e3, quantum: 0.0 },
        p_c: Channel { noise_std: 5e3, quantum: 0.0 },
        p_d: Channel { noise_std: 5e3, quantum: 0.0 },
        spool: Channel { noise_std: 0.01, quantum: 0.0 },
    };
    let scenarios: [(&str, Params, SensorConfig); 5] = [
        ("nominal", nominal, SensorConfig::default()),
        ("valve flow gain C_dC -20 %", Params { c_dc: 0.8 * nominal.c_dc, ..nominal }, SensorConfig::default()),
        (
            "friction sigma_0..2 x1.5",
            Params {
                sigma0: 1.5 * nominal.sigma0,
                sigma1: 1.5 * nominal.sigma1,
                sigma2: 1.5 * nominal.sigma2,
                ..nominal
            },
            SensorConfig::default(),
        ),
        ("moving mass +20 %", Params { m: 1.2 * nominal.m, ..nominal }, SensorConfig::default()),
        ("sensor noise (5 um, 5 kPa, 0.01 valve units)", nominal, noisy),
    ];
    let case = Case::steady("case1", 1200.0, 12.0, 5);
    println!("| true plant / sensors | controller | max error mm | RMS error mm | seating velocity m/s |");
    println!("|---|---|---|---|---|");
    for (name, truth, sensors) in scenarios {
        for kind in PAPER_CONTROLLERS {
            let (specs, unscored) = case.schedule_for(kind);
            let schedule = LiftSchedule::new(specs.clone()).expect("valid schedule");
            let controller = AnyController::new(kind, nominal, &ControllerGains::matched()).expect("valid controller");
            let config = SimConfig { sensors, noise_seed: 1, ..SimConfig::default() };
            let mut sim = ClosedLoop::new(truth, controller, schedule, config).expect("valid loop");
            let cycles = match sim.run_cycles(specs.len() as u64, None) {
                Ok(c) => c,
                Err(e) => {
                    println!("| {name} | {} | failed: {e} | | |", kind.name());
                    continue;
                }
            };
            let measured = &cycles[unscored..];
            let worst = |f: fn(&fvvha_plant::CycleMetrics) -> f64| measured.iter().map(f).fold(0.0, f64::max);
            let rms = (measured.iter().map(|c| c.rms_error.powi(2)).sum::<f64>() / measured.len() as f64).sqrt();
            println!(
                "| {name} | {} | {:.3} | {:.3} | {:.3} |",
                kind.name(),
                worst(|c| c.max_abs_error) * 1e3,
                rms * 1e3,
                worst(|c| c.seating_velocity)
            );
        }
    }
}
