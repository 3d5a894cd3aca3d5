//! Independent closed loops run to their ends together: the experiments'
//! many simulations (the gain tuning's scenarios and noise seeds, the
//! paper's cases) share the machine's threads, and on each thread their
//! ticks share SIMD lanes ([`tick_batch`]).
//!
//! Each loop computes the bits it computes alone, whatever the batch and the
//! number of threads, so a batched experiment gives the results of its
//! simulations run one by one.

use crate::closed_loop::batch::{tick_batch, BatchScratch};
use crate::closed_loop::metrics::CycleMetrics;
use crate::closed_loop::sim::ClosedLoop;
use crate::control::Controller;
use crate::error::{Error, Result};

/// One simulation of a batch: a closed loop and the engine cycles it runs.
pub struct LoopRun<C: Controller> {
    pub sim: ClosedLoop<C>,
    /// Engine cycles to complete, as [`ClosedLoop::run_cycles`] runs them.
    pub cycles: u64,
}

/// Runs every loop of `runs` for its cycles, as [`ClosedLoop::run_cycles`]
/// does, bit for bit, on up to `threads` threads (at least one). Returns, in
/// the order of `runs`, each loop's completed cycles or the error that
/// stopped it (a loop's failure stops that loop alone).
///
/// The loops are shared among the threads by their length in ticks, longest
/// first, each to the thread with the least work so far; each thread ticks
/// its share together until the last of them ends.
pub fn run_cycles_batched<C: Controller + Send>(
    runs: Vec<LoopRun<C>>,
    threads: usize,
) -> Vec<Result<Vec<CycleMetrics>>> {
    let ticks: Vec<u64> = runs.iter().map(|run| run.sim.ticks_for_cycles(run.cycles)).collect();
    let shares = shares_by_length(&ticks, threads.max(1));
    let mut runs: Vec<Option<ClosedLoop<C>>> = runs.into_iter().map(|run| Some(run.sim)).collect();
    let work: Vec<Vec<(usize, ClosedLoop<C>, u64)>> = shares
        .iter()
        .map(|share| share.iter().map(|&i| (i, runs[i].take().expect("each loop in one share"), ticks[i])).collect())
        .collect();
    let mut results: Vec<Option<Result<Vec<CycleMetrics>>>> = (0..ticks.len()).map(|_| None).collect();
    std::thread::scope(|scope| {
        let handles: Vec<_> = work.into_iter().map(|share| scope.spawn(move || run_share(share))).collect();
        for (handle, share) in handles.into_iter().zip(&shares) {
            match handle.join() {
                Ok(done) => done.into_iter().for_each(|(i, result)| results[i] = Some(result)),
                Err(_) => share.iter().for_each(|&i| results[i] = Some(Err(panicked()))),
            }
        }
    });
    results.into_iter().map(|result| result.unwrap_or_else(|| Err(panicked()))).collect()
}

fn panicked() -> Error {
    Error::Unsupported { operation: "batched run", reason: "a simulation thread panicked".into() }
}

/// The indices of `ticks` in `threads` shares of about equal total length:
/// longest first, each to the share with the least work so far (ties: the first).
fn shares_by_length(ticks: &[u64], threads: usize) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..ticks.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(ticks[i]));
    let mut shares: Vec<(u64, Vec<usize>)> = vec![(0, Vec::new()); threads.min(ticks.len()).max(1)];
    for i in order {
        let lightest = (0..shares.len()).min_by_key(|&s| shares[s].0).expect("at least one share");
        shares[lightest].0 += ticks[i];
        shares[lightest].1.push(i);
    }
    shares.into_iter().map(|(_, share)| share).filter(|share| !share.is_empty()).collect()
}

/// The most loops a thread ticks together (assumed: four groups of lanes;
/// hundreds of loops at once outgrow the caches and run slower than one by one).
const MAX_TOGETHER: usize = 16;

/// A loop of a thread's share: its place in the batch, the ticks it has
/// left and what it has produced so far.
struct Member<C: Controller> {
    index: usize,
    sim: ClosedLoop<C>,
    remaining: u64,
    outcome: Result<Vec<CycleMetrics>>,
}

impl<C: Controller> AsMut<ClosedLoop<C>> for Member<C> {
    fn as_mut(&mut self) -> &mut ClosedLoop<C> {
        &mut self.sim
    }
}

impl<C: Controller> AsRef<ClosedLoop<C>> for Member<C> {
    fn as_ref(&self) -> &ClosedLoop<C> {
        &self.sim
    }
}

