//! Finds valve-matched gains for every controller with the procedure of
//! `fvvha_plant::experiments::tuning` and writes them as a gain file:
//!
//! `cargo run --release -p fvvha-plant --example tune_gains -- --params crates/plant/params/default-valve.toml --out crates/plant/gains/default-valve.toml`
//!
//! `--setup noisy` tunes under the `-v2` sensors, estimator and seat logic
//! (the `noise-matched` files in `gains/noise-matched/`); the default `ideal`
//! gives the `matched` files. `--integrator ros2 --substeps 2` tunes on
//! another integrator of the plant (default: RK4 x8, the shipped files').
use fvvha_plant::experiments::tuning::{self, TuningResult, TuningSetup};
use fvvha_plant::{ControllerKind, Params};

fn usage() -> ! {
    eprintln!(
        "usage: tune_gains --params FILE --out FILE [--setup ideal|noisy] [--integrator rk4|ros2|... --substeps N]"
    );
    std::process::exit(2);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (mut params_path, mut out_path, mut setup_name) = (None, None, None);
    let (mut integrator, mut substeps) = (None, None);
    let mut it = args.iter();
    while let Some(flag) = it.next() {
        let slot = match flag.as_str() {
            "--params" => &mut params_path,
            "--out" => &mut out_path,
            "--setup" => &mut setup_name,
            "--integrator" => &mut integrator,
            "--substeps" => &mut substeps,
            _ => usage(),
        };
        *slot = Some(it.next().unwrap_or_else(|| usage()).clone());
    }
    let (Some(params_path), Some(out_path)) = (params_path, out_path) else { usage() };
    let setup_name = setup_name.unwrap_or_else(|| "ideal".to_string());
    let mut setup = match setup_name.as_str() {
        "ideal" => TuningSetup::ideal(),
        "noisy" => TuningSetup::noisy(),
        _ => usage(),
    };
    let mut setup_flag = if setup_name == "ideal" { String::new() } else { format!(" --setup {setup_name}") };
    if let Some(name) = integrator {
        setup.method = serde_json::from_str(&format!("{name:?}")).unwrap_or_else(|_| usage());
        setup_flag += &format!(" --integrator {name}");
    }
    if let Some(n) = substeps {
        setup.substeps = n.parse().unwrap_or_else(|_| usage());
        setup_flag += &format!(" --substeps {n}");
    }
    let params = Params::load(&params_path).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1);
    });
    let mut lines = vec![
        format!("Valve-matched gains for {params_path}, written by"),
        format!("cargo run --release -p fvvha-plant --example tune_gains -- --params {params_path} --out {out_path}{setup_flag}"),
        "(procedure: fvvha_plant::experiments::tuning). Objective [mm] per controller:".to_string(),
    ];
    let gains = tuning::tune_all(params, setup, |kind: ControllerKind, r: &TuningResult| {
        let line = format!(
            "{:8} {:.4} mm from the rate-rule start's {:.4} mm in {} evaluations",
            kind.name(),
            r.cost_mm,
            r.start_cost_mm,
            r.evaluations
        );
        eprintln!("{line}");
        lines.push(line);
    })
    .unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1);
    });
    std::fs::write(&out_path, gains.to_toml(&lines.join("\n"))).unwrap_or_else(|e| {
        eprintln!("{out_path}: {e}");
        std::process::exit(1);
    });
}
