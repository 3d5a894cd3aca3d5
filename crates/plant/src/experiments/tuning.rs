//! The gain-matching procedure: one search, applied alike to every
//! controller, that finds gains for a valve (`examples/tune_gains.rs`).
//!
//! - Parameterization: the natural logarithms of the gains (k_2s1 = k_2s2 =
//!   k_2 / 2 and k_vs1 = k_vs2 = k_vs / 2, since only the sums enter eqs. 31-35
//!   and 43-50). BIF searches (k_1, k_2, k_vs, k_vc), noBIF (k_1, k_2, k_vs),
//!   PID (K_P, K_I, K_D); BIF+ILC searches its learning law (lead, gamma,
//!   Q-filter) on top of BIF's result.
//! - Start: rate rules on the valve's lag T_v ([`valve_lag`]): pressure loop
//!   lambda_p = 0.8 / T_v, velocity loop lambda_v = 0.5 / T_v, lift loop
//!   k_1 = 0.4 / T_v; see [`TuningObjective::start`].
//! - Optimizer: Nelder-Mead of the `argmin` crate, initial simplex a factor 2
//!   along each gain, restarted [`ROUNDS`] times from the best point so far
//!   (a fresh simplex escapes the collapse Nelder-Mead is known for), the same
//!   iteration budget for BIF, noBIF and PID.
//! - Objective ([`TuningObjective::evaluate`]): the worst, over case 1 at 12, 10,
//!   8 and 5 mm (1200 r/min) and case 2 (120 r/min, 12 mm), of the maximum lift
//!   error \[mm\] of the cycle after [`SCORE_AFTER_CYCLES`] settling cycles
//!   (BIF+ILC: the last of [`ILC_LEARNING_CYCLES`]) plus
//!   [`SEATING_PENALTY_MM_PER_M_S`] per m/s of landing speed above
//!   [`SEATING_LIMIT`]. A cycle in which the valve never lands adds
//!   [`NOT_LANDED_PENALTY_MM`] (graded by its error, so the search can leave
//!   such gains); a run that fails numerically scores [`FAILED_COST_MM`].
//!
//! Two setups ([`TuningSetup`]), the same search for both:
//! - [`TuningSetup::ideal`] (the `matched` gain files of the `-v1`
//!   environments): ideal sensors, the paper's controllers (readings as they
//!   are), one scored cycle.
//! - [`TuningSetup::noisy`] (the `noise-matched` files of `-v2`): the
//!   realistic sensors ([`SensorConfig::realistic`]) on [`NOISE_SEEDS`] fixed
//!   noise seeds, the `-v2` controller options (the `model` estimator, the
//!   seat logic; [`ControllerOptions::v2`]), the worst of [`NOISY_SCORED_CYCLES`]
//!   scored cycles per seed, and a late-closing term:
//!   [`LATE_CLOSING_PENALTY_MM_PER_MS`] per ms that the valve stays off its
//!   seat after the reference closed, beyond [`LATE_CLOSING_LIMIT_MS`].
//!   BIF+ILC searches its landing share as a fourth setting there, from
//!   [`NOISY_ILC_LANDING_SHARE`].
//!
//! Everything is deterministic (fixed noise seeds, fixed start), so the same
//! valve file gives the same gains.

use std::sync::atomic::{AtomicU64, Ordering};

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;

use crate::closed_loop::metrics::CycleMetrics;
use crate::closed_loop::sim::{ClosedLoop, SimConfig};
use crate::control::backstepping::BacksteppingGains;
use crate::control::gains::ControllerGains;
use crate::control::ilc::IlcSettings;
use crate::control::pid::PidGains;
use crate::control::{AnyController, ControllerKind, ControllerOptions};
use crate::error::{Error, Result};
use crate::experiments::batch::LoopRun;
use crate::physics::ode::Method;
use crate::physics::params::Params;
use crate::physics::plant::Model;
use crate::physics::sensors::SensorConfig;
use crate::physics::valve::valve_lag;
use crate::reference::{CycleSpec, LiftSchedule};

