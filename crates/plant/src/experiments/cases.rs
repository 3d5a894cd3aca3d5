//! The paper's experiments (section 5) as simulations on the nominal plant:
//! case 1 (1200 r/min; 12, 10, 8, 5 mm), case 2 (120 r/min, 12 mm), case 3
//! (1200 r/min, maximum lift changing between cycles) and case 4 (engine speed
//! changing between 1200 and 120 r/min), each with BIF, noBIF, PID and
//! BIF+ILC.

use serde::Serialize;

use crate::closed_loop::metrics::CycleMetrics;
use crate::closed_loop::sim::{ClosedLoop, SimConfig};
use crate::control::{AnyController, ControllerGains, ControllerKind, ControllerOptions, IlcLawKind};
use crate::error::Result;
use crate::experiments::batch::{run_cycles_batched, LoopRun};
use crate::experiments::tuning::ILC_LEARNING_CYCLES;
use crate::physics::params::Params;
use crate::physics::sensors::SensorConfig;
use crate::reference::paper::{self, SETTLING_CYCLES};
use crate::reference::{CycleSpec, LiftSchedule};

/// The controllers the paper compares, and BIF+ILC.
pub const PAPER_CONTROLLERS: [ControllerKind; 4] =
    [ControllerKind::Bif, ControllerKind::NoBif, ControllerKind::Pid, ControllerKind::BifIlc];

/// A table row's name for controller `kind` learning by `law`: its name, and
/// BIF+ILC with the norm-optimal law `bif+ilc (norm-optimal)`.
pub fn controller_label(kind: ControllerKind, law: IlcLawKind) -> &'static str {
    match (kind, law) {
        (ControllerKind::BifIlc, IlcLawKind::NormOptimal) => "bif+ilc (norm-optimal)",
        _ => kind.name(),
    }
}

/// One experiment: a cycle schedule whose first cycles settle.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// "case1" .. "case4".
    pub name: &'static str,
    /// Every cycle in order, settling cycles first.
    pub cycles: Vec<CycleSpec>,
}

impl Case {
    /// Steady operation: a settling cycle and `measured` cycles.
    pub fn steady(name: &'static str, rpm: f64, lift_mm: f64, measured: usize) -> Self {
        Self { name, cycles: paper::steady(rpm, lift_mm, measured) }
    }

    /// Case 1 at `lift_mm`: 1200 r/min, 5 measured cycles.
    pub fn case1(lift_mm: f64) -> Self {
        Self::steady("case1", 1200.0, lift_mm, 5)
    }

    /// Case 2: 120 r/min, 12 mm, 5 measured cycles.
    pub fn case2() -> Self {
        Self::steady("case2", 120.0, 12.0, 5)
    }

    /// Case 3: the maximum lift changing between cycles ([`paper::transient_lift`]).
    pub fn case3() -> Self {
        Self { name: "case3", cycles: paper::transient_lift() }
    }

    /// Case 4: the engine speed changing between cycles ([`paper::transient_speed`]).
    pub fn case4() -> Self {
        Self { name: "case4", cycles: paper::transient_speed() }
    }

    /// The paper's cases as run by `examples/paper_cases.rs`: case 1 at 12,
    /// 10, 8 and 5 mm, then cases 2, 3 and 4.
    pub fn paper_cases() -> Vec<Case> {
        let mut cases: Vec<Case> = [12.0, 10.0, 8.0, 5.0].into_iter().map(Case::case1).collect();
        cases.extend([Case::case2(), Case::case3(), Case::case4()]);
        cases
    }

