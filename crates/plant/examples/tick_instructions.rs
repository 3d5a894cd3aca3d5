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
//! Optional COPIES after them: that many loops ticked together (`tick_batch`),
//! their cycles staggered as in the tick benchmark's `*_batch64`, each
//! running TICKS ticks after the stagger (count the set-up with `0` ticks and
//! the same COPIES, and divide by TICKS x COPIES). Optional `sse2` after
//! COPIES keeps their lanes on SSE2 where the processor has AVX.

use fvvha_plant::closed_loop::batch::{set_avx, tick_batch, BatchScratch};
use fvvha_plant::control::ControllerOptions;
use fvvha_plant::physics::sensors::SensorConfig;
use fvvha_plant::{
    AnyController, ClosedLoop, ControllerGains, ControllerKind, CycleSpec, GainSet, LiftSchedule, Params, SimConfig,
};

fn usage() -> ! {
    eprintln!(
        "usage: tick_instructions bif_v0|bif_v1|nobif_v1|pid_v1|bif_ilc_v1|bif_v2|nobif_v2|pid_v2|bif_ilc_v2 TICKS [METHOD SUBSTEPS [COPIES [sse2]]]"
    );
    std::process::exit(2);
}

fn main() -> fvvha_plant::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (config, ticks, method, substeps, copies) = match args.as_slice() {
        [config, ticks] => (config, ticks, "rk4", "8", "1"),
        [config, ticks, method, substeps] => (config, ticks, method.as_str(), substeps.as_str(), "1"),
        [config, ticks, method, substeps, copies] => {
            (config, ticks, method.as_str(), substeps.as_str(), copies.as_str())
        }
        [config, ticks, method, substeps, copies, lanes] if lanes == "sse2" => {
            set_avx(false);
            (config, ticks, method.as_str(), substeps.as_str(), copies.as_str())
        }
        _ => usage(),
    };
    let copies: usize = copies.parse().ok().filter(|&n| n >= 1).unwrap_or_else(|| usage());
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
    let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012))?;
    let build = |seed: u64| -> fvvha_plant::Result<ClosedLoop> {
        let controller = AnyController::with_options(kind, params, &gains, options)?;
        let config = SimConfig { sensors, method, substeps, noise_seed: seed, ..SimConfig::default() };
        ClosedLoop::new(params, controller, schedule.clone(), config)
    };
    let (mut lift, mut on_lanes) = (0.0, 0);
    if copies == 1 {
        let mut sim = build(0)?;
        for _ in 0..ticks {
            lift += sim.tick(0.0)?.state.lift;
        }
    } else {
        let mut loops = Vec::with_capacity(copies);
        for i in 0..copies {
            let mut sim = build(i as u64)?;
            sim.run((5000 * i / copies) as u64, None)?;
            loops.push(sim);
        }
        let (residuals, active, mut reports) = (vec![0.0; copies], vec![true; copies], vec![None; copies]);
        let mut scratch = BatchScratch::default();
        for _ in 0..ticks {
            on_lanes += tick_batch(&mut loops, &residuals, &active, &mut reports, &mut scratch);
            for report in reports.iter_mut() {
                lift += report.take().expect("every loop is active")?.state.lift;
            }
        }
    }
    let samples = ticks * copies as u64;
    println!(
        "{samples} loop-ticks, mean lift {:.6} mm, {on_lanes} of {} loop-substeps on lanes",
        lift / samples.max(1) as f64 * 1e3,
        samples * substeps as u64
    );
    Ok(())
}
