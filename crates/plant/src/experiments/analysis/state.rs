//! The complete dynamic state of a [`ClosedLoop`] as one vector x_k: what one
//! tick maps to x_{k+1}, with a name and a finite-difference perturbation
//! scale for every entry.
//!
//! Order of the entries:
//! - plant (eq. 21): lift, velocity, P_B, P_C, P_D, bristle;
//! - proportional valve: the commands waiting out the dead time, oldest
//!   (released by the next tick) first, then the command the spool is moving
//!   towards, spool position and spool velocity;
//! - controller, backstepping: the observer of eq. (23) (x1^, x2^, x6^, the
//!   model acceleration, P_C^, x7^ = d_4^), the estimator's states, the
//!   integral flow error e_f of eq. (45) when the integral-flow term is on
//!   (BIF), and the last applied command (BIF+ILC: those of its BIF; the
//!   learned feed-forward table changes only between cycles); PID: integral,
//!   filtered derivative, previous error, the estimator's states; no
//!   baseline: nothing;
//! - the estimator's states in either controller
//!   ([`crate::control::Estimator`]): `model`: P_B^, P_D^ (`estimator.p_b`,
//!   `estimator.p_d`; the lift, P_C and spool it stores are overwritten by
//!   every tick's readings, so they are no state); `lowpass`: lift, P_B,
//!   P_C, P_D, spool, for PID (which filters the lift alone) the lift only;
//!   `measured`: none.
//!
//! Operating points lie after the first tick, where the estimator holds an
//! estimate. Before it there is none: the entries pack as what the first
//! tick starts from (`model`: P_l, the valve at rest; `lowpass`: the
//! readings of ideal sensors) and stay absent on unpacking, as PID's
//! previous error does, so the layout does not change with the first tick.
//!
//! What changes only between cycles (the measured delay tau of eqs. 18-20,
//! the half-lift crossings it is measured from) and what does not feed back
//! (metrics, time, the noise stream) is not part of x, nor is the state of
//! BIF's and noBIF's seat logic: flags and times that act only while the
//! reference rests at lift 0 and are cleared while it moves, as it does at
//! every operating point.

use nalgebra::DVector;

use crate::closed_loop::sim::ClosedLoop;
use crate::control::{AnyController, BifIlc, Estimator, EstimatorKind};
use crate::error::{Error, Result};
use crate::physics::sensors::Readings;

/// One entry of the packed state.
#[derive(Debug, Clone, PartialEq)]
pub struct StateEntry {
    /// What the entry is, e.g. `plant.lift` or `valve.pending[3]` (0 = oldest).
    pub name: String,
    /// Central-difference step for this entry, in its own unit.
    pub scale: f64,
}

// Perturbation scales: about 1e-7 of a typical excursion, far above rounding
// of the values themselves and small against the curvature of the model.
/// Lift \[m\].
const LIFT: f64 = 1e-7;
/// Engine-valve velocity \[m/s\].
const VELOCITY: f64 = 1e-5;
/// Pressures \[Pa\].
const PRESSURE: f64 = 1e2;
/// LuGre bristle deflection \[m\] (its range is alpha_0 + alpha_1 = 75 um).
const BRISTLE: f64 = 1e-9;
/// Acceleration \[m/s^2\].
const ACCELERATION: f64 = 1e-2;
/// Valve commands and spool position \[valve units\].
const OPENING: f64 = 1e-5;
/// Spool velocity \[valve units/s\]: OPENING times a spool bandwidth of ~1e3 rad/s.
const SPOOL_VELOCITY: f64 = 1e-2;
/// Matched disturbance x7^ = d_4^ \[Pa/s\] (it reaches ~1e8 Pa/s); moves P_C^ by 0.2 Pa per tick.
const DISTURBANCE: f64 = 1e4;
/// Integral flow error e_f \[cm^3\].
const FLOW_ERROR: f64 = 1e-6;
/// PID lift-error integral \[m s\].
const ERROR_INTEGRAL: f64 = 1e-9;