    /// The cycles `kind` runs and how many of them are not scored. BIF+ILC
    /// learns for [`ILC_LEARNING_CYCLES`] cycles: a steady case is scored on
    /// the last of them; a transient case runs its changes after them.
    pub fn schedule_for(&self, kind: ControllerKind) -> (Vec<CycleSpec>, usize) {
        if kind != ControllerKind::BifIlc {
            return (self.cycles.clone(), SETTLING_CYCLES);
        }
        let learning = ILC_LEARNING_CYCLES as usize;
        let first = self.cycles[0];
        if self.cycles.iter().all(|c| *c == first) {
            (vec![first; learning], learning - 1)
        } else {
            (
                std::iter::repeat_n(first, learning).chain(self.cycles[SETTLING_CYCLES..].iter().copied()).collect(),
                learning,
            )
        }
    }

    /// Runs the case with `kind`, its gains from `gains` and `options`
    /// (estimator, seat logic) on the nominal plant (true = nominal
    /// parameters; sensors from `config`) and returns the scored cycles.
    pub fn run(
        &self,
        kind: ControllerKind,
        params: &Params,
        gains: &ControllerGains,
        options: ControllerOptions,
        config: SimConfig,
    ) -> Result<Vec<CycleMetrics>> {
        let (mut run, unscored) = self.closed_loop(kind, params, gains, options, config)?;
        let completed = run.sim.run_cycles(run.cycles, None)?;
        Ok(completed.into_iter().skip(unscored).collect())
    }

    /// The closed loop [`Self::run`] runs, and how many of its cycles are not scored.
    fn closed_loop(
        &self,
        kind: ControllerKind,
        params: &Params,
        gains: &ControllerGains,
        options: ControllerOptions,
        config: SimConfig,
    ) -> Result<(LoopRun<AnyController>, usize)> {
        let (cycles, unscored) = self.schedule_for(kind);
        let total = cycles.len() as u64;
        let controller = AnyController::with_options(kind, *params, gains, options)?;
        let sim = ClosedLoop::new(*params, controller, LiftSchedule::new(cycles)?, config)?;
        Ok((LoopRun { sim, cycles: total }, unscored))
    }

    /// [`Self::run`] on noise seeds 0..`seeds` of `sensors` (the other settings
    /// of [`SimConfig::default`]), the scored cycles of every seed pooled.
    pub fn run_seeds(
        &self,
        kind: ControllerKind,
        params: &Params,
        gains: &ControllerGains,
        options: ControllerOptions,
        sensors: SensorConfig,
        seeds: u64,
    ) -> Result<Vec<CycleMetrics>> {
        let job = CaseJob { case: self, kind, options, sensors };
        run_jobs(&[job], params, gains, seeds, 1).pop().expect("one job")
    }
}

/// One row of an experiment's table: a case with one controller, its
/// options and sensors, run on every noise seed.
#[derive(Debug, Clone, Copy)]
pub struct CaseJob<'a> {
    pub case: &'a Case,
    pub kind: ControllerKind,
    pub options: ControllerOptions,
    pub sensors: SensorConfig,
}

/// Each job's scored cycles pooled over noise seeds 0..`seeds`, as
/// [`Case::run_seeds`] gives them, bit for bit; every job's loops run
/// together on `threads` threads ([`run_cycles_batched`]). A job whose
/// controller or any of whose runs fails gives its first error.
pub fn run_jobs(
    jobs: &[CaseJob<'_>],
    params: &Params,
    gains: &ControllerGains,
    seeds: u64,
    threads: usize,
) -> Vec<Result<Vec<CycleMetrics>>> {
    let mut pooled: Vec<Result<Vec<CycleMetrics>>> = jobs.iter().map(|_| Ok(Vec::new())).collect();
    let (mut runs, mut owners) = (Vec::new(), Vec::new());
    for (j, job) in jobs.iter().enumerate() {
        for seed in 0..seeds {
            let config = SimConfig { sensors: job.sensors, noise_seed: seed, ..SimConfig::default() };
            match job.case.closed_loop(job.kind, params, gains, job.options, config) {
                Ok((run, unscored)) => {
                    runs.push(run);
                    owners.push((j, unscored));
                }
                Err(error) if pooled[j].is_ok() => pooled[j] = Err(error),
                Err(_) => {}
            }
        }
    }
    for ((j, unscored), outcome) in owners.into_iter().zip(run_cycles_batched(runs, threads)) {
        match (outcome, &mut pooled[j]) {
            (Ok(cycles), Ok(pool)) => pool.extend(cycles.into_iter().skip(unscored)),
            (Err(error), Ok(_)) => pooled[j] = Err(error),
            _ => {}
        }
    }
    pooled
}

/// One row of the paper-case table (exactly the keys `paper_cases --json` prints).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseRow {
    pub case: &'static str,
    pub rpm: f64,
    pub lift_mm: f64,
    pub controller: String,
    pub max_abs_error_mm: f64,
    pub rms_error_mm: f64,
    pub overshoot_mm: f64,
    pub seating_velocity_m_s: f64,
    pub delay_deg: Option<f64>,
    /// Worst late closing of the cycles \[ms\] (None if no cycle measured it).
    pub late_closing_ms: Option<f64>,
    /// Worst bounce of the cycles \[mm\].
    pub bounce_mm: f64,
}

