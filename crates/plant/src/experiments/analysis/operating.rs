//! Operating points on a cycle of the paper's case 1 (1200 r/min, 12 mm),
//! and the controller under test put into a snapshot there.

use crate::closed_loop::sim::{ClosedLoop, SimConfig};
use crate::control::{AnyController, ControllerGains, ControllerKind, ControllerOptions};
use crate::error::{Error, Result};
use crate::physics::params::Params;
use crate::reference::{deg_per_second, CycleSpec, LiftSchedule};

/// Engine speed of the operating-point cycle \[r/min\] (paper case 1).
pub const CASE_RPM: f64 = 1200.0;
/// Maximum lift of the operating-point cycle \[m\] (paper case 1).
pub const CASE_MAX_LIFT: f64 = 0.012;
/// The engine cycle the operating points are taken from (0-based): the
/// second, the first one run with a measured delay tau (eqs. 18-20).
pub const CASE_CYCLE: u64 = 1;

/// Where in the cycle an operating point lies, by the untuned reference x_1d.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CyclePoint {
    /// x_1d rising through half its maximum lift.
    Opening,
    /// x_1d at maximum lift, in the middle of the open plateau.
    Top,
    /// x_1d falling through half its maximum lift.
    Closing,
}

impl CyclePoint {
    /// The three points in cycle order.
    pub const ALL: [Self; 3] = [Self::Opening, Self::Top, Self::Closing];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Opening => "opening",
            Self::Top => "top",
            Self::Closing => "closing",
        }
    }

    /// Crank angle of the point in a cycle of `spec` \[deg CA from cycle start\].
    pub fn crank_angle(self, spec: &CycleSpec) -> f64 {
        let (up, down) = spec.half_lift_angles();
        match self {
            Self::Opening => up,
            Self::Top => spec.open_angle_deg + 0.5 * spec.duration_deg,
            Self::Closing => down,
        }
    }
}

/// The closed loop of case 1 (steady 1200 r/min, 12 mm cycles, default
/// simulation settings: RK4, ideal sensors) on plant `params`, with
/// controller `kind` of `gains` on the same parameters as nominal, reading
/// the sensors as they are (the paper's controller).
pub fn case_loop(params: Params, kind: ControllerKind, gains: &ControllerGains) -> Result<ClosedLoop> {
    case_loop_with(params, kind, gains, ControllerOptions::default())
}

/// As [`case_loop`], with the estimator and the seat logic of `options`
/// (e.g. [`ControllerOptions::v2`]). The sensors stay ideal: their noise is
/// an input of the loop, not a state, and the linearization needs a
/// deterministic tick (module doc of [`crate::experiments::analysis`]).
pub fn case_loop_with(
    params: Params,
    kind: ControllerKind,
    gains: &ControllerGains,
    options: ControllerOptions,
) -> Result<ClosedLoop> {
    let schedule = LiftSchedule::steady(CycleSpec::paper(CASE_RPM, CASE_MAX_LIFT))?;
    let controller = AnyController::with_options(kind, params, gains, options)?;
    ClosedLoop::new(params, controller, schedule, SimConfig::default())
}

/// Runs a clone of `trajectory` to the three [`CyclePoint`]s of engine
/// cycle [`CASE_CYCLE`] and returns a snapshot at each, at the tick nearest
/// the point's time. `trajectory` must not be past the first point.
pub fn operating_points(trajectory: &ClosedLoop) -> Result<[(CyclePoint, ClosedLoop); 3]> {
    let schedule = trajectory.schedule();
    let start = schedule.cycle_start(CASE_CYCLE);
    let spec = schedule.cycle_at(start).spec;
    let dt = trajectory.params().control_period();
    let mut sim = trajectory.clone();
    let mut snapshot = |point: CyclePoint| -> Result<(CyclePoint, ClosedLoop)> {
        let time = start + point.crank_angle(&spec) / deg_per_second(spec.rpm);
        let tick = (time / dt).round() as u64;
        if tick < sim.ticks() {
            return Err(Error::InvalidInput {
                name: "trajectory time",
                value: sim.time(),
                allowed: "at or before the first operating point".into(),
            });
        }
        sim.run(tick - sim.ticks(), None)?;
        Ok((point, sim.clone()))
    };
    Ok([snapshot(CyclePoint::Opening)?, snapshot(CyclePoint::Top)?, snapshot(CyclePoint::Closing)?])
}

/// A copy of `snapshot` whose backstepping controller is `kind` (BIF or
/// noBIF) with its gains from `gains` (`gains.bif` or `gains.nobif`);
/// plant, valve, observer, estimator, e_f and measured delay stay as they
/// were, and so do the estimator kind and the seat logic the snapshot was
/// built with ([`case_loop_with`]): the gains under test read through the
/// same estimator as the trajectory. Errors if `kind` is not BIF or noBIF
/// or the snapshot's controller is not backstepping.
pub fn with_gains(snapshot: &ClosedLoop, kind: ControllerKind, gains: &ControllerGains) -> Result<ClosedLoop> {
    let (backstepping_gains, integral_flow) = match kind {
        ControllerKind::Bif => (gains.bif, true),
        ControllerKind::NoBif => (gains.nobif, false),
        _ => {
            return Err(Error::Unsupported {
                operation: "with_gains",
                reason: "gains can be swapped in for BIF and noBIF only".into(),
            })
        }
    };
    let mut sim = snapshot.clone();
    let controller = sim.controller_mut().as_backstepping_mut().ok_or(Error::Unsupported {
        operation: "with_gains",
        reason: "replacing gains needs a backstepping controller".into(),
    })?;
    controller.set_gains(backstepping_gains)?;
    controller.set_integral_flow(integral_flow);
    Ok(sim)
}
