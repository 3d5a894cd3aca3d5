//! Small-signal stability of the closed loop: the discrete-time
//! linearization of one 20 us control tick (plant eqs. 1-17 and 22, valve lag
//! and dead band, the controllers' estimator, observer eq. 23, backstepping
//! eqs. 24-54) at an operating point of a cycle, and its eigenvalues.
//!
//! - [`pack_state`] / [`unpack_state`] turn the complete dynamic state of a
//!   [`ClosedLoop`](crate::ClosedLoop) into one vector x and back
//!   ([`state_layout`] names the entries and gives their perturbation steps).
//! - [`linearize_tick`] differentiates x_k -> x_{k+1} of the small-signal
//!   loop by central differences into a [`Linearization`]; its spectral
//!   radius below 1 means small deviations decay from tick to tick with the
//!   loop frozen at that state.
//! - [`case_loop`] builds the case-1 loop of the paper's controllers,
//!   [`case_loop_with`] that of controllers with an estimator and the seat
//!   logic ([`ControllerOptions`](crate::control::ControllerOptions), e.g.
//!   the `-v2` ones); [`operating_points`] snapshots a loop at the
//!   [`CyclePoint`]s of a case-1 cycle; [`with_gains`] puts the BIF or noBIF
//!   gains of a [`ControllerGains`](crate::ControllerGains) into a snapshot.
//!
//! # Estimator and sensors
//!
//! The estimator's states (`model`: P_B^ and P_D^; `lowpass`: its filtered
//! channels) are part of x like the observer's. The sensors stay ideal, also
//! for the `-v2` options, whose environments read noisy sensors: noise is an
//! input of the loop, added to the readings, not a state (x and the tick map
//! are those of the noise-free loop), and quantization would make the tick
//! piecewise constant (no Jacobian at all).
//! What the estimator does against noise is measured by simulation (the
//! `noise` example), not here.
//!
//! # Small-signal loop, saturations removed
//!
//! The Jacobian is that of the loop with the spool stops removed
//! ([`without_stops`]): the spool limit x_v'max, which every clamp of the
//! loop reads (the opening clamp of the backstepping law, the command clamps
//! of the controllers and of the closed loop, the valve's stops), is raised
//! from 10 to [`UNSATURATED_SPOOL_LIMIT`] in both the plant's and the
//! controller's parameters, and the snapshot's state is put into that loop.
//! With the stops in place, gains too high for the valve (the printed ones on
//! a lagging valve) ask for commands far beyond +-10 valve units at every point;
//! the clamp has zero slope, and the Jacobian would show the open loop, which
//! says nothing about the gains. Without the stops it shows the feedback the
//! gains would apply to a small deviation. [`Linearization::saturated`]
//! still tells whether the real loop was clamped on that tick: where it is,
//! the real loop does not follow its small-signal one.
//!
//! # Where the operating point comes from
//!
//! The state is taken from a trajectory that tracks, not from a run of the
//! controller under test (which, with gains too high for the valve, chatters
//! between the stops). [`operating_points`] runs whatever loop it is given
//! (in practice BIF with the gains matched to the valve), and [`with_gains`]
//! then puts the gains under test into the snapshot's controller before
//! linearizing: plant, valve, observer, e_f and the measured delay are those
//! of the tracking trajectory, the feedback is that of the gains under test.
//!
//! # Reading the spectral radius
//!
//! The radius is that of the loop frozen at one state; it describes the
//! growth or decay of small deviations over the next ticks, not a proof of
//! stability of the time-varying loop. With BIF, e_f (eq. 45) integrates the
//! difference of the measured opening and the one the last command asked
//! for, which one tick changes only by the valve's lag: it is nearly a pure
//! integrator, its eigenvalue lies within about 1e-4 of 1 and sets the
//! radius whenever the other modes are stable (e_f is reset every cycle), so
//! BIF counts as stable at a point when no eigenvalue lies outside
//! 1 + 1e-6. While the spool is inside the dead band (eq. 13) the opening
//! does not depend on the command and the loop is open at that tick.

mod linearize;
mod operating;
mod state;

#[cfg(test)]
mod tests;

pub use linearize::{linearize_tick, linearize_tick_with_step, without_stops, Linearization, UNSATURATED_SPOOL_LIMIT};
pub use nalgebra::Complex;
pub use operating::{
    case_loop, case_loop_with, operating_points, with_gains, CyclePoint, CASE_CYCLE, CASE_MAX_LIFT, CASE_RPM,
};
pub use state::{pack_state, state_layout, unpack_state, StateEntry};