/// Settling cycles before the scored one.
pub const SCORE_AFTER_CYCLES: u64 = 2;
/// Cycles BIF+ILC learns; the last is scored.
pub const ILC_LEARNING_CYCLES: u64 = 30;
/// Landing speed above which the objective adds its penalty \[m/s\] (the paper's soft-seating bound).
pub const SEATING_LIMIT: f64 = 0.5;
/// Penalty per m/s of landing speed above [`SEATING_LIMIT`] \[mm of error\].
pub const SEATING_PENALTY_MM_PER_M_S: f64 = 10.0;
/// Added to the error of a scored cycle in which the valve never lands \[mm\].
pub const NOT_LANDED_PENALTY_MM: f64 = 20.0;
/// Cost of a run that fails numerically \[mm\] (above any graded cost).
pub const FAILED_COST_MM: f64 = 100.0;
/// Nelder-Mead iterations per round and controller (BIF, noBIF, PID).
pub const ITERATIONS: u64 = 100;
/// Nelder-Mead rounds per controller (BIF, noBIF, PID), each from the best point of the last.
pub const ROUNDS: u32 = 2;
/// Nelder-Mead iterations of the ILC settings, in one round (each evaluation runs 30 cycles).
pub const ILC_ITERATIONS: u64 = 40;
/// Noise seeds of [`TuningSetup::noisy`] (0, 1, 2).
pub const NOISE_SEEDS: u64 = 3;
/// Scored cycles per seed of [`TuningSetup::noisy`], after the settling ones.
pub const NOISY_SCORED_CYCLES: u64 = 2;
/// Late closing the objective tolerates \[ms\]: about BIF's on ideal sensors
/// at 12 mm and 1200 r/min (8 ms).
pub const LATE_CLOSING_LIMIT_MS: f64 = 5.0;
/// Penalty per ms of late closing above [`LATE_CLOSING_LIMIT_MS`] \[mm of
/// error\]: 10 ms more cost as much as 1 mm of tracking error.
pub const LATE_CLOSING_PENALTY_MM_PER_MS: f64 = 0.1;

/// Start of the landing-share search of [`TuningSetup::noisy`] (assumed: the
/// last third of the closing ramp left to BIF).
pub const NOISY_ILC_LANDING_SHARE: f64 = 0.3;

/// What the objective simulates and scores, beyond the controller's gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TuningSetup {
    pub sensors: SensorConfig,
    /// The estimator and seat logic of every controller tuned.
    pub options: ControllerOptions,
    /// Noise seeds 0..noise_seeds, each a run of every scenario.
    pub noise_seeds: u64,
    /// Cycles scored per run (the worst counts), after the settling ones.
    pub scored_cycles: u64,
    /// \[mm per ms\] of late closing above [`LATE_CLOSING_LIMIT_MS`].
    pub late_closing_penalty: f64,
    /// BIF+ILC: the start of a search of its landing share
    /// ([`IlcSettings::landing_share`]), or None to keep it at 0.
    pub ilc_landing_share: Option<f64>,
    /// The plant's integrator and its substeps per tick (default RK4 x8, with
    /// which the shipped gain files were tuned).
    pub method: Method,
    pub substeps: usize,
}

impl TuningSetup {
    /// Ideal sensors and the paper's controllers (the `matched` gain files).
    pub fn ideal() -> Self {
        Self {
            sensors: SensorConfig::ideal(),
            options: ControllerOptions::default(),
            noise_seeds: 1,
            scored_cycles: 1,
            late_closing_penalty: 0.0,
            ilc_landing_share: None,
            method: SimConfig::default().method,
            substeps: SimConfig::default().substeps,
        }
    }

    /// The `-v2` sensors and controller options (the `noise-matched` gain files).
    pub fn noisy() -> Self {
        Self {
            sensors: SensorConfig::realistic(),
            options: ControllerOptions::v2(),
            noise_seeds: NOISE_SEEDS,
            scored_cycles: NOISY_SCORED_CYCLES,
            late_closing_penalty: LATE_CLOSING_PENALTY_MM_PER_MS,
            ilc_landing_share: Some(NOISY_ILC_LANDING_SHARE),
            method: SimConfig::default().method,
            substeps: SimConfig::default().substeps,
        }
    }