/// One thread's loops ticked together, each for its ticks, at most
/// [`MAX_TOGETHER`] at a time: when one ends, the next of the share (in its
/// order, longest first) takes its place.
fn run_share<C: Controller>(share: Vec<(usize, ClosedLoop<C>, u64)>) -> Vec<(usize, Result<Vec<CycleMetrics>>)> {
    let mut waiting =
        share.into_iter().map(|(index, sim, remaining)| Member { index, sim, remaining, outcome: Ok(Vec::new()) });
    let mut members: Vec<Member<C>> = waiting.by_ref().take(MAX_TOGETHER).collect();
    let mut done = Vec::new();
    let n = members.len();
    let (residuals, active, mut reports) = (vec![0.0; n], vec![true; n], vec![None; n]);
    let mut scratch = BatchScratch::default();
    loop {
        // Ended loops (and any that has no tick to run) make room for the next.
        let mut i = 0;
        while i < members.len() {
            if members[i].remaining > 0 && members[i].outcome.is_ok() {
                i += 1;
                continue;
            }
            let ended = match waiting.next() {
                Some(next) => std::mem::replace(&mut members[i], next),
                None => members.swap_remove(i),
            };
            done.push((ended.index, ended.outcome));
        }
        let together = members.len();
        if together == 0 {
            break;
        }
        tick_batch(&mut members, &residuals[..together], &active[..together], &mut reports[..together], &mut scratch);
        for (member, report) in members.iter_mut().zip(reports.iter_mut()) {
            match (report.take(), &mut member.outcome) {
                (Some(Ok(report)), Ok(cycles)) => {
                    member.remaining -= 1;
                    cycles.extend(report.completed_cycle);
                }
                (Some(Err(error)), _) => member.outcome = Err(error),
                _ => {}
            }
        }
    }
    done
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::sim::SimConfig;
    use crate::control::gains::ControllerGains;
    use crate::control::{AnyController, ControllerKind, ControllerOptions};
    use crate::physics::ode::Method;
    use crate::physics::params::Params;
    use crate::physics::sensors::Readings;
    use crate::physics::sensors::SensorConfig;
    use crate::reference::{CycleSpec, LiftSchedule};

    /// A shipped controller, or one that fails after `fails_at` \[s\].
    #[derive(Debug)]
    struct Failing {
        controller: AnyController,
        fails_at: f64,
    }

    impl Controller for Failing {
        fn reset(&mut self) {
            self.controller.reset();
        }
        fn command(&mut self, t: f64, readings: &Readings, schedule: &LiftSchedule) -> f64 {
            if t >= self.fails_at {
                return f64::NAN;
            }
            self.controller.command(t, readings, schedule)
        }
        fn applied(&mut self, command: f64) {
            self.controller.applied(command);
        }
    }

    /// Loops of different controllers, sensors, integrators, speeds and
    /// lengths; loop 4 fails in its first cycle. More than [`MAX_TOGETHER`]
    /// of them, so that ended loops make room for waiting ones.
    fn run(i: usize) -> LoopRun<Failing> {
        let p = Params::default();
        let kind = [ControllerKind::Bif, ControllerKind::Pid, ControllerKind::NoBif][i % 3];
        let options = if i % 2 == 0 { ControllerOptions::v2() } else { ControllerOptions::default() };
        let controller = AnyController::with_options(kind, p, &ControllerGains::matched(), options).unwrap();
        let fails_at = if i == 4 { 0.03 } else { f64::INFINITY };
        let spec = CycleSpec::paper(if i == 5 { 600.0 } else { 1200.0 }, 0.012 - 0.0003 * i as f64);
        let (method, substeps) = if i % 3 == 0 { (Method::Rk4, 8) } else { (Method::Ros2, 2) };
        let sensors = if i % 2 == 0 { SensorConfig::realistic() } else { SensorConfig::ideal() };
        let config = SimConfig { sensors, method, substeps, noise_seed: i as u64, ..SimConfig::default() };
        let sim =
            ClosedLoop::new(p, Failing { controller, fails_at }, LiftSchedule::steady(spec).unwrap(), config).unwrap();
        LoopRun { sim, cycles: 1 + (i as u64 % 2) }
    }

    #[test]
    fn a_batched_run_gives_each_loop_s_cycles_bit_for_bit_as_alone() {
        const LOOPS: usize = MAX_TOGETHER + 5;
        let alone: Vec<_> = (0..LOOPS).map(run).map(|mut r| r.sim.run_cycles(r.cycles, None)).collect();
        for threads in [1, 2, 3] {
            let together = run_cycles_batched((0..LOOPS).map(run).collect(), threads);
            // Debug prints every f64 exactly (shortest round trip).
            assert_eq!(format!("{together:?}"), format!("{alone:?}"), "{threads} threads");
        }
        let completed: Vec<_> = alone.iter().map(|r| r.as_ref().map(Vec::len).ok()).collect();
        let expected: Vec<_> = (0..LOOPS).map(|i| (i != 4).then_some(1 + i % 2)).collect();
        assert_eq!(completed, expected);
    }

    #[test]
    fn shares_balance_the_ticks_and_hold_every_loop_once() {
        let ticks = [50, 5, 5, 5, 5, 50, 5, 5, 5, 5, 5, 5, 50];
        let shares = shares_by_length(&ticks, 2);
        let loads: Vec<u64> = shares.iter().map(|s| s.iter().map(|&i| ticks[i]).sum()).collect();
        assert_eq!(loads.iter().sum::<u64>(), ticks.iter().sum::<u64>());
        assert!(loads[0].abs_diff(loads[1]) <= 5, "{loads:?}");
        let mut all: Vec<usize> = shares.concat();
        all.sort_unstable();
        assert_eq!(all, (0..ticks.len()).collect::<Vec<_>>());
        assert_eq!(shares_by_length(&ticks[..1], 8).len(), 1, "no empty shares");
    }
}
