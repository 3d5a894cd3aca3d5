//! Runs `TICKS` closed-loop ticks of one configuration of the tick benchmark
//! (1200 r/min, 12 mm, from rest), for counting instructions per tick with
//! callgrind, which does not depend on what else the machine runs:
//!
//! `valgrind --tool=callgrind target/release/examples/tick_instructions CONFIG 10000`
//! minus the same with `0` ticks (the set-up), divided by 10 000 (two cycles).
//!
//! CONFIG: `bif_v0` (ideal valve, printed gains), `bif_v1`, `nobif_v1`,
//! `pid_v1`, `bif_ilc_v1` (default valve, matched gains, ideal sensors, the
//! readings as they are), `bif_v2`, `nobif_v2`, `pid_v2`, `bif_ilc_v2` (the
//! realistic sensors, the model estimator, the seat logic, the noise-matched gains).
//! Optional METHOD SUBSTEPS (default `rk4 8`): the integrator, e.g. `ros2 2`.

use fvvha_plant::control::ControllerOptions;
use fvvha_plant::physics::sensors::SensorConfig;
use fvvha_plant::{
    AnyController, ClosedLoop, ControllerGains, ControllerKind, CycleSpec, GainSet, LiftSchedule, Params, SimConfig,
};

fn usage() -> ! {
    eprintln!(
        "usage: tick_instructions bif_v0|bif_v1|nobif_v1|pid_v1|bif_ilc_v1|bif_v2|nobif_v2|pid_v2|bif_ilc_v2 TICKS [METHOD SUBSTEPS]"
    );
    std::process::exit(2);
}

fn main() -> fvvha_plant::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (config, ticks, method, substeps) = match args.as_slice() {
        [config, ticks] => (config, ticks, "rk4", "8"),
        [config, ticks, method, substeps] => (config, ticks, method.as_str(), substeps.as_str()),
        _ => usage(),
    };
    let ticks: u64 = ticks.parse().unwrap_or_else(|_| usage());
    let method = serde_json::from_str(&format!("{method:?}")).unwrap_or_else(|_| usage());
    let substeps: usize = substeps.parse().unwrap_or_else(|_| usage());
    let (kind, version) = config.rsplit_once('_').unwrap_or_else(|| usage());
    let kind: ControllerKind = kind.replace("bif_ilc", "bif+ilc").parse()?;
    let (params, gains, options, sensors) = match version {
        "v0" => (
            Params::preset("ideal-valve")?,
            ControllerGains::printed(),
            ControllerOptions::default(),
            SensorConfig::ideal(),
        ),
        "v1" => (Params::default(), ControllerGains::matched(), ControllerOptions::default(), SensorConfig::ideal()),
        "v2" => (
            Params::default(),
            ControllerGains::shipped(GainSet::NoiseMatched, "default-valve")?,
            ControllerOptions::v2(),
            SensorConfig::realistic(),
        ),
        _ => usage(),
    };
    let controller = AnyController::with_options(kind, params, &gains, options)?;
    let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012))?;
    let mut sim =
        ClosedLoop::new(params, controller, schedule, SimConfig { sensors, method, substeps, ..SimConfig::default() })?;
    let mut lift = 0.0;
    for _ in 0..ticks {
        lift += sim.tick(0.0)?.state.lift;
    }
    println!("{ticks} ticks, mean lift {:.6} mm", lift / ticks.max(1) as f64 * 1e3);
    Ok(())
}
