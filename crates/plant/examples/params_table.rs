//! Prints the parameter table (name, symbol, unit, default, source) in
//! Markdown, from the same declaration that defines `Params`. The table of
//! docs/parameters.md is this output; a test keeps the two equal.

fn main() {
    print!("{}", fvvha_plant::physics::params::markdown_table());
}