    /// The objective's cost of one scored cycle \[mm\] (module docs).
    pub fn cycle_cost(&self, cycle: &CycleMetrics) -> f64 {
        let excess = (cycle.seating_velocity - SEATING_LIMIT).max(0.0);
        let not_landed = if cycle.landed { 0.0 } else { NOT_LANDED_PENALTY_MM };
        let late = cycle.late_closing_ms.map_or(0.0, |ms| (ms - LATE_CLOSING_LIMIT_MS).max(0.0));
        cycle.max_abs_error * 1e3 + SEATING_PENALTY_MM_PER_M_S * excess + not_landed + self.late_closing_penalty * late
    }
}

/// The tuning scenarios: case 1 at 12, 10, 8, 5 mm and case 2.
pub fn tuning_cycles() -> [CycleSpec; 5] {
    [
        CycleSpec::paper(1200.0, 0.012),
        CycleSpec::paper(1200.0, 0.010),
        CycleSpec::paper(1200.0, 0.008),
        CycleSpec::paper(1200.0, 0.005),
        CycleSpec::paper(120.0, 0.012),
    ]
}

/// The objective for one controller on one plant (nominal = true).
#[derive(Debug, Clone)]
pub struct TuningObjective {
    pub params: Params,
    pub kind: ControllerKind,
    /// The gains not being searched (BIF's for BIF+ILC).
    pub base: ControllerGains,
    pub setup: TuningSetup,
}

impl TuningObjective {
    /// Number of log-gains searched.
    pub fn dimension(&self) -> usize {
        match self.kind {
            ControllerKind::Bif => 4,
            ControllerKind::BifIlc => 3 + usize::from(self.setup.ilc_landing_share.is_some()),
            ControllerKind::NoBif | ControllerKind::Pid => 3,
            ControllerKind::None => 0,
        }
    }

    /// The rate-rule start, as log-gains.
    pub fn start(&self) -> Vec<f64> {
        let p = &self.params;
        let t_v = valve_lag(p);
        let model = Model::new(*p).expect("validated parameters");
        // Valve flow gain at half the supply-to-drain drop [m^3/s per valve unit].
        let k_q = model.valve_flow_per_opening(0.5 * (p.p_h - p.p_l));
        let (lambda_p, lambda_v, k1) = (0.8 / t_v, 0.5 / t_v, 0.4 / t_v);
        // lambda_v = A_C k_2 / m with k_2 in MPa/(m/s) (eqs. 31-35).
        let k2 = lambda_v * p.m / (p.a_c * 1e6);
        // lambda_p = (beta_e / V_C) K_q k_vs with k_vs in valve units/MPa (eqs. 41-43).
        let kvs = lambda_p * 1e6 / (p.beta_e / p.v_c * k_q);
        // k_vc: a hundredth of a valve unit per valve lag's worth of flow
        // [cm^3] (assumed: larger k_vc drives the valve to its stroke end).
        let kvc = 0.01 / (k_q * t_v / 1e-6);
        // PID: K_P puts the lift loop at k_1 (lift rate = K_q K_P e / A_C); the
        // integral corner a decade below, the derivative corner at T_v.
        let kp = k1 * p.a_c / k_q;
        let (ki, kd) = (kp * k1 / 10.0, kp * t_v);
        let gains = match self.kind {
            ControllerKind::Bif => vec![k1, k2, kvs, kvc],
            ControllerKind::NoBif => vec![k1, k2, kvs],
            ControllerKind::Pid => vec![kp, ki, kd],
            ControllerKind::BifIlc => {
                let rules = IlcSettings::from_rules(p);
                let mut start = vec![rules.lead_ticks, rules.learning_gain, rules.q_filter_deg];
                start.extend(self.setup.ilc_landing_share);
                start
            }
            ControllerKind::None => vec![],
        };
        gains.into_iter().map(f64::ln).collect()
    }