/// A channel of the estimate: its entry name, scale and field.
type Channel = (&'static str, f64, fn(&mut Readings) -> &mut f64);

/// What `lowpass` filters, in the order of the module doc; PID filters the
/// first (the lift) alone.
const LOWPASS_CHANNELS: [Channel; 5] = [
    ("estimator.lift", LIFT, |r| &mut r.lift),
    ("estimator.p_b", PRESSURE, |r| &mut r.p_b),
    ("estimator.p_c", PRESSURE, |r| &mut r.p_c),
    ("estimator.p_d", PRESSURE, |r| &mut r.p_d),
    ("estimator.spool", OPENING, |r| &mut r.spool),
];
/// What `model` integrates (the other channels it passes on as read).
const MODEL_CHANNELS: [Channel; 2] =
    [("estimator.p_b", PRESSURE, |r| &mut r.p_b), ("estimator.p_d", PRESSURE, |r| &mut r.p_d)];

/// Visits every state entry of `sim` in the order of the module doc: its
/// name, index within a named array, scale and a mutable reference.
fn visit(sim: &mut ClosedLoop, f: &mut impl FnMut(&'static str, Option<usize>, f64, &mut f64)) {
    let s = &mut sim.state;
    f("plant.lift", None, LIFT, &mut s.lift);
    f("plant.velocity", None, VELOCITY, &mut s.velocity);
    f("plant.p_b", None, PRESSURE, &mut s.p_b);
    f("plant.p_c", None, PRESSURE, &mut s.p_c);
    f("plant.p_d", None, PRESSURE, &mut s.p_d);
    f("plant.bristle", None, BRISTLE, &mut s.bristle);

    let v = &mut sim.valve;
    let n = v.pending.len();
    for i in 0..n {
        f("valve.pending", Some(i), OPENING, &mut v.pending[(v.next + i) % n]);
    }
    f("valve.active_command", None, OPENING, &mut v.active_command);
    f("valve.spool", None, OPENING, &mut v.spool);
    f("valve.spool_velocity", None, SPOOL_VELOCITY, &mut v.spool_velocity);

    // What ideal sensors read at this state: where a first tick's `lowpass` estimate starts.
    let s = &sim.state;
    let readings = Readings { lift: s.lift, p_b: s.p_b, p_c: s.p_c, p_d: s.p_d, spool: sim.valve.spool };
    match sim.controller_mut() {
        AnyController::Backstepping(b) | AnyController::BifIlc(BifIlc { bif: b, .. }) => {
            let o = &mut b.observer;
            f("observer.lift", None, LIFT, &mut o.lift);
            f("observer.velocity", None, VELOCITY, &mut o.velocity);
            f("observer.bristle", None, BRISTLE, &mut o.bristle);
            f("observer.acceleration", None, ACCELERATION, &mut o.acceleration);
            f("observer.p_c", None, PRESSURE, &mut o.p_c);
            f("observer.matched_disturbance", None, DISTURBANCE, &mut o.matched_disturbance);
            let p_l = b.nominal().p_l;
            visit_estimator(&mut b.estimator, false, readings, p_l, f);
            if b.config().integral_flow {
                f("backstepping.integral_flow_error", None, FLOW_ERROR, &mut b.integral_flow_error);
            }
            f("backstepping.previous_command", None, OPENING, &mut b.previous_command);
        }
        AnyController::Pid(p) => {
            f("pid.integral", None, ERROR_INTEGRAL, &mut p.integral);
            f("pid.derivative", None, VELOCITY, &mut p.derivative);
            // Before the first tick there is no previous error: it packs as
            // 0 and stays absent on unpacking.
            let mut previous = p.previous_error.unwrap_or(0.0);
            f("pid.previous_error", None, LIFT, &mut previous);
            if p.previous_error.is_some() {
                p.previous_error = Some(previous);
            }
            visit_estimator(&mut p.estimator, true, readings, p.nominal.p_l, f);
        }
        AnyController::None => {}
    }
}

/// Visits the states of `estimator` (module doc; `lift_only` for PID's,
/// whose `lowpass` filters the lift alone and whose `model` passes the lift
/// through). Before the first tick there is no estimate: the entries pack
/// as what that tick starts from (`readings`; `model`: P_B^ = P_D^ = `p_l`,
/// as [`Estimator::update`] does) and stay absent on unpacking.
fn visit_estimator(
    estimator: &mut Estimator,
    lift_only: bool,
    readings: Readings,
    p_l: f64,
    f: &mut impl FnMut(&'static str, Option<usize>, f64, &mut f64),
) {
    let (channels, start): (&[Channel], Readings) = match (estimator.config().kind, lift_only) {
        (EstimatorKind::Measured, _) | (EstimatorKind::Model, true) => return,
        (EstimatorKind::Lowpass, true) => (&LOWPASS_CHANNELS[..1], readings),
        (EstimatorKind::Lowpass, false) => (&LOWPASS_CHANNELS, readings),
        (EstimatorKind::Model, false) => (&MODEL_CHANNELS, Readings { p_b: p_l, p_d: p_l, ..readings }),
    };
    let mut estimate = estimator.estimate.unwrap_or(start);
    for (name, scale, field) in channels {
        f(name, None, *scale, field(&mut estimate));
    }
    if estimator.estimate.is_some() {
        estimator.estimate = Some(estimate);
    }
}

/// Names and perturbation scales of the entries of [`pack_state`]`(sim)`.
pub fn state_layout(sim: &ClosedLoop) -> Vec<StateEntry> {
    let mut entries = Vec::new();
    visit(&mut sim.clone(), &mut |name, index, scale, _| {
        let name = match index {
            Some(i) => format!("{name}[{i}]"),
            None => name.to_string(),
        };
        entries.push(StateEntry { name, scale });
    });
    entries
}

/// The complete dynamic state of `sim` as one vector (order: module doc).
pub fn pack_state(sim: &ClosedLoop) -> DVector<f64> {
    let mut values = Vec::new();
    visit(&mut sim.clone(), &mut |_, _, _, value| values.push(*value));
    DVector::from_vec(values)
}

/// Sets the dynamic state of `sim` from `x` (the layout of [`pack_state`]);
/// everything else (time, parameters, gains, measured delay) is kept.
pub fn unpack_state(sim: &mut ClosedLoop, x: &DVector<f64>) -> Result<()> {
    let dim = state_layout(sim).len();
    if x.len() != dim {
        return Err(Error::InvalidInput {
            name: "state vector length",
            value: x.len() as f64,
            allowed: "the length of the closed loop's state layout".into(),
        });
    }
    let mut next = 0;
    visit(sim, &mut |_, _, _, value| {
        *value = x[next];
        next += 1;
    });
    Ok(())
}
