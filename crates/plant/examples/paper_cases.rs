//! Runs the paper's cases (section 5) with BIF, noBIF and PID on the nominal
//! plant and prints the table; `-- --json` prints one JSON array instead.

use fvvha_plant::cases::{Case, CaseRow, PAPER_CONTROLLERS};
use fvvha_plant::{Params, SimConfig};

fn main() {
    let json = match std::env::args().nth(1).as_deref() {
        None => false,
        Some("--json") => true,
        Some(other) => {
            eprintln!("unknown argument `{other}`; usage: paper_cases [--json]");
            std::process::exit(2);
        }
    };
    let params = Params::default();
    let mut rows = Vec::new();
    for case in Case::paper_cases() {
        for kind in PAPER_CONTROLLERS {
            match case.run(kind, &params, SimConfig::default()) {
                Ok(cycles) => rows.push(CaseRow::from_cycles(case.name, kind, &cycles)),
                Err(e) => {
                    eprintln!("{} with {}: {e}", case.name, kind.name());
                    std::process::exit(1);
                }
            }
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows).expect("rows serialize"));
        return;
    }
    println!(
        "| case | rpm | lift mm | controller | max abs error mm | RMS error mm | overshoot mm | seating velocity m/s | delay deg CA |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let delay = r.delay_deg.map_or("-".to_string(), |d| format!("{d:.2}"));
        println!(
            "| {} | {:.0} | {:.0} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {} |",
            r.case,
            r.rpm,
            r.lift_mm,
            r.controller,
            r.max_abs_error_mm,
            r.rms_error_mm,
            r.overshoot_mm,
            r.seating_velocity_m_s,
            delay
        );
    }
}