    /// `base` with the searched gains replaced by `log_gains`.
    pub fn gains(&self, log_gains: &[f64]) -> ControllerGains {
        let g: Vec<f64> = log_gains.iter().map(|x| x.exp()).collect();
        let mut out = self.base;
        let backstepping = |base: BacksteppingGains, kvc: f64| BacksteppingGains {
            k1: g[0],
            k2s1: g[1] / 2.0,
            k2s2: g[1] / 2.0,
            kvs1: g[2] / 2.0,
            kvs2: g[2] / 2.0,
            kvc,
            kvc_scales_with_speed: true,
            ..base
        };
        match self.kind {
            ControllerKind::Bif => out.bif = backstepping(out.bif, g[3]),
            ControllerKind::NoBif => out.nobif = backstepping(out.nobif, 0.0),
            ControllerKind::Pid => out.pid = PidGains { kp: g[0], ki: g[1], kd: g[2], ..out.pid },
            ControllerKind::BifIlc => {
                out.ilc = IlcSettings {
                    lead_ticks: g[0].clamp(0.0, 500.0),
                    learning_gain: g[1].clamp(0.0, 20.0),
                    q_filter_deg: g[2].clamp(0.01, 90.0),
                    landing_share: g.get(3).map_or(0.0, |share| share.clamp(0.0, 1.0)),
                }
            }
            ControllerKind::None => {}
        }
        out
    }

    /// Cycles run per scenario; the last [`TuningSetup::scored_cycles`] are scored.
    pub fn cycles(&self) -> u64 {
        if self.kind == ControllerKind::BifIlc {
            ILC_LEARNING_CYCLES
        } else {
            SCORE_AFTER_CYCLES + self.setup.scored_cycles
        }
    }

    /// The objective \[mm\] of a gain set: the worst cost over the
    /// scenarios, noise seeds and scored cycles (module docs). Each run has
    /// a thread of its own: on RK4 x8 the batched runner
    /// ([`crate::experiments::batch`]) gains less from its lanes than it
    /// loses to shares of unequal cost (`benches/experiments.rs`).
    pub fn evaluate(&self, gains: &ControllerGains) -> f64 {
        let runs: Result<Vec<LoopRun<AnyController>>> = tuning_cycles()
            .into_iter()
            .flat_map(|spec| (0..self.setup.noise_seeds).map(move |seed| (spec, seed)))
            .map(|(spec, seed)| self.closed_loop(gains, spec, seed))
            .collect();
        // Gains no controller accepts cost as a failed run.
        let Ok(runs) = runs else { return FAILED_COST_MM };
        std::thread::scope(|scope| {
            let handles: Vec<_> =
                runs.into_iter().map(|mut run| scope.spawn(move || run.sim.run_cycles(run.cycles, None))).collect();
            handles
                .into_iter()
                .map(|h| h.join().map_or(FAILED_COST_MM, |cycles| self.run_cost(&cycles)))
                .fold(0.0, f64::max)
        })
    }

    /// One scenario's closed loop with `gains`, its noise seed `seed`.
    fn closed_loop(&self, gains: &ControllerGains, spec: CycleSpec, seed: u64) -> Result<LoopRun<AnyController>> {
        let controller = AnyController::with_options(self.kind, self.params, gains, self.setup.options)?;
        let schedule = LiftSchedule::steady(spec)?;
        let config = SimConfig {
            sensors: self.setup.sensors,
            noise_seed: seed,
            method: self.setup.method,
            substeps: self.setup.substeps,
            ..SimConfig::default()
        };
        Ok(LoopRun { sim: ClosedLoop::new(self.params, controller, schedule, config)?, cycles: self.cycles() })
    }

    /// The cost of one run's cycles: the worst of its scored ones, capped at
    /// [`FAILED_COST_MM`], which a failed run or one without cycles costs.
    fn run_cost(&self, cycles: &Result<Vec<CycleMetrics>>) -> f64 {
        let Ok(cycles) = cycles else { return FAILED_COST_MM };
        let scored = cycles.len().saturating_sub(self.setup.scored_cycles as usize);
        let worst = cycles[scored..].iter().map(|c| self.setup.cycle_cost(c)).reduce(f64::max);
        worst.map_or(FAILED_COST_MM, |cost| cost.min(FAILED_COST_MM))
    }

