//! The plant over one integration substep: the spool's opening in time,
//! the smooth pieces between its kinks, the held-valve shortcut on the seat,
//! the right-hand side and Jacobian the integrators see, and the stops.

use super::equations::{self, Coefficients};
use super::model::Model;
use super::state::{PlantState, STATE_DIM};
use crate::physics::lanes::{F64x4, Lane, LANES};
use crate::physics::ode::{Arrow, Method, OdeSystem};
use crate::physics::params::Params;
use crate::physics::valve::dead_band_lanes;

/// The spool's free motion over one integration substep, given at the
/// substep's start, middle and end (exact samples of the linear spool
/// dynamics) and interpolated quadratically in between: of one plant, or of
/// several on lanes.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct SpoolOverSubstep<L = f64> {
    t0: L,
    inv_h: L,
    /// Coefficients (A, B, C) of the spool interpolant A s^2 + B s + C, s = (t - t0)/h.
    spool: (L, L, L),
}

impl<L: Lane> SpoolOverSubstep<L> {
    /// The substep \[t0, t0 + h\] with the free spool position at its start,
    /// middle and end.
    #[inline]
    pub(crate) fn new(t0: L, h: L, spool: [L; 3]) -> Self {
        let [a, m, b] = spool;
        Self { t0, inv_h: L::splat(1.0) / h, spool: (a * 2.0 - m * 4.0 + b * 2.0, -a * 3.0 + m * 4.0 - b, a) }
    }
}

impl<L: Copy> SpoolOverSubstep<L> {
    /// The same motion in another lane type.
    #[inline(always)]
    pub(crate) fn map<M>(self, f: impl Fn(L) -> M) -> SpoolOverSubstep<M> {
        let (a, b, c) = self.spool;
        SpoolOverSubstep { t0: f(self.t0), inv_h: f(self.inv_h), spool: (f(a), f(b), f(c)) }
    }
}

impl SpoolOverSubstep<F64x4> {
    /// The motions of [`LANES`] substeps, lane i from `motions[i]`.
    #[inline]
    pub(crate) fn gather(motions: [SpoolOverSubstep; LANES]) -> Self {
        let lanes = |part: fn(&SpoolOverSubstep) -> f64| F64x4::from_array(motions.map(|m| part(&m)));
        Self {
            t0: lanes(|m| m.t0),
            inv_h: lanes(|m| m.inv_h),
            spool: (lanes(|m| m.spool.0), lanes(|m| m.spool.1), lanes(|m| m.spool.2)),
        }
    }
}

/// The plant over one integration substep: its spool's motion, held at the
/// spool stops and passed through the dead band (eq. 13) to give the real
/// opening. Of one plant, or of several on lanes (`C` = [`super::ModelLanes`]).
pub(crate) struct PlantOverSubstep<'a, C = Model, L = f64> {
    model: &'a C,
    motion: SpoolOverSubstep<L>,
}

/// Most split points a substep can have: two roots at each of four levels.
pub(crate) const MAX_PIECE_BOUNDS: usize = 10;

impl<'a, C: Coefficients<L>, L: Lane> PlantOverSubstep<'a, C, L> {
    /// The plant `model` over the substep of `motion`.
    #[inline(always)]
    pub(crate) fn new(model: &'a C, motion: SpoolOverSubstep<L>) -> Self {
        Self { model, motion }
    }

    #[inline(always)]
    fn opening_at(&self, t: L) -> L {
        self.opening_and_rate_at(t).0
    }

    /// The real opening and its rate dx_v/dt at `t` (0 at a stop or inside
    /// the dead band, where the opening does not follow the spool).
    #[inline(always)]
    fn opening_and_rate_at(&self, t: L) -> (L, L) {
        let SpoolOverSubstep { t0, inv_h, spool: (qa, qb, qc) } = self.motion;
        let m = self.model;
        let s = (t - t0) * inv_h;
        let limit = m.spool_limit();
        let spool = (qa * s + qb) * s + qc;
        let opening = dead_band_lanes(spool.clamp(-limit, limit), m.dead_band_pos(), m.dead_band_neg());
        let moving = L::both(
            spool.abs().lt(limit),
            #[inline(always)]
            || !opening.eq(L::splat(0.0)),
        );
        (opening, L::select(moving, (qa * 2.0 * s + qb) * inv_h, L::splat(0.0)))
    }
}

