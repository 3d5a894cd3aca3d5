//! Runs the paper's cases (section 5) with BIF, noBIF, PID and BIF+ILC on the
//! nominal plant and prints the table, or with `--json` one JSON array.
//!
//! `paper_cases [--params FILE] [--gains printed|matched|noise-matched|FILE]
//! [--sensors ideal|default|FILE] [--estimator measured|lowpass|model]
//! [--seat-logic on|off] [--seeds N] [--json]`: the default valve with its
//! matched gains, ideal sensors, the readings as they are and no seat logic
//! (the `-v1` controllers) unless told otherwise. With noisy sensors, each
//! row pools the scored cycles of noise seeds 0..N (worst max error, worst
//! landing). `make run` prints the `-v2` table.

use fvvha_plant::control::{ControllerOptions, EstimatorConfig, EstimatorKind};
use fvvha_plant::experiments::cases::{run_jobs, Case, CaseJob, CaseRow, PAPER_CONTROLLERS};
use fvvha_plant::physics::sensors::SensorConfig;
use fvvha_plant::{ControllerGains, Params};

fn usage() -> ! {
    eprintln!(
        "usage: paper_cases [--params FILE] [--gains printed|matched|noise-matched|FILE] [--sensors ideal|default|FILE] \
         [--estimator measured|lowpass|model] [--seat-logic on|off] [--seeds N] [--json]"
    );
    std::process::exit(2);
}

fn fail(e: impl std::fmt::Display) -> ! {
    eprintln!("{e}");
    std::process::exit(1);
}

fn main() {
    let (mut json, mut params_path, mut gains_spec) = (false, None, "matched".to_string());
    let (mut sensors_spec, mut estimator, mut seat_logic, mut seeds) =
        ("ideal".to_string(), EstimatorKind::Measured, false, 1u64);
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--json" => json = true,
            "--params" => params_path = Some(args.next().unwrap_or_else(|| usage())),
            "--gains" => gains_spec = args.next().unwrap_or_else(|| usage()),
            "--sensors" => sensors_spec = args.next().unwrap_or_else(|| usage()),
            "--estimator" => estimator = args.next().unwrap_or_else(|| usage()).parse().unwrap_or_else(|e| fail(e)),
            "--seat-logic" => {
                seat_logic = match args.next().as_deref() {
                    Some("on") => true,
                    Some("off") => false,
                    _ => usage(),
                }
            }
            "--seeds" => seeds = args.next().and_then(|s| s.parse().ok()).filter(|&n| n > 0).unwrap_or_else(|| usage()),
            _ => usage(),
        }
    }
    let params = params_path.map_or(Ok(Params::default()), Params::load).unwrap_or_else(|e| fail(e));
    let gains = ControllerGains::resolve(&gains_spec, &params).unwrap_or_else(|e| fail(e));
    let sensors = SensorConfig::resolve(&sensors_spec).unwrap_or_else(|e| fail(e));
    let options =
        ControllerOptions { estimator: EstimatorConfig::of(estimator), seat_logic, ..ControllerOptions::default() };
    let cases = Case::paper_cases();
    let jobs: Vec<CaseJob> = cases
        .iter()
        .flat_map(|case| PAPER_CONTROLLERS.map(move |kind| CaseJob { case, kind, options, sensors }))
        .collect();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut rows = Vec::new();
    for (job, result) in jobs.iter().zip(run_jobs(&jobs, &params, &gains, seeds, threads)) {
        match result {
            Ok(cycles) => rows.push(CaseRow::from_cycles(job.case.name, job.kind.name(), &cycles)),
            Err(e) => fail(format!("{} with {}: {e}", job.case.name, job.kind.name())),
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows).expect("rows serialize"));
        return;
    }
    print!("{}", CaseRow::table(&rows));
}
