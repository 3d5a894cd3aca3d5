//! The cycle schedules of the paper's experiments (section 5), by name, so
//! that the paper cases and the RL task's transient scenarios share them:
//! case 1 (1200 r/min; 12, 10, 8, 5 mm), case 2 (120 r/min, 12 mm), case 3
//! (1200 r/min, maximum lift changing between cycles) and case 4 (engine
//! speed changing between 1200 and 120 r/min).

use super::CycleSpec;

/// Cycles run before measuring, so the delay compensation has one cycle to measure.
pub const SETTLING_CYCLES: usize = 1;

/// Cycles per block of the transient cases.
pub const TRANSIENT_BLOCK_CYCLES: usize = 3;

/// Case 3's (rpm, lift mm) blocks.
pub const TRANSIENT_LIFT_BLOCKS: [(f64, f64); 5] =
    [(1200.0, 12.0), (1200.0, 8.0), (1200.0, 10.0), (1200.0, 5.0), (1200.0, 12.0)];

/// Case 4's (rpm, lift mm) blocks.
pub const TRANSIENT_SPEED_BLOCKS: [(f64, f64); 3] = [(1200.0, 12.0), (120.0, 12.0), (1200.0, 12.0)];

fn spec(&(rpm, lift_mm): &(f64, f64)) -> CycleSpec {
    CycleSpec::paper(rpm, lift_mm * 1e-3)
}

/// Steady operation: [`SETTLING_CYCLES`] and `measured` cycles at (rpm, lift mm).
pub fn steady(rpm: f64, lift_mm: f64, measured: usize) -> Vec<CycleSpec> {
    vec![spec(&(rpm, lift_mm)); SETTLING_CYCLES + measured]
}

/// Blocks of `per_block` cycles at each (rpm, lift mm), after settling on the first.
pub fn transient(blocks: &[(f64, f64)], per_block: usize) -> Vec<CycleSpec> {
    let settle = blocks.first().map(spec).into_iter().cycle().take(SETTLING_CYCLES);
    settle.chain(blocks.iter().flat_map(|b| std::iter::repeat_n(spec(b), per_block))).collect()
}

/// Case 3: the maximum lift changing between cycles at 1200 r/min.
pub fn transient_lift() -> Vec<CycleSpec> {
    transient(&TRANSIENT_LIFT_BLOCKS, TRANSIENT_BLOCK_CYCLES)
}

/// Case 4: the engine speed changing between 1200 and 120 r/min.
pub fn transient_speed() -> Vec<CycleSpec> {
    transient(&TRANSIENT_SPEED_BLOCKS, TRANSIENT_BLOCK_CYCLES)
}
