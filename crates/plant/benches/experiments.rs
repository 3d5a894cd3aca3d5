//! The gain tuning's evaluation (`experiments::tuning`): the runs of one
//! evaluation of the noisy setup's objective for BIF on the default valve
//! (15 runs: case 1 at four lifts and case 2, noise seeds 0-2, RK4 x8, 4
//! cycles each), run `batched` (`experiments::batch`: the machine's threads,
//! each ticking its share together) and `thread_per_run` (each run on a
//! thread of its own: how the tuning runs them). The same results, bit for
//! bit (tested); docs/performance.md gives the latest figures.
//!
//! `lifted_model`: the norm-optimal ILC's identification
//! (`closed_loop::lifted::identify`: 51 runs of 2 cycles of the `-v2`
//! controller, ROS2 x2, on the machine's threads) at 1200 and 120 r/min, 12
//! mm, what building a loop with that law costs the first time.

use criterion::{criterion_group, criterion_main, Criterion};
use fvvha_plant::closed_loop::lifted::identify;
use fvvha_plant::closed_loop::metrics::CycleMetrics;
use fvvha_plant::control::{ControllerOptions, IlcLaw, IlcLawKind};
use fvvha_plant::experiments::batch::{run_cycles_batched, LoopRun};
use fvvha_plant::experiments::tuning::{tuning_cycles, TuningSetup, SCORE_AFTER_CYCLES};
use fvvha_plant::physics::ode::Method;
use fvvha_plant::{
    AnyController, ClosedLoop, ControllerGains, ControllerKind, CycleSpec, GainSet, LiftSchedule, Params, SimConfig,
};
use std::hint::black_box;

fn runs() -> Vec<LoopRun<AnyController>> {
    let setup = TuningSetup::noisy();
    let params = Params::default();
    let gains = ControllerGains::shipped(GainSet::NoiseMatched, "default-valve").expect("shipped gains");
    let mut runs = Vec::new();
    for spec in tuning_cycles() {
        for seed in 0..setup.noise_seeds {
            let controller = AnyController::with_options(ControllerKind::Bif, params, &gains, setup.options)
                .expect("valid controller");
            let config = SimConfig {
                sensors: setup.sensors,
                noise_seed: seed,
                method: setup.method,
                substeps: setup.substeps,
                ..SimConfig::default()
            };
            let sim = ClosedLoop::new(params, controller, LiftSchedule::steady(spec).expect("valid schedule"), config)
                .expect("valid loop");
            runs.push(LoopRun { sim, cycles: SCORE_AFTER_CYCLES + setup.scored_cycles });
        }
    }
    runs
}

fn thread_per_run(runs: Vec<LoopRun<AnyController>>) -> Vec<fvvha_plant::Result<Vec<CycleMetrics>>> {
    std::thread::scope(|scope| {
        let handles: Vec<_> =
            runs.into_iter().map(|mut run| scope.spawn(move || run.sim.run_cycles(run.cycles, None))).collect();
        handles.into_iter().map(|handle| handle.join().expect("no panic")).collect()
    })
}

fn bench_tuning_evaluation(c: &mut Criterion) {
    let mut group = c.benchmark_group("tuning_evaluation");
    group.sample_size(10);
    let threads = std::thread::available_parallelism().map_or(1, usize::from);
    group.bench_function("batched", |b| {
        b.iter_batched(runs, |runs| black_box(run_cycles_batched(runs, threads)), criterion::BatchSize::PerIteration)
    });
    group.bench_function("thread_per_run", |b| {
        b.iter_batched(runs, |runs| black_box(thread_per_run(runs)), criterion::BatchSize::PerIteration)
    });
    group.finish();
}

fn bench_lifted_model(c: &mut Criterion) {
    let gains = ControllerGains::shipped(GainSet::NoiseMatched, "default-valve").expect("shipped gains");
    let options = ControllerOptions { ilc_law: IlcLaw::of(IlcLawKind::NormOptimal), ..ControllerOptions::v2() };
    let AnyController::BifIlc(controller) =
        AnyController::with_options(ControllerKind::BifIlc, Params::default(), &gains, options)
            .expect("valid controller")
    else {
        unreachable!("a BIF+ILC")
    };
    let config = SimConfig { method: Method::Ros2, substeps: 2, ..SimConfig::default() };
    let mut group = c.benchmark_group("lifted_model");
    group.sample_size(10);
    for rpm in [1200.0, 120.0] {
        let spec = CycleSpec::paper(rpm, 0.012);
        group.bench_function(format!("identify_{rpm:.0}rpm"), |b| {
            b.iter(|| black_box(identify(&controller, spec, &config).expect("identified")))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_tuning_evaluation, bench_lifted_model);
criterion_main!(benches);
