//! The parameter table of docs/parameters.md is the one the code generates.

#[test]
fn the_parameter_page_lists_every_parameter() {
    let page = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/parameters.md")).unwrap();
    let table = fvvha_plant::physics::params::markdown_table();
    assert!(
        page.contains(&table),
        "docs/parameters.md's table is stale: paste the output of `cargo run -q -p fvvha-plant --example params_table`"
    );
}
