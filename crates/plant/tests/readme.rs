//! The README's parameter table is the one the code generates.

#[test]
fn readme_lists_every_parameter() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md")).unwrap();
    let table = fvvha_plant::params::markdown_table();
    assert!(readme.contains(&table), "README parameter table is stale: run `make tables` and paste `params_table`");
}
