//! A closed-loop tick does not touch the heap.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use fvvha_plant::physics::sensors::{Channel, SensorConfig};
use fvvha_plant::{
    AnyController, ClosedLoop, ControllerGains, ControllerKind, CycleSpec, LiftSchedule, Params, SimConfig, Trajectory,
};

/// Counts the allocations of this thread only: the test harness allocates on
/// its own threads meanwhile.
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn ticks_and_recording_into_reserved_capacity_allocate_nothing() {
    let p = Params::default();
    let schedule = LiftSchedule::new(vec![CycleSpec::paper(1200.0, 0.012), CycleSpec::paper(1200.0, 0.008)]).unwrap();
    let sensors = SensorConfig { lift: Channel { noise_std: 1e-6, quantum: 1e-6 }, ..SensorConfig::default() };
    for kind in [ControllerKind::Bif, ControllerKind::NoBif, ControllerKind::Pid] {
        let controller = AnyController::new(kind, p, &ControllerGains::matched()).unwrap();
        let mut sim =
            ClosedLoop::new(p, controller, schedule.clone(), SimConfig { sensors, ..SimConfig::default() }).unwrap();
        let mut trajectory = Trajectory::with_capacity(12_000, 1);
        let before = allocations();
        for _ in 0..12_000 {
            let report = sim.tick(0.1).unwrap();
            trajectory.record(&report);
        }
        assert_eq!(allocations() - before, 0, "{kind:?} allocated while ticking");
        assert_eq!(trajectory.len(), 12_000);
    }
}

#[test]
fn a_policy_acting_in_the_task_allocates_nothing() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../agents/results/residual/policy.safetensors");
    let mut policy = fvvha_plant::Policy::load(path).unwrap();
    let observation = vec![0.1f32; policy.obs_dim()];
    let mut learned = fvvha_plant::Learned::new(policy.clone(), policy.task_config().clone()).unwrap();
    learned.reset(Some(1)).unwrap();
    let mut trajectory = Trajectory::with_capacity(5_000, 1);
    let before = allocations();
    let action = policy.act(&observation).unwrap()[0];
    for _ in 0..400 {
        // Steps without a completed cycle or an end: those return their metrics or message.
        let outcome = learned.step(Some(&mut trajectory)).unwrap();
        assert!(outcome.completed_cycle.is_none() && outcome.terminated.is_none());
    }
    assert_eq!(allocations() - before, 0, "the policy or its task allocated");
    assert!(action.is_finite() && trajectory.len() == 4_000);
}
