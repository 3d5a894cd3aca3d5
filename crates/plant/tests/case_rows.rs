//! The `paper_cases --json` rows have exactly the documented keys.

use fvvha_plant::experiments::cases::{Case, CaseRow};
use fvvha_plant::{ControllerGains, ControllerKind, Params, SimConfig};

#[test]
fn json_rows_have_exactly_the_documented_keys() {
    let case = Case::steady("case1", 1200.0, 12.0, 1);
    let cycles = case
        .run(
            ControllerKind::Bif,
            &Params::default(),
            &ControllerGains::matched(),
            Default::default(),
            SimConfig::default(),
        )
        .unwrap();
    let row = CaseRow::from_cycles(case.name, ControllerKind::Bif.name(), &cycles);
    let value = serde_json::to_value(&row).unwrap();
    let mut keys: Vec<&str> = value.as_object().unwrap().keys().map(String::as_str).collect();
    keys.sort_unstable();
    let mut expected = vec![
        "case",
        "rpm",
        "lift_mm",
        "controller",
        "max_abs_error_mm",
        "rms_error_mm",
        "overshoot_mm",
        "seating_velocity_m_s",
        "delay_deg",
        "late_closing_ms",
        "bounce_mm",
    ];
    expected.sort_unstable();
    assert_eq!(keys, expected);
    assert_eq!(value["case"], "case1");
    assert_eq!(value["controller"], "bif");
    assert_eq!(value["rpm"], 1200.0);
    assert_eq!(value["lift_mm"], 12.0);
    assert!(value["delay_deg"].is_number());
    assert!(value["late_closing_ms"].as_f64().is_some_and(|ms| ms > 0.0), "BIF closes late on ideal sensors too");
}
