//! The agent's observation: sensor readings, reference and its preview,
//! engine phase and the baseline command, scaled to about +-1 and clipped;
//! in the `extended` set (`-v3`) also the controller's estimates, the time
//! since the reference closed and the previous cycle's lift error.

use serde::{Deserialize, Serialize};

use super::config::{ObservationSet, GAIN_FACTORS};
use crate::closed_loop::sim::ClosedLoop;
use crate::physics::sensors::Readings;
use crate::reference::CYCLE_DEG;

/// Observation scales: every entry is divided by its scale and clipped to
/// +-[`OBS_BOUND`].
pub(super) const MM: f64 = 1e-3;
const LIFT_SCALE: f64 = 10.0 * MM;
const VELOCITY_SCALE: f64 = 2.0;
const PRESSURE_SCALE: f64 = 10e6;
const COMMAND_SCALE: f64 = 10.0;
const RPM_SCALE: f64 = 1200.0;
/// Scale of the time since the reference closed \[s\]: 10 ms is 1, so the
/// entry saturates at the bound 100 ms after closing (a whole 1200 r/min cycle).
const CLOSED_TIME_SCALE: f64 = 10e-3;
/// Reference preview horizons \[s\].
const PREVIEW: [f64; 3] = [0.2e-3, 0.5e-3, 1.0e-3];
/// Crank angles ahead of now at which the previous cycle's error is read
/// \[deg CA\]: now, and the stretch an agent's correction acts over (5-20
/// deg CA is 0.7-2.8 ms at 1200 r/min, the valve's and the loop's lag).
const PREVIOUS_ERROR_AHEAD_DEG: [usize; 4] = [0, 5, 10, 20];
/// Every observation entry lies in [-OBS_BOUND, OBS_BOUND].
pub const OBS_BOUND: f32 = 10.0;

/// Names of the observation entries of every set, in order.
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
/// Names of the entries the `extended` set appends.
pub const EXTENDED_OBSERVATION_NAMES: [&str; 9] = [
    "estimated_lift",
    "estimated_velocity",
    "estimated_p_b",
    "estimated_p_d",
    "reference_closed_time",
    "previous_error",
    "previous_error_5deg",
    "previous_error_10deg",
    "previous_error_20deg",
];
/// Names of the gain-factor entries appended in gain modes.
pub const GAIN_FACTOR_NAMES: [&str; GAIN_FACTORS] = ["gain_k1", "gain_k2", "gain_kvs", "gain_kvc"];

/// The names of an observation of `set`, with the gain factors if `gains`.
pub fn observation_names(set: ObservationSet, gains: bool) -> Vec<&'static str> {
    let extended: &[&str] = if set.is_readings() { &[] } else { &EXTENDED_OBSERVATION_NAMES };
    let gains: &[&str] = if gains { &GAIN_FACTOR_NAMES } else { &[] };
    OBSERVATION_NAMES.iter().chain(extended).chain(gains).copied().collect()
}

/// The measured lift error per degree of crank angle, of the cycle in
/// progress and of the one before: what an ILC learns from, for the
/// `extended` observation. Allocated once per task; a tick adds to a bin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct ErrorHistory {
    /// The cycle in progress: its index, sums and counts per 1-deg bin \[m\].
    cycle: u64,
    sums: Vec<f64>,
    counts: Vec<u32>,
    /// The previous cycle's mean error per bin \[m\] (0 in the first cycle and
    /// where a bin saw no tick).
    previous: Vec<f64>,
}

const BINS: usize = CYCLE_DEG as usize;

impl ErrorHistory {
    pub(super) fn new() -> Self {
        Self { cycle: 0, sums: vec![0.0; BINS], counts: vec![0; BINS], previous: vec![0.0; BINS] }
    }

    /// Forgets both cycles, for a new episode.
    pub(super) fn clear(&mut self) {
        self.cycle = 0;
        self.sums.fill(0.0);
        self.counts.fill(0);
        self.previous.fill(0.0);
    }

    /// Adds the error `error` \[m\] measured at `crank_deg` of cycle `cycle`;
    /// the first sample of a new cycle makes the one in progress the previous.
    pub(super) fn record(&mut self, cycle: u64, crank_deg: f64, error: f64) {
        if cycle != self.cycle {
            for ((previous, sum), count) in self.previous.iter_mut().zip(&mut self.sums).zip(&mut self.counts) {
                *previous = if *count > 0 { *sum / f64::from(*count) } else { 0.0 };
                (*sum, *count) = (0.0, 0);
            }
            self.cycle = cycle;
        }
        let bin = bin_of(crank_deg);
        self.sums[bin] += error;
        self.counts[bin] += 1;
    }

    /// The previous cycle's mean error `ahead_deg` after `crank_deg` \[m\].
    pub(super) fn previous_at(&self, crank_deg: f64, ahead_deg: usize) -> f64 {
        self.previous[(bin_of(crank_deg) + ahead_deg) % BINS]
    }
}

/// The 1-deg bin of a crank angle (angles outside the cycle fall in its end bins).
fn bin_of(crank_deg: f64) -> usize {
    (crank_deg.max(0.0) as usize).min(BINS - 1)
}

/// Writes into `out` the observation at the instant of the last readings
/// (the start of the last tick; the baseline command was computed from
/// those readings): the extended entries if `history` is given, then the
/// held gain actions if `gains` is.
pub(super) fn write(
    out: &mut [f32],
    sim: &ClosedLoop,
    readings: &Readings,
    baseline_command: f64,
    history: Option<&ErrorHistory>,
    gains: Option<&[f64; GAIN_FACTORS]>,
) {
    let dt = sim.params().control_period();
    let t = if sim.ticks() == 0 { 0.0 } else { sim.time() - dt };
    let schedule = sim.schedule();
    let cycle = schedule.cycle_at(t);
    let now = cycle.sample(t);
    let crank_deg = cycle.crank_angle(t);
    let phase = crank_deg.to_radians() / 2.0; // 720 deg CA -> one turn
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
    let extended = history.map(|history| {
        let e = sim.controller().estimate(readings);
        let closed_s = sim.reference_closed_s().unwrap_or(0.0);
        let [e0, e1, e2, e3] = PREVIOUS_ERROR_AHEAD_DEG.map(|ahead| history.previous_at(crank_deg, ahead) / MM);
        [
            e.lift / LIFT_SCALE,
            e.velocity / VELOCITY_SCALE,
            e.p_b / PRESSURE_SCALE,
            e.p_d / PRESSURE_SCALE,
            closed_s / CLOSED_TIME_SCALE,
            e0,
            e1,
            e2,
            e3,
        ]
    });
    let extended: &[f64] = extended.as_ref().map_or(&[], |e| &e[..]);
    let gains: &[f64] = gains.map_or(&[], |g| &g[..]);
    for (o, v) in out.iter_mut().zip(values.iter().chain(extended).chain(gains)) {
        // A non-finite reading cannot reach the agent: it maps to the bound.
        let v = if v.is_nan() { f64::from(OBS_BOUND) } else { *v };
        *o = (v as f32).clamp(-OBS_BOUND, OBS_BOUND);
    }
}
