//! Runs the paper's cases (section 5) with BIF, noBIF, PID and BIF+ILC (the
//! P-type law, then the norm-optimal law: `bif+ilc (norm-optimal)`) on the
//! nominal plant and prints the table, or with `--json` one JSON array.
//!
//! `paper_cases [--params FILE] [--gains printed|matched|noise-matched|FILE]
//! [--sensors ideal|default|FILE] [--estimator measured|lowpass|model]
//! [--seat-logic on|off] [--seeds N] [--oracle FILE] [--json]`: the default valve with its
//! matched gains, ideal sensors, the readings as they are and no seat logic
//! (the `-v1` controllers) unless told otherwise. With noisy sensors, each
//! row pools the scored cycles of noise seeds 0..N (worst max error, worst
//! landing). `--oracle` adds, after each steady case's rows, the oracle's
//! scores from a reference-score file (`envs/fvvha_gym/reference_scores.json`:
//! the best fixed residual profile on `-v2`'s controller, scored on the
//! id's sensors, or on ideal ones with `--sensors ideal`; no overshoot or
//! delay). `make run` prints the `-v2` table.

use fvvha_plant::control::{ControllerKind, ControllerOptions, EstimatorConfig, EstimatorKind, IlcLaw, IlcLawKind};
use fvvha_plant::experiments::cases::{controller_label, run_jobs, Case, CaseJob, CaseRow, PAPER_CONTROLLERS};
use fvvha_plant::physics::sensors::SensorConfig;
use fvvha_plant::{ControllerGains, Params};

fn usage() -> ! {
    eprintln!(
        "usage: paper_cases [--params FILE] [--gains printed|matched|noise-matched|FILE] [--sensors ideal|default|FILE] \
         [--estimator measured|lowpass|model] [--seat-logic on|off] [--seeds N] [--oracle FILE] [--json]"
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
    let mut oracle_path = None;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--json" => json = true,
            "--params" => params_path = Some(args.next().unwrap_or_else(|| usage())),
            "--oracle" => oracle_path = Some(args.next().unwrap_or_else(|| usage())),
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
    let norm_optimal = ControllerOptions { ilc_law: IlcLaw::of(IlcLawKind::NormOptimal), ..options };
    let jobs: Vec<CaseJob> = cases
        .iter()
        .flat_map(|case| {
            let paper = PAPER_CONTROLLERS.map(move |kind| CaseJob { case, kind, options, sensors });
            let learned = CaseJob { case, kind: ControllerKind::BifIlc, options: norm_optimal, sensors };
            paper.into_iter().chain([learned])
        })
        .collect();
    let oracle = oracle_path.map(|path| {
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| fail(format!("{path}: {e}")));
        serde_json::from_str::<serde_json::Value>(&text).unwrap_or_else(|e| fail(format!("{path}: {e}")))
    });
    let oracle_sensors = if sensors_spec == "ideal" { "ideal_sensors" } else { "id_sensors" };
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut rows = Vec::new();
    for (job, result) in jobs.iter().zip(run_jobs(&jobs, &params, &gains, seeds, threads)) {
        match result {
            Ok(cycles) => rows.push(CaseRow::from_cycles(job.case.name, label(job), &cycles)),
            Err(e) => fail(format!("{} with {}: {e}", job.case.name, label(job))),
        }
        let last_of_case = job.options.ilc_law.kind == IlcLawKind::NormOptimal;
        if let (true, Some(scores), Some(row)) = (last_of_case, &oracle, rows.last()) {
            if let Some(oracle_row) = oracle_row(scores, oracle_sensors, job.case, row) {
                rows.push(oracle_row);
            }
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows).expect("rows serialize"));
        return;
    }
    print!("{}", CaseRow::table(&rows));
}

fn label(job: &CaseJob) -> &'static str {
    controller_label(job.kind, job.options.ilc_law.kind)
}

/// The oracle's row for a steady paper case (`case1` at its lift, `case2`)
/// from the reference scores, if they have one.
fn oracle_row(scores: &serde_json::Value, sensors: &str, case: &Case, like: &CaseRow) -> Option<CaseRow> {
    let scenario = match case.name {
        "case1" => format!("case1-{:.0}mm", like.lift_mm),
        "case2" => "case2".to_string(),
        _ => return None,
    };
    let oracle = &scores["scenarios"][scenario.as_str()][sensors]["oracle"];
    let number = |key: &str| oracle[key].as_f64();
    Some(CaseRow {
        controller: "oracle".to_string(),
        max_abs_error_mm: number("max_error_mm")?,
        rms_error_mm: number("rms_mm")?,
        overshoot_mm: f64::NAN,
        seating_velocity_m_s: number("landing_speed")?,
        delay_deg: None,
        late_closing_ms: number("late_closing_ms"),
        bounce_mm: number("bounce_mm")?,
        ..like.clone()
    })
}
