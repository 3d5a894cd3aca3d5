//! One closed-loop control tick (plant + valve + sensors + controller) per
//! iteration, at 1200 r/min and 12 mm: on the default valve with its matched
//! gains, and (`*_ideal_printed`) on the ideal valve with the paper's gains,
//! the `-v0` plant, and (`*_v2`) with the `-v2` controller: the realistic
//! sensors, the model estimator, the seat logic and the noise-matched gains;
//! `*_ros2x*` with the Rosenbrock-W method at 2, 3 and 4 substeps;
//! `bif_ilc_norm_optimal_*` BIF+ILC with the norm-optimal law (its model
//! identified when the loop is built, before the timing; its once-a-cycle
//! update inside it).
//! `*_batch64`: 64 loops ticked together (`tick_batch`, whole ROS2 substeps
//! on SIMD lanes), their cycles staggered so that some sit on the seat while
//! others move, as in a vector env; one iteration ticks all 64, and the
//! throughput counts loop-ticks. `*_each64`: the same 64 loops ticked one
//! after the other, the same work without the lanes. `*_batch64_sse2`: as
//! `*_batch64` with the lanes kept on SSE2 (two per instruction) where the
//! processor has AVX (four). Reports ticks per second; the performance
//! table of docs/performance.md comes from this benchmark.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use fvvha_plant::closed_loop::batch::{set_avx, tick_batch, BatchScratch};
use fvvha_plant::control::{ControllerOptions, IlcLaw, IlcLawKind};
use fvvha_plant::physics::ode::Method;
use fvvha_plant::physics::sensors::SensorConfig;
use fvvha_plant::{
    AnyController, ClosedLoop, ControllerGains, ControllerKind, CycleSpec, GainSet, LiftSchedule, Params, SimConfig,
};
use std::hint::black_box;

fn closed_loop(
    kind: ControllerKind,
    config: SimConfig,
    params: Params,
    gains: &ControllerGains,
    options: ControllerOptions,
) -> ClosedLoop {
    let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).expect("valid schedule");
    let controller = AnyController::with_options(kind, params, gains, options).expect("valid controller");
    ClosedLoop::new(params, controller, schedule, config).expect("valid loop")
}

fn bench_ticks(c: &mut Criterion) {
    let mut group = c.benchmark_group("closed_loop_tick");
    group.throughput(Throughput::Elements(1));
    let default = SimConfig::default();
    let etd6 = SimConfig { method: Method::EtdRk4, substeps: 6, ..default };
    let rk4x16 = SimConfig { substeps: 16, ..default };
    let ros2 = |substeps| SimConfig { method: Method::Ros2, substeps, ..default };
    let (real, matched) = (Params::default(), ControllerGains::matched());
    let (ideal, printed) = (Params::preset("ideal-valve").expect("shipped valve"), ControllerGains::printed());
    let noisy = SimConfig { sensors: SensorConfig::realistic(), ..default };
    let noise_matched = ControllerGains::shipped(GainSet::NoiseMatched, "default-valve").expect("shipped gains");
    let (paper, v2) = (ControllerOptions::default(), ControllerOptions::v2());
    let norm_optimal = ControllerOptions { ilc_law: IlcLaw::of(IlcLawKind::NormOptimal), ..v2 };
    let v2_ros2 = SimConfig { sensors: SensorConfig::realistic(), ..ros2(2) };
    let cases = [
        ("bif_rk4x8_default", ControllerKind::Bif, default, real, matched, paper),
        ("nobif_rk4x8", ControllerKind::NoBif, default, real, matched, paper),
        ("pid_rk4x8", ControllerKind::Pid, default, real, matched, paper),
        ("bif_ilc_rk4x8", ControllerKind::BifIlc, default, real, matched, paper),
        ("none_rk4x8", ControllerKind::None, default, real, matched, paper),
        ("bif_etd_rk4x6", ControllerKind::Bif, etd6, real, matched, paper),
        ("bif_rk4x16", ControllerKind::Bif, rk4x16, real, matched, paper),
        ("bif_ros2x2", ControllerKind::Bif, ros2(2), real, matched, paper),
        ("bif_ros2x3", ControllerKind::Bif, ros2(3), real, matched, paper),
        ("bif_ros2x4", ControllerKind::Bif, ros2(4), real, matched, paper),
        ("bif_rk4x8_ideal_printed", ControllerKind::Bif, default, ideal, printed, paper),
        ("bif_rk4x8_v2", ControllerKind::Bif, noisy, real, noise_matched, v2),
        ("bif_ros2x2_v2", ControllerKind::Bif, v2_ros2, real, noise_matched, v2),
        ("bif_ilc_rk4x8_v2", ControllerKind::BifIlc, noisy, real, noise_matched, v2),
        ("bif_ilc_ros2x2_v2", ControllerKind::BifIlc, v2_ros2, real, noise_matched, v2),
        ("bif_ilc_norm_optimal_ros2x2_v2", ControllerKind::BifIlc, v2_ros2, real, noise_matched, norm_optimal),
    ];
    for (name, kind, config, params, gains, options) in cases {
        let mut sim = closed_loop(kind, config, params, &gains, options);
        group.bench_function(name, |b| {
            b.iter(|| {
                // Rewind once per cycle so every sample sees the whole lift event.
                if sim.ticks() >= 5000 {
                    sim.reset(0);
                }
                black_box(sim.tick(0.0).expect("finite"))
            })
        });
    }
    group.finish();

    const COPIES: usize = 64;
    let mut group = c.benchmark_group("closed_loop_tick");
    group.throughput(Throughput::Elements(COPIES as u64));
    for (name, config, gains, options) in
        [("bif_ros2x2_batch64", ros2(2), matched, paper), ("bif_ros2x2_v2_batch64", v2_ros2, noise_matched, v2)]
    {
        let mut loops: Vec<ClosedLoop> = (0..COPIES)
            .map(|i| {
                let config = SimConfig { noise_seed: i as u64, ..config };
                let mut sim = closed_loop(ControllerKind::Bif, config, real, &gains, options);
                sim.run(staggered_start(i, COPIES), None).expect("finite");
                sim
            })
            .collect();
        let mut each = loops.clone();
        let (residuals, active, mut reports) = ([0.0; COPIES], [true; COPIES], vec![None; COPIES]);
        let mut scratch = BatchScratch::default();
        group.bench_function(name, |b| {
            b.iter(|| black_box(tick_batch(&mut loops, &residuals, &active, &mut reports, &mut scratch)));
        });
        // The same on SSE2 lanes only, two per instruction (where the
        // processor has AVX, the line above takes four).
        group.bench_function(format!("{name}_sse2"), |b| {
            set_avx(false);
            b.iter(|| black_box(tick_batch(&mut loops, &residuals, &active, &mut reports, &mut scratch)));
            set_avx(true);
        });
        group.bench_function(name.replace("batch", "each"), |b| {
            b.iter(|| {
                for sim in each.iter_mut() {
                    black_box(sim.tick(0.0).expect("finite"));
                }
            })
        });
    }
    group.finish();
}

/// Ticks to run copy `i` of `copies` before timing: their phases spread over a 1200 r/min cycle.
fn staggered_start(i: usize, copies: usize) -> u64 {
    (5000 * i / copies) as u64
}

criterion_group!(benches, bench_ticks);
criterion_main!(benches);
