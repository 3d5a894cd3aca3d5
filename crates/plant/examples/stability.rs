//! Small-signal stability of one control tick at three points of a case-1
//! cycle (1200 r/min, 12 mm): the spectral radius of the tick's Jacobian for
//! the printed gains (BIF: Table 3, noBIF: Table 4) and the valve-matched
//! gains (`gains/<valve>.toml`) on each shipped valve file. Below 1, small
//! deviations decay tick by tick at that point.
//!
//! The Jacobian is that of the small-signal loop, with the spool stops
//! removed; the operating points come from the trajectory of BIF with the
//! matched gains on each valve, and the gains under test are put into the
//! snapshot's controller (module doc of `fvvha_plant::experiments::analysis`). A second
//! table lists where the real loop, with its stops, was clamped.
//!
//! The `-v2` part does the same for BIF and noBIF reading through the model
//! estimator, with the seat logic (`ControllerOptions::v2`), the estimator's
//! states in the Jacobian, and the sensors ideal (their noise is an input,
//! not a state). Gains: the `noise-matched` set of each valve. The operating
//! points come from BIF's trajectory with those gains and options.
//!
//! `cargo run --release -p fvvha-plant --example stability [-- --json]`

use fvvha_plant::control::ControllerOptions;
use fvvha_plant::experiments::analysis::{
    case_loop, case_loop_with, linearize_tick, operating_points, with_gains, CyclePoint, CASE_CYCLE,
};
use fvvha_plant::physics::params::VALVE_PRESETS;
use fvvha_plant::{ClosedLoop, ControllerGains, ControllerKind, GainSet, Params, Result};
use serde_json::{json, Value};

const CONTROLLERS: [ControllerKind; 2] = [ControllerKind::Bif, ControllerKind::NoBif];

/// The gain set of the `-v2` part.
const V2_GAINS: GainSet = GainSet::NoiseMatched;

type Points = [(CyclePoint, ClosedLoop); 3];

/// The operating points on `trajectory` and its max tracking error on the
/// cycle they lie in \[mm\].
fn tracked(trajectory: &ClosedLoop) -> Result<(Points, f64)> {
    let cycles = trajectory.clone().run_cycles(CASE_CYCLE + 1, None)?;
    Ok((operating_points(trajectory)?, cycles[CASE_CYCLE as usize].max_abs_error * 1e3))
}

/// The row of `kind` with `gains` (named `set`) at the `points` of `valve`.
fn row(set: &str, kind: ControllerKind, valve: &str, points: &Points, gains: &ControllerGains) -> Result<Value> {
    let mut cells = Vec::new();
    for (point, snapshot) in points {
        let lin = linearize_tick(&with_gains(snapshot, kind, gains)?)?;
        let dominant = lin.eigenvalues()[0];
        cells.push(json!({
            "point": point.name(),
            "spectral_radius": lin.spectral_radius(),
            "dominant_eigenvalue": [dominant.re, dominant.im],
            "saturated": lin.saturated,
        }));
    }
    Ok(json!({ "gains": set, "controller": kind.name(), "valve": valve, "points": cells }))
}

fn points(row: &Value) -> Vec<Value> {
    row["points"].as_array().expect("points").clone()
}

fn text(v: &Value) -> String {
    v.as_str().expect("name").to_string()
}

fn radii(row: &Value) -> String {
    let cells: Vec<String> =
        points(row).iter().map(|c| format!("{:.6}", c["spectral_radius"].as_f64().expect("radius"))).collect();
    cells.join(" | ")
}

fn clamped(row: &Value) -> String {
    let clamped: Vec<String> =
        points(row).iter().filter(|c| c["saturated"].as_bool().expect("flag")).map(|c| text(&c["point"])).collect();
    if clamped.is_empty() {
        "-".to_string()
    } else {
        clamped.join(", ")
    }
}

