//! The agent's observation: sensor readings, reference and its preview,
//! engine phase and the baseline command, scaled to about +-1 and clipped.

use super::config::GAIN_FACTORS;
use crate::closed_loop::sim::ClosedLoop;
use crate::physics::sensors::Readings;

/// Observation scales: every entry is divided by its scale and clipped to
/// +-[`OBS_BOUND`].
pub(super) const MM: f64 = 1e-3;
const LIFT_SCALE: f64 = 10.0 * MM;
const VELOCITY_SCALE: f64 = 2.0;
const PRESSURE_SCALE: f64 = 10e6;
const COMMAND_SCALE: f64 = 10.0;
const RPM_SCALE: f64 = 1200.0;
/// Reference preview horizons \[s\].
const PREVIEW: [f64; 3] = [0.2e-3, 0.5e-3, 1.0e-3];
/// Every observation entry lies in [-OBS_BOUND, OBS_BOUND].
pub const OBS_BOUND: f32 = 10.0;

/// Names of the observation entries without gain factors, in order.
pub const OBSERVATION_NAMES: [&str; 16] = [
    "lift_error",
    "lift",
    "reference",
    "reference_0.2ms",
    "reference_0.5ms",
    "reference_1ms",
    "reference_velocity",
    "p_b",
    "p_c",
    "p_d",
    "spool",
    "baseline_command",
    "crank_sin",
    "crank_cos",
    "engine_speed",
    "target_lift",
];
/// Names of the gain-factor entries appended in gain modes.
pub const GAIN_FACTOR_NAMES: [&str; GAIN_FACTORS] = ["gain_k1", "gain_k2", "gain_kvs", "gain_kvc"];

/// Writes into `out` the observation at the instant of the last readings
/// (the start of the last tick; the baseline command was computed from
/// those readings), with the held gain actions appended if `gains` is given.
pub(super) fn write(
    out: &mut [f32],
    sim: &ClosedLoop,
    readings: &Readings,
    baseline_command: f64,
    gains: Option<&[f64; GAIN_FACTORS]>,
) {
    let dt = sim.params().control_period();
    let t = if sim.ticks() == 0 { 0.0 } else { sim.time() - dt };
    let schedule = sim.schedule();
    let now = schedule.sample(t);
    let cycle = schedule.cycle_at(t);
    let phase = cycle.crank_angle(t).to_radians() / 2.0; // 720 deg CA -> one turn
    let r = *readings;
    let [p0, p1, p2] = PREVIEW.map(|h| schedule.sample(t + h).lift / LIFT_SCALE);
    let values = [
        (r.lift - now.lift) / MM,
        r.lift / LIFT_SCALE,
        now.lift / LIFT_SCALE,
        p0,
        p1,
        p2,
        now.velocity / VELOCITY_SCALE,
        r.p_b / PRESSURE_SCALE,
        r.p_c / PRESSURE_SCALE,
        r.p_d / PRESSURE_SCALE,
        r.spool / COMMAND_SCALE,
        baseline_command / COMMAND_SCALE,
        phase.sin(),
        phase.cos(),
        cycle.spec.rpm / RPM_SCALE,
        cycle.spec.max_lift_m / LIFT_SCALE,
    ];
    let extra: &[f64] = gains.map_or(&[], |g| &g[..]);
    for (o, v) in out.iter_mut().zip(values.iter().chain(extra)) {
        // A non-finite reading cannot reach the agent: it maps to the bound.
        let v = if v.is_nan() { f64::from(OBS_BOUND) } else { *v };
        *o = (v as f32).clamp(-OBS_BOUND, OBS_BOUND);
    }
}