impl PlantOverSubstep<'_> {
    /// Fractions of the substep, in increasing order, where the spool reaches
    /// a stop or an edge of the dead band, plus 0 and 1. The opening has a
    /// kink there that would cost the integrator its order, so each piece
    /// between them is integrated separately. Returns the count of entries.
    #[inline]
    pub(crate) fn smooth_pieces(&self, bounds: &mut [f64; MAX_PIECE_BOUNDS]) -> usize {
        let (qa, qb, qc) = self.motion.spool;
        let p = self.model.params();
        let mut n = 1;
        bounds[0] = 0.0;
        for edge in [-p.spool_limit, p.dead_band_neg, p.dead_band_pos, p.spool_limit] {
            let c = qc - edge;
            let mut push = |s: f64| {
                if s > 1e-9 && s < 1.0 - 1e-9 {
                    bounds[n] = s;
                    n += 1;
                }
            };
            if qa.abs() < 1e-12 * (qb.abs() + c.abs() + 1.0) {
                if qb != 0.0 {
                    push(-c / qb);
                }
            } else {
                let disc = qb * qb - 4.0 * qa * c;
                if disc >= 0.0 {
                    // Numerically stable roots of qa s^2 + qb s + c.
                    let q = -0.5 * (qb + disc.sqrt().copysign(qb));
                    push(q / qa);
                    if q != 0.0 {
                        push(c / q);
                    }
                }
            }
        }
        bounds[1..n].sort_unstable_by(f64::total_cmp);
        bounds[n] = 1.0;
        n + 1
    }
}

impl PlantOverSubstep<'_> {
    /// The substep of a valve held on its seat, if it stays held: lift,
    /// velocity and bristle do not move (the seat's reaction balances eq. 1;
    /// eq. 22 with v = 0), so only the pressures do (eqs. 2-9 with y' = 0).
    /// Chambers B and D, the stiff part of the plant through their ports (up
    /// to 1e6 1/s), take one exponential Euler step x + h phi_1(h J) f, exact
    /// for their port law linearized at the substep's start; it is taken only
    /// while both are in the laminar region within dP_lam of P_l, where that
    /// law is a gentle cubic (seated, they sit a few hundred Pa from P_l;
    /// outside it, linearizing the square root law would overshoot). Chamber C, driven by the moving spool, is integrated
    /// by `method` over the smooth pieces with P_B and P_D at their start
    /// values, which enter its rate only through the leakage C_lB, C_lD.
    /// None when the valve is not held at the start or at the end: the
    /// caller then integrates the full plant.
    pub(crate) fn held_on_seat(
        &self,
        s: &PlantState,
        bounds: &[f64],
        h: f64,
        method: Method,
        tick: &mut HeldSubsteps,
    ) -> Option<PlantState> {
        let model = self.model;
        let p = model.params();
        let laminar = |pressure: f64| (pressure - p.p_l).abs() < p.laminar_dp;
        let held = |x: &PlantState| {
            x.lift == 0.0
                && x.velocity == 0.0
                && laminar(x.p_b)
                && laminar(x.p_d)
                && model.held_by_stop(x, model.net_force(x, model.friction_force(0.0, 0.0, x.bristle, 0.0)))
        };
        if tick.last_held != Some(*s) && !held(s) {
            return None;
        }
        let [p_b_rate, _, p_d_rate] = model.pressure_rates(s, 0.0, 0.0);
        let [w_b, w_d] = *tick.port_weights.get_or_insert_with(|| {
            let (j_b, j_d) = model.port_rates(s);
            [h * crate::physics::math::phi1(j_b * h), h * crate::physics::math::phi1(j_d * h)]
        });
        let chamber_c = ChamberC { substep: self, p_b: s.p_b, p_d: s.p_d };
        let mut p_c = [s.p_c];
        for w in bounds.windows(2) {
            p_c = method.step(&chamber_c, w[0] * h, &p_c, (w[1] - w[0]) * h);
        }
        let end = PlantState {
            p_b: (s.p_b + w_b * p_b_rate).max(p.p_min),
            p_c: p_c[0].max(p.p_min),
            p_d: (s.p_d + w_d * p_d_rate).max(p.p_min),
            ..*s
        };
        tick.last_held = held(&end).then_some(end);
        tick.last_held
    }
}

