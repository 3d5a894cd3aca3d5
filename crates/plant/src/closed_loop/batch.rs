//! Many closed loops ticked together: each loop's readings, controller and
//! valve as in [`ClosedLoop::tick`], and their plants' substeps side by side.
//! Where several loops integrate a whole substep of the full plant by the
//! same method, the Rosenbrock method or RK4, four at a time share each SIMD
//! instruction: their states, spool samples and constants are gathered into
//! lanes (structure of arrays, `ModelLanes`), stepped by the same
//! [`ros2::step`] or [`rk4::step`] on [`F64x4`], and scattered back. The
//! held-valve substeps, substeps split at a spool stop or dead-band edge, the
//! seat contact and the other methods take the single-loop path. Every lane
//! computes the bits its loop computes alone, so a loop's trajectory does not
//! depend on the batch.

use std::sync::atomic::{AtomicBool, Ordering::Relaxed};

use crate::closed_loop::sim::{ClosedLoop, Pieces, Substep, TickProgress, TickReport, TickStart};
use crate::control::Controller;
use crate::error::Result;

#[cfg(target_arch = "x86_64")]
use crate::physics::lanes::avx::Avx4;
use crate::physics::lanes::{F64x4, Lane, LANES};
use crate::physics::ode::{rk4, ros2, Method};
use crate::physics::plant::{Coefficients, ModelLanes, PlantOverSubstep, PlantState, SpoolOverSubstep, STATE_DIM};

/// What [`tick_batch`] keeps per loop during a tick, reused from call to
/// call: it grows to the batch's size once, so a tick allocates nothing.
#[derive(Default)]
pub struct BatchScratch {
    started: Vec<Option<TickStart>>,
    progress: Vec<TickProgress>,
    /// The substeps to integrate on lanes, one queue per method of [`LANE_METHODS`].
    queues: [Vec<(usize, Pieces)>; 2],
    /// Per queue, the plants' constants gathered for each group of lanes in
    /// this tick, with the loops they came from: a group of the same loops
    /// in the next substep reuses them (a loop's plant changes only between ticks).
    gathered: [Vec<([usize; LANES], ModelLanes)>; 2],
}

/// The fewest loops a group of lanes takes: a group's step costs about 2.8
/// single steps (callgrind, whole RK4 substeps), so one or two loops step
/// faster alone than with spare lanes repeating their work.
const MIN_ON_LANES: usize = 3;

/// The methods whose whole substeps go on lanes.
const LANE_METHODS: [Method; 2] = [Method::Ros2, Method::Rk4];

/// Ticks every loop `loops[i]` with `active[i]` once, with `residuals[i]`
/// added to its command, and writes its report to `reports[i]` (None where
/// inactive). Same result, bit for bit, as `loops[i].tick(residuals[i])`.
/// Returns how many loop-substeps were integrated on lanes.
///
/// # Panics
/// If `residuals`, `active` or `reports` is shorter than `loops`.
pub fn tick_batch<C: Controller, T: AsMut<ClosedLoop<C>> + AsRef<ClosedLoop<C>>>(
    loops: &mut [T],
    residuals: &[f64],
    active: &[bool],
    reports: &mut [Option<Result<TickReport>>],
    scratch: &mut BatchScratch,
) -> usize {
    let n = loops.len();
    assert!(residuals.len() >= n && active.len() >= n && reports.len() >= n, "one residual, flag and report per loop");
    let BatchScratch { started, progress, queues, gathered } = scratch;
    started.resize(n, None);
    progress.resize_with(n, TickProgress::default);
    for queue in queues.iter_mut() {
        queue.resize(n, (0, Pieces::default()));
    }
    for groups in gathered.iter_mut() {
        groups.clear();
    }
    for i in 0..n {
        (started[i], reports[i]) = (None, None);
        if !active[i] {
            continue;
        }
        match loops[i].as_mut().begin_tick(residuals[i]) {
            Ok((start, fresh)) => (started[i], progress[i]) = (Some(start), fresh),
            Err(e) => reports[i] = Some(Err(e)),
        }
    }
    let substeps = (0..n).filter(|&i| started[i].is_some()).map(|i| loops[i].as_ref().config().substeps).max();
    let mut on_lanes = 0;
    for substep in 0..substeps.unwrap_or(0) {
        let mut queued = [0; LANE_METHODS.len()];
        for i in (0..n).filter(|&i| started[i].is_some()) {
            let closed_loop = loops[i].as_mut();
            if substep >= closed_loop.config().substeps {
                continue;
            }
            let on_lanes = LANE_METHODS.iter().position(|&m| m == closed_loop.config().method);
            match (closed_loop.prepare_substep(&mut progress[i]), on_lanes) {
                (Substep::Done(after), _) => closed_loop.complete_substep(after, &mut progress[i]),
                (Substep::Integrate(pieces), Some(slot)) if pieces.is_whole() => {
                    queues[slot][queued[slot]] = (i, pieces);
                    queued[slot] += 1;
                }
                (Substep::Integrate(pieces), _) => step_alone(closed_loop, &pieces, &mut progress[i]),
            }
        }
        for slot in 0..LANE_METHODS.len() {
            for (g, group) in queues[slot][..queued[slot]].chunks(LANES).enumerate() {
                if group.len() < MIN_ON_LANES {
                    for &(i, pieces) in group {
                        step_alone(loops[i].as_mut(), &pieces, &mut progress[i]);
                    }
                    continue;
                }
                let members: [usize; LANES] = std::array::from_fn(|k| group[k.min(group.len() - 1)].0);
                if gathered[slot].get(g).is_none_or(|&(cached, _)| cached != members) {
                    let coefficients = ModelLanes::gather(members.map(|i| &loops[i].as_ref().model));
                    gathered[slot].truncate(g);
                    gathered[slot].push((members, coefficients));
                }
                integrate_on_lanes(loops, group, LANE_METHODS[slot], &gathered[slot][g].1, progress);
            }
            let short = queued[slot] % LANES;
            on_lanes += queued[slot] - if short < MIN_ON_LANES { short } else { 0 };
        }
    }
    for i in 0..n {
        if let Some(start) = started[i] {
            reports[i] = Some(loops[i].as_mut().finish_tick(start, &progress[i]));
        }
    }
    on_lanes
}

