//! How the controllers depend on the proportional valve: case 1 (1200 r/min,
//! 12 mm) on each shipped valve file with the printed gains and with the
//! gains matched to that valve. Prints a Markdown table of the scored cycle
//! (the last of 4; BIF+ILC: the last of 30): maximum and RMS error, seating
//! velocity, and the share of ticks with the command at a spool stop (a sign
//! of chattering).
//!
//! `cargo run --release -p fvvha-plant --example valves`

use fvvha_plant::control::GainSet;
use fvvha_plant::experiments::cases::{Case, PAPER_CONTROLLERS};
use fvvha_plant::physics::params::VALVE_PRESETS;
use fvvha_plant::{AnyController, ClosedLoop, ControllerGains, ControllerKind, LiftSchedule, Params, SimConfig};

/// Cycles run by BIF, noBIF and PID; BIF+ILC runs the case's learning schedule.
const CYCLES: usize = 4;

fn main() {
    println!("| valve | dead time ms | f_n Hz | gains | controller | max error mm | RMS error mm | seating m/s | saturated ticks % |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (valve, _) in VALVE_PRESETS {
        let params = Params::preset(valve).expect("shipped valve file");
        for set in [GainSet::Printed, GainSet::Matched] {
            let gains = ControllerGains::shipped(set, valve).expect("shipped gain file");
            let jobs: Vec<_> = PAPER_CONTROLLERS
                .iter()
                .map(|&kind| (kind, std::thread::spawn(move || run(kind, &case_for(kind), params, gains))))
                .collect();
            for (kind, job) in jobs {
                let row = job.join().expect("case thread");
                let (max, rms, seating, saturated) = row.unwrap_or((f64::NAN, f64::NAN, f64::NAN, f64::NAN));
                println!(
                    "| {valve} | {:.2} | {:.0} | {} | {} | {max:.3} | {rms:.3} | {seating:.3} | {saturated:.1} |",
                    params.valve_dead_time * 1e3,
                    params.valve_natural_frequency,
                    set.name(),
                    kind.name(),
                );
            }
        }
    }
}

fn case_for(kind: ControllerKind) -> Vec<fvvha_plant::CycleSpec> {
    Case::steady("case1", 1200.0, 12.0, CYCLES - 1).schedule_for(kind).0
}

/// (max error mm, RMS error mm, seating m/s, saturated %) of the last cycle.
fn run(
    kind: ControllerKind,
    cycles: &[fvvha_plant::CycleSpec],
    params: Params,
    gains: ControllerGains,
) -> Option<(f64, f64, f64, f64)> {
    let controller = AnyController::new(kind, params, &gains).ok()?;
    let schedule = LiftSchedule::new(cycles.to_vec()).ok()?;
    let mut sim = ClosedLoop::new(params, controller, schedule, SimConfig::default()).ok()?;
    let (mut saturated, mut ticks, mut last) = (0u64, 0u64, None);
    while last.is_none_or(|m: fvvha_plant::CycleMetrics| m.cycle + 1 < cycles.len() as u64) {
        let report = sim.tick(0.0).ok()?;
        // Saturation is counted over the scored (last) cycle only.
        if sim.schedule().cycle_at(report.time).index + 1 == cycles.len() as u64 {
            ticks += 1;
            saturated += u64::from(report.command.abs() >= params.spool_limit);
        }
        if let Some(m) = report.completed_cycle {
            last = Some(m);
        }
    }
    last.map(|m| {
        (m.max_abs_error * 1e3, m.rms_error * 1e3, m.seating_velocity, 100.0 * saturated as f64 / ticks.max(1) as f64)
    })
}