impl CaseRow {
    /// Aggregates measured cycles: worst max error, overshoot and seating
    /// velocity; time-weighted RMS; mean delay; rpm and lift of the last cycle.
    pub fn from_cycles(case: &'static str, controller: &str, cycles: &[CycleMetrics]) -> Self {
        let last = cycles.last().copied();
        let fold_max = |f: fn(&CycleMetrics) -> f64| cycles.iter().map(f).fold(0.0, f64::max);
        let weight = |c: &CycleMetrics| 1.0 / c.rpm; // cycle duration is proportional to 1/rpm
        let total_weight: f64 = cycles.iter().map(weight).sum();
        let mean_square = cycles.iter().map(|c| c.rms_error * c.rms_error * weight(c)).sum::<f64>() / total_weight;
        let delays: Vec<f64> = cycles.iter().filter_map(|c| c.delay_deg).collect();
        Self {
            case,
            rpm: last.map_or(f64::NAN, |c| c.rpm),
            lift_mm: last.map_or(f64::NAN, |c| c.max_lift * 1e3),
            controller: controller.to_string(),
            max_abs_error_mm: fold_max(|c| c.max_abs_error) * 1e3,
            rms_error_mm: mean_square.sqrt() * 1e3,
            overshoot_mm: fold_max(|c| c.overshoot) * 1e3,
            seating_velocity_m_s: fold_max(|c| c.seating_velocity),
            delay_deg: (!delays.is_empty()).then(|| delays.iter().sum::<f64>() / delays.len() as f64),
            late_closing_ms: cycles.iter().filter_map(|c| c.late_closing_ms).reduce(f64::max),
            bounce_mm: fold_max(|c| c.bounce_mm),
        }
    }

    /// The rows as a Markdown table (what `paper_cases` prints).
    pub fn table(rows: &[CaseRow]) -> String {
        let mut out = String::from(
            "| case | rpm | lift mm | controller | max abs error mm | RMS error mm | overshoot mm | seating velocity m/s | delay deg CA | late closing ms | bounce mm |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for r in rows {
            let delay = r.delay_deg.map_or("-".to_string(), |d| format!("{d:.2}"));
            let late = r.late_closing_ms.map_or("-".to_string(), |ms| format!("{ms:.1}"));
            out += &format!(
                "| {} | {:.0} | {:.0} | {} | {:.3} | {:.3} | {} | {:.3} | {} | {} | {:.3} |\n",
                r.case,
                r.rpm,
                r.lift_mm,
                r.controller,
                r.max_abs_error_mm,
                r.rms_error_mm,
                if r.overshoot_mm.is_nan() { "-".to_string() } else { format!("{:.3}", r.overshoot_mm) },
                r.seating_velocity_m_s,
                delay,
                late,
                r.bounce_mm
            );
        }
        out
    }
}