/// One loop's substep integrated by the single-loop path.
fn step_alone<C: Controller>(closed_loop: &mut ClosedLoop<C>, pieces: &Pieces, progress: &mut TickProgress) {
    let after = closed_loop.integrate_pieces(pieces, progress);
    closed_loop.complete_substep(after, progress);
}

/// A loop is its own owner, for [`tick_batch`] on a slice of loops.
impl<C: Controller> AsMut<ClosedLoop<C>> for ClosedLoop<C> {
    fn as_mut(&mut self) -> &mut Self {
        self
    }
}

impl<C: Controller> AsRef<ClosedLoop<C>> for ClosedLoop<C> {
    fn as_ref(&self) -> &Self {
        self
    }
}

/// One whole substep of the full plant by `method` (ROS2 or RK4, the loops'
/// own) for each loop of `group` (up to [`LANES`]; a short group fills its
/// spare lanes with its last loop, whose copies are discarded), whose
/// plants' constants are `coefficients`, then each loop's seat contact and stops.
#[inline(never)]
fn integrate_on_lanes<C: Controller, T: AsMut<ClosedLoop<C>> + AsRef<ClosedLoop<C>>>(
    loops: &mut [T],
    group: &[(usize, Pieces)],
    method: Method,
    coefficients: &ModelLanes,
    progress: &mut [TickProgress],
) {
    let lane = |k: usize| group[k.min(group.len() - 1)];
    let loop_of = |k: usize| loops[lane(k).0].as_ref();
    let across = |value: &dyn Fn(usize) -> f64| F64x4::from_array(std::array::from_fn(value));
    let h = across(&|k| loop_of(k).substep_length());
    let motion = SpoolOverSubstep::gather(std::array::from_fn(|k| lane(k).1.motion));
    let x: [F64x4; STATE_DIM] = std::array::from_fn(|j| across(&|k| loop_of(k).state.to_array()[j]));
    let next = step_on_lanes(method, coefficients, motion, &x, h).map(F64x4::to_array);
    for (k, &(i, pieces)) in group.iter().enumerate() {
        let closed_loop = loops[i].as_mut();
        let h = closed_loop.substep_length();
        let before = closed_loop.state.to_array();
        let ode = PlantOverSubstep::new(&closed_loop.model, pieces.motion);
        let end = closed_loop.settle_piece(&ode, 0.0, &before, h, next.map(|values| values[k]), &mut progress[i]);
        closed_loop.complete_substep(PlantState::from_array(&end), &mut progress[i]);
    }
}

/// ROS2 or RK4 over one whole substep of the plants on lanes. Where the
/// processor has AVX (and [`set_avx`] has not turned it off), four lanes per
/// instruction ([`Avx4`]) instead of two (the default x86-64 build has SSE2
/// only); the results are the same bits either way (IEEE operations, no
/// fused multiply-add).
#[inline(never)]
fn step_on_lanes(
    method: Method,
    coefficients: &ModelLanes,
    motion: SpoolOverSubstep<F64x4>,
    x: &[F64x4; STATE_DIM],
    h: F64x4,
) -> [F64x4; STATE_DIM] {
    #[cfg(target_arch = "x86_64")]
    if AVX.load(Relaxed) && std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the processor has AVX, the only feature the function enables.
        return unsafe { step_with_avx(method, coefficients, motion, x, h) };
    }
    lanes_step(method, coefficients, motion, x, h)
}

/// Whether the lanes may take the AVX path where the processor has it.
static AVX: AtomicBool = AtomicBool::new(true);

/// Lets the batched tick step its lanes with AVX where the processor has
/// it (`true`, the default) or keeps them on SSE2 (`false`). The results are
/// the same bits either way; this exists to measure and test the two paths.
pub fn set_avx(enabled: bool) {
    AVX.store(enabled, Relaxed);
}

#[inline(always)]
fn lanes_step<L: Lane, C: Coefficients<L>>(
    method: Method,
    coefficients: &C,
    motion: SpoolOverSubstep<L>,
    x: &[L; STATE_DIM],
    h: L,
) -> [L; STATE_DIM] {
    let plants = PlantOverSubstep::new(coefficients, motion);
    let t0 = L::splat(0.0);
    if method == Method::Rk4 {
        rk4::step(&plants, t0, x, h)
    } else {
        ros2::step(&plants, t0, x, h)
    }
}

/// [`lanes_step`] on [`Avx4`], compiled for AVX: its lanes are gathered
/// into AVX registers, stepped four per instruction and handed back.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn step_with_avx(
    method: Method,
    coefficients: &ModelLanes,
    motion: SpoolOverSubstep<F64x4>,
    x: &[F64x4; STATE_DIM],
    h: F64x4,
) -> [F64x4; STATE_DIM] {
    let coefficients = coefficients.map(Avx4::from_lanes);
    let x = x.map(Avx4::from_lanes);
    let next = lanes_step(method, &coefficients, motion.map(Avx4::from_lanes), &x, Avx4::from_lanes(h));
    next.map(Avx4::to_lanes)
}