fn main() -> Result<()> {
    let as_json = std::env::args().any(|a| a == "--json");
    // The operating points of each valve: its matched BIF trajectory.
    let mut snapshots = Vec::new();
    let mut tracking = Vec::new();
    for (valve, _) in VALVE_PRESETS {
        let params = Params::preset(valve)?;
        let trajectory = case_loop(params, ControllerKind::Bif, &ControllerGains::shipped(GainSet::Matched, valve)?)?;
        let (points, error_mm) = tracked(&trajectory)?;
        tracking.push(json!({ "valve": valve, "max_abs_error_mm": error_mm }));
        snapshots.push((valve, points));
    }
    let mut rows = Vec::new();
    for set in [GainSet::Printed, GainSet::Matched] {
        for kind in CONTROLLERS {
            for (valve, points) in &snapshots {
                rows.push(row(set.name(), kind, valve, points, &ControllerGains::shipped(set, valve)?)?);
            }
        }
    }

    // -v2: each valve's gains, and its points on BIF's -v2 trajectory with them.
    let mut v2_snapshots = Vec::new();
    let mut v2_tracking = Vec::new();
    for (valve, _) in VALVE_PRESETS {
        let params = Params::preset(valve)?;
        let (gains, set) = (ControllerGains::shipped(V2_GAINS, valve)?, V2_GAINS.name());
        let trajectory = case_loop_with(params, ControllerKind::Bif, &gains, ControllerOptions::v2())?;
        let (points, error_mm) = tracked(&trajectory)?;
        v2_tracking.push(json!({ "valve": valve, "gains": set, "max_abs_error_mm": error_mm }));
        v2_snapshots.push((valve, set, gains, points));
    }
    let mut v2_rows = Vec::new();
    for kind in CONTROLLERS {
        for (valve, set, gains, points) in &v2_snapshots {
            v2_rows.push(row(set, kind, valve, points, gains)?);
        }
    }

    if as_json {
        let v2 = json!({ "rows": v2_rows, "trajectory": v2_tracking });
        let out = json!({ "rows": rows, "trajectory": tracking, "v2": v2 });
        println!("{}", serde_json::to_string_pretty(&out).expect("rows serialize"));
        return Ok(());
    }
    println!("| gains | controller | valve | opening | top | closing |");
    println!("|---|---|---|---|---|---|");
    for row in &rows {
        println!(
            "| {} | {} | {} | {} |",
            text(&row["gains"]),
            text(&row["controller"]),
            text(&row["valve"]),
            radii(row)
        );
    }
    println!();
    println!("Points where the real loop (spool stops at +-10) was clamped:");
    println!();
    println!("| gains | controller | valve | clamped at |");
    println!("|---|---|---|---|");
    for row in &rows {
        println!(
            "| {} | {} | {} | {} |",
            text(&row["gains"]),
            text(&row["controller"]),
            text(&row["valve"]),
            clamped(row)
        );
    }
    println!();
    println!("| valve | matched BIF trajectory, max error mm (cycle {}) |", CASE_CYCLE + 1);
    println!("|---|---|");
    for t in &tracking {
        println!("| {} | {:.3} |", text(&t["valve"]), t["max_abs_error_mm"].as_f64().expect("mm"));
    }

    println!();
    println!("-v2: the model estimator and the seat logic (gains {}):", V2_GAINS.name());
    println!();
    println!("| gains | controller | valve | opening | top | closing | clamped at |");
    println!("|---|---|---|---|---|---|---|");
    for row in &v2_rows {
        println!(
            "| {} | {} | {} | {} | {} |",
            text(&row["gains"]),
            text(&row["controller"]),
            text(&row["valve"]),
            radii(row),
            clamped(row)
        );
    }
    println!();
    println!("| valve | gains | -v2 BIF trajectory, max error mm (cycle {}) |", CASE_CYCLE + 1);
    println!("|---|---|---|");
    for t in &v2_tracking {
        println!(
            "| {} | {} | {:.3} |",
            text(&t["valve"]),
            text(&t["gains"]),
            t["max_abs_error_mm"].as_f64().expect("mm")
        );
    }
    Ok(())
}