    /// Nelder-Mead from the rate-rule start: `rounds` rounds of `iterations`
    /// iterations, each from a fresh simplex around the best point so far.
    pub fn search(&self, rounds: u32, iterations: u64) -> Result<TuningResult> {
        let start = self.start();
        let start_cost = self.evaluate(&self.gains(&start));
        let evaluations = AtomicU64::new(1);
        let (mut best, mut best_cost) = (start, start_cost);
        for _ in 0..rounds {
            let mut simplex = vec![best.clone()];
            for i in 0..best.len() {
                let mut vertex = best.clone();
                vertex[i] += std::f64::consts::LN_2;
                simplex.push(vertex);
            }
            let solver = NelderMead::new(simplex).with_sd_tolerance(1e-6).map_err(tuning_error)?;
            let problem = Counted { objective: self, evaluations: &evaluations };
            let result = Executor::new(problem, solver)
                .configure(|state| state.max_iters(iterations))
                .run()
                .map_err(tuning_error)?;
            let state = result.state();
            if let Some(param) = state.get_best_param() {
                if state.get_best_cost() < best_cost {
                    (best, best_cost) = (param.clone(), state.get_best_cost());
                }
            }
        }
        Ok(TuningResult {
            gains: self.gains(&best),
            cost_mm: best_cost,
            start_cost_mm: start_cost,
            evaluations: evaluations.into_inner(),
        })
    }
}

/// The objective as `argmin` sees it, counting its evaluations.
struct Counted<'a> {
    objective: &'a TuningObjective,
    evaluations: &'a AtomicU64,
}

impl CostFunction for Counted<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, log_gains: &Self::Param) -> std::result::Result<f64, argmin::core::Error> {
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        Ok(self.objective.evaluate(&self.objective.gains(log_gains)))
    }
}

fn tuning_error(e: argmin::core::Error) -> Error {
    Error::Unsupported { operation: "gain tuning", reason: format!("gain tuning: {e}") }
}

/// What one search found.
#[derive(Debug, Clone, PartialEq)]
pub struct TuningResult {
    pub gains: ControllerGains,
    /// Objective of the best gains and of the start \[mm\].
    pub cost_mm: f64,
    pub start_cost_mm: f64,
    /// Objective evaluations used.
    pub evaluations: u64,
}

/// The whole procedure for one valve in `setup`: BIF, noBIF and PID from the
/// printed set's structure with the same search, then BIF+ILC's learning law
/// on the tuned BIF. `report` receives each controller's result as it finishes.
pub fn tune_all(
    params: Params,
    setup: TuningSetup,
    mut report: impl FnMut(ControllerKind, &TuningResult),
) -> Result<ControllerGains> {
    params.validate()?;
    let mut gains = ControllerGains::printed();
    gains.ilc = IlcSettings::from_rules(&params);
    for (kind, rounds, iterations) in [
        (ControllerKind::Bif, ROUNDS, ITERATIONS),
        (ControllerKind::NoBif, ROUNDS, ITERATIONS),
        (ControllerKind::Pid, ROUNDS, ITERATIONS),
        (ControllerKind::BifIlc, 1, ILC_ITERATIONS),
    ] {
        let result = TuningObjective { params, kind, base: gains, setup }.search(rounds, iterations)?;
        report(kind, &result);
        gains = result.gains;
    }
    Ok(gains)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rate_rule_start_puts_the_loops_at_their_rates() {
        let p = Params::default();
        let t_v = valve_lag(&p);
        let objective = TuningObjective {
            params: p,
            kind: ControllerKind::Bif,
            base: ControllerGains::printed(),
            setup: TuningSetup::ideal(),
        };
        let g = objective.gains(&objective.start()).bif;
        assert!((g.k1 * t_v - 0.4).abs() < 1e-9);
        let lambda_v = p.a_c * (g.k2s1 + g.k2s2) * 1e6 / p.m;
        assert!((lambda_v * t_v - 0.5).abs() < 1e-9, "lambda_v {lambda_v}");
        // A 1.43 ms valve lag allows loop rates of a few hundred 1/s, the printed gains 53 000.
        assert!((1.3e-3..1.5e-3).contains(&t_v), "T_v {t_v}");
    }

    #[test]
    fn the_objective_ranks_chattering_printed_gains_far_below_the_start() {
        let p = Params::default();
        let objective = TuningObjective {
            params: p,
            kind: ControllerKind::Bif,
            base: ControllerGains::printed(),
            setup: TuningSetup::ideal(),
        };
        let start = objective.evaluate(&objective.gains(&objective.start()));
        let printed = objective.evaluate(&ControllerGains::printed());
        assert!(start < printed, "start {start} mm, printed {printed} mm");
    }
}
