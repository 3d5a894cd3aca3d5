//! The proportional valve: command u -> dead time -> second-order spool ->
//! spool stops -> dead band (eq. 13) -> real opening x_v; and the smooth
//! dead-zone inverse of eqs. (52)-(54) that the controllers use.
//!
//! The paper's controller model is x_v' = u (eq. 12); the plant instead has a
//! lagging valve (docs/physics.md: dead time, then spool dynamics
//! x_s'' = w_n^2 (u_d - x_s) - 2 zeta w_n x_s'), which is what the phase-delay
//! and integral-flow compensations exist for.

use crate::physics::lanes::Lane;
use crate::physics::params::Params;

/// Dead band of eq. (13), read as its physical meaning (docs/physics.md): opening 0 for
/// b- < x_s < b+, x_s - b+ above, x_s - b- below.
#[inline]
pub fn dead_band(spool: f64, p: &Params) -> f64 {
    dead_band_lanes(spool, p.dead_band_pos, p.dead_band_neg)
}

/// [`dead_band`] on one copy or on lanes, given the band's edges.
#[inline(always)]
pub(crate) fn dead_band_lanes<L: Lane>(spool: L, positive_edge: L, negative_edge: L) -> L {
    L::pick(
        spool.ge(positive_edge),
        #[inline(always)]
        || spool - positive_edge,
        #[inline(always)]
        || L::select(spool.le(negative_edge), spool - negative_edge, L::splat(0.0)),
    )
}

/// The largest positive and negative openings the spool stops allow.
#[inline]
pub fn opening_range(p: &Params) -> (f64, f64) {
    (-p.spool_limit - p.dead_band_neg, p.spool_limit - p.dead_band_pos)
}

/// Smooth dead-zone inverse, eqs. (52)-(54), Table 2:
/// u = (x_v + m_r b_r)/m_r Phi_r + (x_v + m_l b_l)/m_l Phi_l with
/// Phi_r = e^{x/eps} / (e^{x/eps} + e^{-x/eps}) = 1 / (1 + e^{-2x/eps}) and Phi_l = 1 - Phi_r.
#[inline]
pub fn dead_zone_inverse(x_v: f64, p: &Params) -> f64 {
    let phi_r = 1.0 / (1.0 + crate::physics::exp::exp(-2.0 * x_v / p.dzi_eps));
    let phi_l = 1.0 - phi_r;
    (x_v + p.dzi_m_r * p.dzi_b_r) / p.dzi_m_r * phi_r + (x_v + p.dzi_m_l * p.dzi_b_l) / p.dzi_m_l * phi_l
}

/// The valve's lag T_v = T_d + T_s + 2 zeta / w_n \[s\]: dead time, the
/// one-tick sampling delay and the spool's lag (the rate rules' time scale).
pub fn valve_lag(p: &Params) -> f64 {
    let w_n = 2.0 * std::f64::consts::PI * p.valve_natural_frequency;
    p.valve_dead_time + p.control_period() + 2.0 * p.valve_damping / w_n
}

/// exp(A h) for the spool's A = [[0, 1], [-w^2, -2 zeta w]], by scaling and
/// squaring of a Taylor series (exact to rounding for any h).
fn spool_transition(w: f64, zeta: f64, h: f64) -> [[f64; 2]; 2] {
    let a = [[0.0, 1.0], [-w * w, -2.0 * zeta * w]];
    let norm = (w * w + 2.0 * zeta * w + 1.0) * h;
    let squarings = norm.log2().ceil().clamp(0.0, 60.0) as i32 + 4;
    let hs = h / 2f64.powi(squarings);
    let mul = |x: [[f64; 2]; 2], y: [[f64; 2]; 2]| -> [[f64; 2]; 2] {
        std::array::from_fn(|i| std::array::from_fn(|j| x[i][0] * y[0][j] + x[i][1] * y[1][j]))
    };
    let ah = a.map(|row| row.map(|v| v * hs));
    let mut term = [[1.0, 0.0], [0.0, 1.0]];
    let mut sum = term;
    for k in 1..=16 {
        term = mul(term, ah).map(|row| row.map(|v| v / f64::from(k)));
        sum = std::array::from_fn(|i| std::array::from_fn(|j| sum[i][j] + term[i][j]));
    }
    for _ in 0..squarings {
        sum = mul(sum, sum);
    }
    sum
}

/// Plant-side proportional valve: dead-time buffer and spool state.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProportionalValve {
    /// Commands waiting out the dead time, one per control tick (ring buffer).
    pub(crate) pending: Vec<f64>,
    pub(crate) next: usize,
    /// The delayed command the spool is moving towards in this tick.
    pub(crate) active_command: f64,
    /// Spool position x_v' \[valve units\] and velocity \[valve units/s\].
    pub spool: f64,
    pub spool_velocity: f64,
    /// exp(A h/2) for the integration substep h.
    half_step: [[f64; 2]; 2],
    pub(crate) limit: f64,
}

