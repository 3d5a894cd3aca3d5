//! Runs the paper's cases (section 5) with an exported policy
//! (`python -m agents.export`) on top of its baseline, on the policy's nominal
//! plant, and prints the rows of `paper_cases` (controller: the policy's
//! name), or with `--json` one JSON array. No Python is involved.
//!
//! `run_policy FILE [--json]`

use fvvha_plant::experiments::cases::{Case, CaseRow};
use fvvha_plant::{Learned, Policy};

fn usage() -> ! {
    eprintln!("usage: run_policy FILE [--json]");
    std::process::exit(2);
}

fn fail(e: impl std::fmt::Display) -> ! {
    eprintln!("{e}");
    std::process::exit(1);
}

fn main() {
    let (mut json, mut path) = (false, None);
    for arg in std::env::args().skip(1) {
        match arg.as_str() {
            "--json" => json = true,
            _ if path.is_none() && !arg.starts_with("--") => path = Some(arg),
            _ => usage(),
        }
    }
    let policy = Policy::load(path.unwrap_or_else(|| usage())).unwrap_or_else(|e| fail(e));
    let cases = Case::paper_cases();
    // One thread per case: each runs its own copy of the policy.
    let results: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .iter()
            .map(|case| {
                let policy = policy.clone();
                scope.spawn(move || Learned::run_case(policy, case))
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("case thread")).collect()
    });
    let rows: Vec<CaseRow> = cases
        .iter()
        .zip(results)
        .map(|(case, result)| match result {
            Ok(cycles) => CaseRow::from_cycles(case.name, policy.name(), &cycles),
            Err(e) => fail(format!("{} with {}: {e}", case.name, policy.name())),
        })
        .collect();
    if json {
        println!("{}", serde_json::to_string_pretty(&rows).expect("rows serialize"));
    } else {
        print!("{}", CaseRow::table(&rows));
    }
}
