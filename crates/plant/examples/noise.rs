//! Sensor noise against tracking: case 1 at 12 mm and case 2 with every
//! controller (BIF+ILC with each learning law) and estimator, at pressure noise 0, 1, 5 and 20 kPa (P_B, P_C,
//! P_D) and lift noise 0, 5 and 20 um, the other channels ideal; the worst
//! of the scored cycles over the noise seeds. The table of docs/controllers.md.
//!
//! `noise [--gains printed|matched|noise-matched|FILE] [--seeds N] [--seat-logic on|off] [--json]`:
//! the default valve, gains `noise-matched`, 3 seeds, seat logic on.

use fvvha_plant::control::{ControllerOptions, EstimatorConfig, EstimatorKind, IlcLaw, IlcLawKind};
use fvvha_plant::experiments::cases::{controller_label, Case, PAPER_CONTROLLERS};
use fvvha_plant::physics::sensors::SensorConfig;
use fvvha_plant::{ControllerGains, ControllerKind, CycleMetrics, Params};

/// The paper's controllers (BIF+ILC with the P-type law), then BIF+ILC with
/// the norm-optimal law, each with its row label.
fn controllers() -> Vec<(ControllerKind, IlcLawKind, &'static str)> {
    let laws = PAPER_CONTROLLERS.map(|kind| (kind, IlcLawKind::PType)).into_iter();
    let laws = laws.chain([(ControllerKind::BifIlc, IlcLawKind::NormOptimal)]);
    laws.map(|(kind, law)| (kind, law, controller_label(kind, law))).collect()
}

const PRESSURE_NOISE_KPA: [f64; 4] = [0.0, 1.0, 5.0, 20.0];
const LIFT_NOISE_UM: [f64; 3] = [0.0, 5.0, 20.0];

fn usage() -> ! {
    eprintln!("usage: noise [--gains printed|matched|noise-matched|FILE] [--seeds N] [--seat-logic on|off] [--json]");
    std::process::exit(2);
}

fn fail(e: impl std::fmt::Display) -> ! {
    eprintln!("{e}");
    std::process::exit(1);
}

#[derive(serde::Serialize)]
struct Row {
    case: &'static str,
    controller: &'static str,
    estimator: &'static str,
    pressure_noise_kpa: f64,
    lift_noise_um: f64,
    /// Worst over the scored cycles of every seed.
    max_abs_error_mm: f64,
    seating_velocity_m_s: f64,
    late_closing_ms: f64,
    bounce_mm: f64,
    /// Whether the valve opened past half lift and landed in every scored cycle.
    opened_and_landed: bool,
}

fn main() {
    let (mut json, mut gains_spec, mut seeds, mut seat_logic) = (false, "noise-matched".to_string(), 3u64, true);
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--json" => json = true,
            "--gains" => gains_spec = args.next().unwrap_or_else(|| usage()),
            "--seeds" => seeds = args.next().and_then(|s| s.parse().ok()).filter(|&n| n > 0).unwrap_or_else(|| usage()),
            "--seat-logic" => {
                seat_logic = match args.next().as_deref() {
                    Some("on") => true,
                    Some("off") => false,
                    _ => usage(),
                }
            }
            _ => usage(),
        }
    }
    let params = Params::default();
    let gains = ControllerGains::resolve(&gains_spec, &params).unwrap_or_else(|e| fail(e));
    let cases: Vec<Case> = Case::paper_cases()
        .into_iter()
        .filter(|c| c.name == "case2" || (c.name == "case1" && c.cycles[0].max_lift_m == 0.012))
        .collect();
    let mut jobs = Vec::new();
    for case in &cases {
        for controller in controllers() {
            for estimator in EstimatorKind::ALL {
                for pressure in PRESSURE_NOISE_KPA {
                    for lift in LIFT_NOISE_UM {
                        jobs.push((case, controller, estimator, pressure, lift));
                    }
                }
            }
        }
    }
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut rows = Vec::new();
    for chunk in jobs.chunks(threads) {
        let results: Vec<_> = std::thread::scope(|scope| {
            let handles: Vec<_> = chunk
                .iter()
                .map(|&(case, (kind, law, _), estimator, pressure, lift)| {
                    let (params, gains) = (&params, &gains);
                    scope.spawn(move || {
                        let options = ControllerOptions {
                            estimator: EstimatorConfig::of(estimator),
                            seat_logic,
                            ilc_law: IlcLaw::of(law),
                        };
                        let sensors = SensorConfig::ideal().with_noise(pressure * 1e3, lift * 1e-6);
                        case.run_seeds(kind, params, gains, options, sensors, seeds)
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().expect("noise thread")).collect()
        });
        for (&(case, (_, _, label), estimator, pressure, lift), result) in chunk.iter().zip(results) {
            let cycles = result.unwrap_or_else(|e| fail(format!("{} with {label}: {e}", case.name)));
            let worst = |f: fn(&CycleMetrics) -> f64| cycles.iter().map(f).fold(0.0, f64::max);
            rows.push(Row {
                case: case.name,
                controller: label,
                estimator: estimator.name(),
                pressure_noise_kpa: pressure,
                lift_noise_um: lift,
                max_abs_error_mm: worst(|c| c.max_abs_error) * 1e3,
                seating_velocity_m_s: worst(|c| c.seating_velocity),
                late_closing_ms: worst(|c| c.late_closing_ms.unwrap_or(f64::INFINITY)),
                bounce_mm: worst(|c| c.bounce_mm),
                opened_and_landed: cycles.iter().all(|c| c.opening_delay_deg.is_some() && c.landed),
            });
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows).expect("rows serialize"));
        return;
    }
    // One table per case: a row per controller and estimator, a column per
    // (pressure, lift) noise level, the worst max error, late closing and bounce;
    // "x" marks a level at which some scored cycle never opened past half
    // lift or never landed.
    for case in &cases {
        let label = if case.name == "case1" { "case 1, 12 mm, 1200 r/min" } else { "case 2, 12 mm, 120 r/min" };
        println!("{label}: max abs error mm (late closing ms, bounce mm), worst of {seeds} seeds; columns: P noise kPa / lift noise um\n");
        let levels: Vec<String> = PRESSURE_NOISE_KPA
            .iter()
            .flat_map(|p| LIFT_NOISE_UM.iter().map(move |l| format!("{p:.0}/{l:.0}")))
            .collect();
        println!("| controller | estimator | {} |", levels.join(" | "));
        println!("|---|---|{}", "---|".repeat(levels.len()));
        for (_, _, label) in controllers() {
            for estimator in EstimatorKind::ALL {
                let cells: Vec<String> = rows
                    .iter()
                    .filter(|r| r.case == case.name && r.controller == label && r.estimator == estimator.name())
                    .map(|r| {
                        let mark = if r.opened_and_landed { "" } else { " x" };
                        format!("{:.2} ({:.0}, {:.2}){mark}", r.max_abs_error_mm, r.late_closing_ms, r.bounce_mm)
                    })
                    .collect();
                println!("| {label} | {} | {} |", estimator.name(), cells.join(" | "));
            }
        }
        println!();
    }
}