impl ProportionalValve {
    /// A valve at rest (spool centred, every pending command 0) for control
    /// ticks split into `substeps` integration substeps. The dead time is
    /// rounded to whole control ticks, since commands change only once per
    /// tick ([`Params::dead_time_ticks`], bounded by the parameter ranges).
    pub fn new(p: &Params, substeps: usize) -> Self {
        let dt = p.control_period();
        let delay_ticks = p.dead_time_ticks();
        let w = 2.0 * std::f64::consts::PI * p.valve_natural_frequency;
        Self {
            pending: vec![0.0; delay_ticks],
            next: 0,
            active_command: 0.0,
            spool: 0.0,
            spool_velocity: 0.0,
            half_step: spool_transition(w, p.valve_damping, 0.5 * dt / substeps as f64),
            limit: p.spool_limit,
        }
    }

    /// Accepts this tick's command and releases the one sent a dead time ago.
    #[inline]
    pub fn push_command(&mut self, u: f64) {
        self.active_command = if self.pending.is_empty() {
            u
        } else {
            let delayed = std::mem::replace(&mut self.pending[self.next], u);
            self.next = (self.next + 1) % self.pending.len();
            delayed
        };
    }

    /// Spool positions at the start, middle and end of the next integration substep, following the linear dynamics exactly
    /// without the stops; then commits the end state, at the stop (velocity 0)
    /// if the free motion reached it. Commands never exceed the stops, so a
    /// spool that reaches a stop stays there until the command falls back,
    /// and the interpolant clamped to the stops (the plant's substep) is the
    /// true motion.
    #[inline]
    pub fn advance_substep(&mut self) -> [f64; 3] {
        let [[a, b], [c, d]] = self.half_step;
        let u = self.active_command;
        let half = |(x, v): (f64, f64)| (u + a * (x - u) + b * v, c * (x - u) + d * v);
        let start = (self.spool, self.spool_velocity);
        let mid = half(start);
        let end = half(mid);
        if end.0.abs() >= self.limit || mid.0.abs() >= self.limit {
            self.spool = end.0.clamp(-self.limit, self.limit);
            self.spool_velocity = if end.0.abs() >= self.limit { 0.0 } else { end.1 };
        } else {
            (self.spool, self.spool_velocity) = end;
        }
        [start.0, mid.0, end.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dead_zone_inverse_then_dead_band_is_identity_outside_the_smoothing_band() {
        let p = Params::default();
        let (lo, hi) = opening_range(&p);
        let band = 10.0 * p.dzi_eps;
        let mut x = lo;
        while x <= hi {
            if x.abs() >= band {
                let back = dead_band(dead_zone_inverse(x, &p), &p);
                assert!((back - x).abs() < 1e-7, "x = {x}: got {back}");
            }
            x += 0.01;
        }
        // Inside the band the inverse is smooth and monotone.
        let mut prev = dead_zone_inverse(-band, &p);
        let mut x = -band;
        while x < band {
            x += 0.001;
            let u = dead_zone_inverse(x, &p);
            assert!(u > prev, "not monotone at {x}");
            prev = u;
        }
    }

    #[test]
    fn dead_band_matches_eq_13() {
        let p = Params::default();
        assert_eq!(dead_band(2.0, &p), 0.0);
        assert_eq!(dead_band(-2.4, &p), 0.0);
        assert!((dead_band(10.0, &p) - 7.45).abs() < 1e-12);
        assert!((dead_band(-10.0, &p) + 7.5).abs() < 1e-12);
    }

    #[test]
    fn spool_step_response_has_dead_time_and_second_order_shape() {
        let p = Params::default();
        let substeps = 4;
        let mut valve = ProportionalValve::new(&p, substeps);
        let dt = p.control_period();
        let delay_ticks = p.dead_time_ticks();
        let w = 2.0 * std::f64::consts::PI * p.valve_natural_frequency;
        let zeta = p.valve_damping;
        let wd = w * (1.0 - zeta * zeta).sqrt();
        let step = 5.0;
        for tick in 0..2000 {
            valve.push_command(step);
            for _ in 0..substeps {
                valve.advance_substep();
            }
            let t = (tick + 1) as f64 * dt;
            let t_moving = t - delay_ticks as f64 * dt;
            let expected = if t_moving <= 0.0 {
                0.0
            } else {
                let phase = (1.0 - zeta * zeta).sqrt().atan2(zeta);
                step * (1.0 - (-zeta * w * t_moving).exp() / (1.0 - zeta * zeta).sqrt() * (wd * t_moving + phase).sin())
            };
            assert!((valve.spool - expected).abs() < 1e-9, "tick {tick}: {} vs {expected}", valve.spool);
        }
    }

    #[test]
    fn spool_stops_at_its_limit() {
        let p = Params::default();
        let mut valve = ProportionalValve::new(&p, 1);
        for _ in 0..5000 {
            valve.push_command(100.0);
            valve.advance_substep();
            assert!(valve.spool <= p.spool_limit);
        }
        assert_eq!(valve.spool, p.spool_limit);
    }
}