/// What the held substeps of one tick share: the exponential Euler weights
/// h phi_1(h J) of chambers B and D, taken at the tick's first held substep
/// (seated, B and D move by pascals within a tick, so their port slope J does
/// not change; a step x + w f keeps the exact equilibrium f = 0 for any w),
/// and the last state found held, so it is not checked twice.
#[derive(Default, Clone)]
pub(crate) struct HeldSubsteps {
    port_weights: Option<[f64; 2]>,
    last_held: Option<PlantState>,
}

/// Chamber C of a seated valve, eqs. (3), (6), (8)-(9) with y' = 0 and
/// P_B, P_D given: dP_C/dt = beta_e / V_C (Q_C(x_v(t), P_C) - Q_CB - Q_CD).
struct ChamberC<'a, 'b> {
    substep: &'a PlantOverSubstep<'b>,
    p_b: f64,
    p_d: f64,
}

impl OdeSystem<1> for ChamberC<'_, '_> {
    #[inline]
    fn arrow_jacobian(&self, t: f64, x: &[f64; 1]) -> Arrow<1> {
        let model = self.substep.model;
        let (opening, opening_rate) = self.substep.opening_and_rate_at(t);
        let time_rate = [model.chamber_c_time_rate(x[0], opening, opening_rate)];
        Arrow { hub: 0, diagonal: [model.chamber_c_slope(x[0], opening)], column: [0.0], row: [0.0], time_rate }
    }

    #[inline]
    fn derivative(&self, t: f64, x: &[f64; 1]) -> [f64; 1] {
        let model = self.substep.model;
        let p = model.params();
        let p_c = x[0];
        let flow =
            model.valve_flow(self.substep.opening_at(t), p_c) - p.c_lb * (p_c - self.p_b) - p.c_ld * (p_c - self.p_d);
        let rate = model.beta_over_v_c * flow;
        [if p_c <= p.p_min && rate < 0.0 { 0.0 } else { rate }]
    }
}

impl<C: Coefficients<L>, L: Lane> OdeSystem<STATE_DIM, L> for PlantOverSubstep<'_, C, L> {
    // Always inlined: the lanes' copy is compiled inside the AVX path.
    #[inline(always)]
    fn derivative(&self, t: L, x: &[L; STATE_DIM]) -> [L; STATE_DIM] {
        equations::rhs(self.model, &PlantState::from_array(x), self.opening_at(t)).to_array()
    }

    #[inline(always)]
    fn stiff_diagonal(&self, x: &[L; STATE_DIM]) -> [L; STATE_DIM] {
        let (b, d) = equations::port_rates(self.model, &PlantState::from_array(x));
        let zero = L::splat(0.0);
        [zero, zero, b, zero, d, zero]
    }

    #[inline(always)]
    fn arrow_jacobian(&self, t: L, x: &[L; STATE_DIM]) -> Arrow<STATE_DIM, L> {
        let (opening, opening_rate) = self.opening_and_rate_at(t);
        equations::arrow_jacobian(self.model, &PlantState::from_array(x), opening, opening_rate)
    }
}

/// Puts a state that stepped through a stop or below the cavitation floor back
/// on it. Returns the landing velocity \[m/s, positive\] if the valve reached
/// the seat during the step, linearly interpolated at lift 0.
#[inline]
pub(crate) fn project_onto_stops(before: &PlantState, after: &mut PlantState, p: &Params) -> Option<f64> {
    let mut landing = None;
    if after.lift < 0.0 {
        if before.lift > 0.0 {
            let frac = before.lift / (before.lift - after.lift);
            let v = before.velocity + frac * (after.velocity - before.velocity);
            landing = Some((-v).max(0.0));
        }
        after.lift = 0.0;
        after.velocity = after.velocity.max(0.0);
    } else if after.lift > p.stroke_end {
        after.lift = p.stroke_end;
        after.velocity = after.velocity.min(0.0);
    }
    after.p_b = after.p_b.max(p.p_min);
    after.p_c = after.p_c.max(p.p_min);
    after.p_d = after.p_d.max(p.p_min);
    landing
}
