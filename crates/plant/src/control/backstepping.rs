//! The backstepping controller of section 4: phase-delay compensation by
//! reference transformation (eqs. 18-20), virtual pressure law alpha_2
//! (eqs. 24-36), valve opening x_v = x_va + x_vc + x_vs1 + x_vs2 (eqs. 41-51)
//! with the integral flow error e_f (eqs. 44-46), and the smooth dead-zone
//! inverse (eqs. 52-54). With the integral-flow term it is "BIF" (Table 3
//! gains); without it "noBIF" (Table 4 gains).
//!
//! The controller computes on its *nominal* parameters, which may differ from
//! the plant's true ones, and reads only sensor values.

use serde::{Deserialize, Serialize};

use super::controller::Controller;
use super::estimator::{Estimator, EstimatorConfig};
use super::observer::{Observer, ObserverGains};
use crate::physics::params::Params;
use crate::physics::plant::{Model, PlantState};
use crate::physics::sensors::Readings;
use crate::physics::valve::{dead_band, dead_zone_inverse, opening_range};
use crate::reference::crossings::HalfLiftCrossings;
use crate::reference::{CycleAt, LiftSchedule, RefSample};

/// Pa per MPa: Tables 3-4 read with pressures in MPa.
const PA_PER_MPA: f64 = 1e6;
/// m^3 per cm^3: the integral flow error e_f is counted in cm^3.
const M3_PER_CM3: f64 = 1e-6;

/// Gains of the backstepping controller, in the unit convention that makes
/// the paper's Tables 3-4 usable: SI lengths and velocities, pressures in MPa
/// inside the controller, valve openings in valve units (the normalized
/// openings of eq. 13), and e_f in cm^3 (the whole 12 mm stroke displaces
/// A_C * 12 mm = 1.08 cm^3, so k_vc = 1 turns one stroke's worth of missing
/// flow into about one valve unit of extra opening).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BacksteppingGains {
    /// k_1 \[1/s\], lift error to velocity, eq. (26).
    pub k1: f64,
    /// k_2s1 \[MPa/(m/s)\], velocity error to pressure, eq. (31).
    pub k2s1: f64,
    /// k_2s2 \[MPa/(m/s)\], robust term alpha_2s2 = -k_2s2 z_2, eq. (35).
    pub k2s2: f64,
    /// k_vs1 \[valve units/MPa\], pressure error to opening, eq. (43).
    pub kvs1: f64,
    /// k_vs2 \[valve units/MPa\], robust term x_vs2 = -k_vs2 z_3, eq. (50).
    pub kvs2: f64,
    /// k_vc \[valve units/cm^3\], integral flow error feedback, eq. (44).
    pub kvc: f64,
    /// Whether k_vc is the gain at 1200 r/min and scales in proportion to
    /// engine speed (e_f integrates over a cycle ten times longer at 120 r/min).
    pub kvc_scales_with_speed: bool,
    /// Added to the measured delay tau of eqs. (18)-(20) \[deg CA\].
    pub delay_offset_deg: f64,
}

impl BacksteppingGains {
    /// Paper Table 3 (BIF).
    pub const TABLE3: Self = Self {
        k1: 100.0,
        k2s1: 50.0,
        k2s2: 50.0,
        kvs1: 10.0,
        kvs2: 10.0,
        kvc: 1.0,
        kvc_scales_with_speed: false,
        delay_offset_deg: 0.0,
    };
    /// Paper Table 4 (noBIF; k_vc unused).
    pub const TABLE4: Self = Self {
        k1: 300.0,
        k2s1: 100.0,
        k2s2: 100.0,
        kvs1: 20.0,
        kvs2: 20.0,
        kvc: 0.0,
        kvc_scales_with_speed: false,
        delay_offset_deg: 0.0,
    };

    /// Field names for errors: BIF's gains as `bif.k1`, ...
    pub const BIF_NAMES: [&'static str; 7] =
        ["bif.k1", "bif.k2s1", "bif.k2s2", "bif.kvs1", "bif.kvs2", "bif.kvc", "bif.delay_offset_deg"];
    /// noBIF's gains as `nobif.k1`, ...
    pub const NOBIF_NAMES: [&'static str; 7] =
        ["nobif.k1", "nobif.k2s1", "nobif.k2s2", "nobif.kvs1", "nobif.kvs2", "nobif.kvc", "nobif.delay_offset_deg"];
    const NAMES: [&'static str; 7] = ["k1", "k2s1", "k2s2", "kvs1", "kvs2", "kvc", "delay_offset_deg"];

    /// Every gain finite and >= 0, the delay offset finite.
    pub fn validate(&self) -> crate::error::Result<()> {
        self.validate_as(&Self::NAMES)
    }

    /// As [`Self::validate`], naming the fields `names` in errors.
    pub fn validate_as(&self, names: &[&'static str; 7]) -> crate::error::Result<()> {
        let gains = [self.k1, self.k2s1, self.k2s2, self.kvs1, self.kvs2, self.kvc];
        for (&name, value) in names.iter().zip(gains) {
            if !(value.is_finite() && value >= 0.0) {
                return Err(crate::error::Error::InvalidInput { name, value, allowed: "finite and >= 0".into() });
            }
        }
        crate::error::require_finite(names[6], self.delay_offset_deg).map(|_| ())
    }
}

impl Default for BacksteppingGains {
    fn default() -> Self {
        Self::TABLE3
    }
}

/// Settings of the backstepping controller beyond its gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BacksteppingConfig {
    pub gains: BacksteppingGains,
    pub observer: ObserverGains,
    /// With the integral flow term x_vc (BIF) or without it (noBIF).
    pub integral_flow: bool,
    /// Measure the delay tau on each cycle and shift the next cycle's
    /// reference by it (eqs. 18-20).
    pub adapt_delay: bool,
    /// Bound on the measured tau \[deg CA\].
    pub max_delay_deg: f64,
    /// While the valve is seated and the tuned reference is at rest, the
    /// pressure demand is lowered by this much \[Pa\] so the spring preload
    /// holds the valve on its seat instead of balancing it there. Assumed: 0.5 MPa.
    pub seat_hold_margin: f64,
    /// How the controller reads the plant (default `measured`: the readings).
    pub estimator: EstimatorConfig,
    /// Seat logic (as implemented, not in the paper; docs/controllers.md):
    /// while the reference (tuned and untuned) is at rest and the logic is armed, the
    /// opening is capped at -[`Self::seat_drain_opening`], so chamber C drains
    /// and the spring seats the valve. Default off (the paper's controller).
    pub seat_logic: bool,
    /// The drain opening the seat logic keeps at least \[valve units\],
    /// default 0.3: the smallest x_v whose dead-zone inverse (eqs. 52-54,
    /// eps = 0.2) leaves the dead band (a real opening of -0.06), in [0, 10].
    pub seat_drain_opening: f64,
    /// Time the valve must creep off its seat (lift above
    /// [`crate::reference::crossings::OFF_SEAT_LIFT`], slower than 0.05 m/s) while the
    /// reference rests before the seat logic arms without a touchdown \[s\],
    /// default 1 ms, in [0, 1].
    pub seat_creep_time: f64,
    /// Time the valve must stay seated before the seat logic disarms \[s\],
    /// default 2 ms, in [0, 1].
    pub seat_settle_time: f64,
}

impl BacksteppingConfig {
    /// BIF (with the integral flow term) with `gains`.
    pub fn bif(gains: BacksteppingGains) -> Self {
        Self {
            gains,
            observer: ObserverGains::default(),
            integral_flow: true,
            adapt_delay: true,
            max_delay_deg: 60.0,
            seat_hold_margin: 0.5e6,
            estimator: EstimatorConfig::default(),
            seat_logic: false,
            seat_drain_opening: 0.3,
            seat_creep_time: 1e-3,
            seat_settle_time: 2e-3,
        }
    }

    /// Every setting in its range, named in errors.
    pub fn validate(&self) -> crate::error::Result<()> {
        self.gains.validate()?;
        self.estimator.validate()?;
        for (name, value, max, unit) in [
            ("seat_drain_opening", self.seat_drain_opening, 10.0, "valve units"),
            ("seat_creep_time", self.seat_creep_time, 1.0, "s"),
            ("seat_settle_time", self.seat_settle_time, 1.0, "s"),
        ] {
            if !(0.0..=max).contains(&value) {
                let allowed = crate::error::closed_range(0.0, max, unit);
                return Err(crate::error::Error::InvalidInput { name, value, allowed });
            }
        }
        Ok(())
    }

    /// noBIF (without it) with `gains`.
    pub fn nobif(gains: BacksteppingGains) -> Self {
        Self { integral_flow: false, ..Self::bif(gains) }
    }
}

impl Default for BacksteppingConfig {
    fn default() -> Self {
        Self::bif(BacksteppingGains::TABLE3)
    }
}

/// Engine speed at which a speed-scaled k_vc is given \[r/min\].
pub const KVC_REFERENCE_RPM: f64 = 1200.0;

/// Lift within this of the seat counts as seated for the hold margin \[m\].
const SEATED_LIFT: f64 = 1e-5;

/// The backstepping controller and its internal state.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Backstepping {
    config: BacksteppingConfig,
    pub(crate) nominal: Model,
    dt: f64,
    pub(crate) observer: Observer,
    pub(crate) estimator: Estimator,
    seat: SeatLogic,
    /// Integral flow error e_f \[cm^3\], eq. (45), reset every cycle.
    pub(crate) integral_flow_error: f64,
    pub(crate) previous_command: f64,
    /// Delay tau measured on the previous cycles \[deg CA\].
    measured_delay_deg: f64,
    cycle: Option<CycleAt>,
    crossings: HalfLiftCrossings,
}

impl Backstepping {
    pub fn new(config: BacksteppingConfig, nominal: Params) -> crate::error::Result<Self> {
        let model = Model::new(nominal)?;
        config.validate()?;
        Ok(Self {
            config,
            dt: nominal.control_period(),
            observer: Observer::new(config.observer, &nominal),
            estimator: Estimator::new(config.estimator, nominal.control_period())?,
            seat: SeatLogic::default(),
            nominal: model,
            integral_flow_error: 0.0,
            previous_command: 0.0,
            measured_delay_deg: 0.0,
            cycle: None,
            crossings: HalfLiftCrossings::new(0.0),
        })
    }

    pub fn gains(&self) -> &BacksteppingGains {
        &self.config.gains
    }

    /// The validated configuration; change it through [`Self::set_gains`]
    /// and [`Self::set_integral_flow`].
    pub fn config(&self) -> &BacksteppingConfig {
        &self.config
    }

    /// Switches the integral-flow-error term (eqs. 40-42) on (BIF) or off (noBIF).
    pub fn set_integral_flow(&mut self, on: bool) {
        self.config.integral_flow = on;
    }

    /// Replaces the gains between ticks (for gain scheduling).
    pub fn set_gains(&mut self, gains: BacksteppingGains) -> crate::error::Result<()> {
        gains.validate()?;
        self.config.gains = gains;
        Ok(())
    }

    /// The controller's nominal parameters.
    pub fn nominal(&self) -> &Params {
        self.nominal.params()
    }

    pub fn observer(&self) -> &Observer {
        &self.observer
    }

    /// The delay compensation angle in use: measured tau plus the offset \[deg CA\].
    pub fn delay_deg(&self) -> f64 {
        self.measured_delay_deg + self.config.gains.delay_offset_deg
    }

    pub fn integral_flow_error(&self) -> f64 {
        self.integral_flow_error
    }

    /// End of an engine cycle: update tau from the lift just recorded against
    /// x_1d, and reset e_f (paper, after eq. 46).
    fn finish_cycle(&mut self, finished: &CycleAt) {
        if self.config.adapt_delay {
            if let (Some(open), Some(close)) = self.crossings.delays_deg(finished) {
                self.measured_delay_deg =
                    (self.measured_delay_deg + 0.5 * (open + close)).clamp(0.0, self.config.max_delay_deg);
            }
        }
        self.integral_flow_error = 0.0;
    }
}

/// Speed below which a valve off its seat counts as creeping for the seat
/// logic \[m/s\] (assumed: a tenth of a soft landing, far below a bounce's
/// 0.5 m/s and above the velocity estimate's noise).
const CREEP_VELOCITY: f64 = 0.05;

/// Whether a reference sample rests at lift 0.
fn at_rest(sample: &RefSample) -> bool {
    sample.lift == 0.0 && sample.velocity == 0.0
}

/// The seat logic's state.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
struct SeatLogic {
    armed: bool,
    /// Whether the valve was seated at the last tick of the rest.
    was_seated: Option<bool>,
    /// Since when the valve has been off its seat, or on it, in this rest \[s\].
    off_seat_since: Option<f64>,
    seated_since: Option<f64>,
}

impl SeatLogic {
    /// Whether the seat logic acts this tick. While the reference is
    /// `resting`, it arms on a touchdown (the estimated `lift` reaching the
    /// seat from above) or once the valve has crept (off its seat, slower than
    /// [`CREEP_VELOCITY`]) for `creep_time`, and disarms once the valve has stayed seated for
    /// `settle_time` \[s\], so that BIF's own law holds the valve there and
    /// pressurizes C for the next opening. (Armed at once, it would drain C
    /// at the top of the first bounce and land the valve hard.)
    fn armed(&mut self, t: f64, resting: bool, lift: f64, velocity: f64, creep_time: f64, settle_time: f64) -> bool {
        if !resting {
            *self = Self::default();
            return false;
        }
        let seated = lift <= SEATED_LIFT;
        if seated {
            self.off_seat_since = None;
            let since = *self.seated_since.get_or_insert(t);
            if self.was_seated == Some(false) {
                self.armed = true;
            } else if t - since >= settle_time {
                self.armed = false;
            }
        } else {
            self.seated_since = None;
            if lift > crate::reference::crossings::OFF_SEAT_LIFT && velocity.abs() < CREEP_VELOCITY {
                let since = *self.off_seat_since.get_or_insert(t);
                self.armed |= t - since >= creep_time;
            } else {
                self.off_seat_since = None;
            }
        }
        self.was_seated = Some(seated);
        self.armed
    }
}

impl Controller for Backstepping {
    fn reset(&mut self) {
        self.observer = Observer::new(self.config.observer, self.nominal.params());
        self.estimator.reset();
        self.seat = SeatLogic::default();
        self.integral_flow_error = 0.0;
        self.previous_command = 0.0;
        self.measured_delay_deg = 0.0;
        self.cycle = None;
        self.crossings = HalfLiftCrossings::new(0.0);
    }

    fn command(&mut self, t: f64, r: &Readings, schedule: &LiftSchedule) -> f64 {
        self.command_with_feedforward(t, r, schedule, 0.0)
    }

    /// Eqs. (44)-(46) compare the valve's opening with the one its last
    /// command asked for, to compensate the valve's own lag; with a residual
    /// on top, that command is the sum actually sent, not `u` alone. (Against
    /// `u`, e_f would integrate the residual as if it were valve error and
    /// x_vc would cancel it within the cycle.)
    fn applied(&mut self, command: f64) {
        self.previous_command = command;
    }
}

impl Backstepping {
    /// The command with `feedforward` \[valve units\] added to the opening
    /// x_v of eq. (41) before the dead-zone inverse (used by BIF+ILC).
    #[inline]
    pub fn command_with_feedforward(
        &mut self,
        t: f64,
        readings: &Readings,
        schedule: &LiftSchedule,
        feedforward: f64,
    ) -> f64 {
        let r = &self.estimator.update(readings, self.observer.velocity, &self.nominal, self.dt);
        let cycle = schedule.cycle_at(t);
        if self.cycle.map(|c| c.index) != Some(cycle.index) {
            if let Some(finished) = self.cycle {
                self.finish_cycle(&finished);
            }
            self.cycle = Some(cycle);
            self.crossings = HalfLiftCrossings::new(cycle.spec.max_lift_m);
        }
        self.crossings.observe(t, r.lift);
        let model = &self.nominal;
        let p = model.params();
        let g = self.config.gains;
        let opening = dead_band(r.spool, p);
        self.observer.update(r, opening, model, self.dt);
        let obs = self.observer;
        let v = obs.velocity;
        let a = obs.acceleration;

        // Tuned reference x_1d' (eqs. 18-20); the feedback tracks it (docs/physics.md).
        let x1d = schedule.sample_advanced(&cycle, t, self.delay_deg());

        // Step 1, eqs. (24)-(36).
        let k1 = g.k1;
        let k2 = (g.k2s1 + g.k2s2) * PA_PER_MPA;
        let z1 = r.lift - x1d.lift;
        let z1_rate = v - x1d.velocity;
        let z2 = z1_rate + k1 * z1; // z_2 = x2^ - x_2eq with x_2eq = dx_1d'/dt - k1 z1 (eq. 26)
        let z_rate = model.bristle_rate(v, obs.bristle);
        let friction = model.friction_force(r.lift, v, obs.bristle, z_rate);
        // Forces other than P_C A_C (eq. 30's bracket; m g kept from eq. 1).
        let other = model.other_forces(r.lift, r.p_b, r.p_d, friction);
        let mut alpha2 = (p.m * (x1d.acceleration - k1 * z1_rate) - other) / p.a_c - k2 * z2;
        let resting = x1d.lift == 0.0 && x1d.velocity == 0.0 && obs.lift <= SEATED_LIFT;
        if resting {
            alpha2 -= self.config.seat_hold_margin;
        }

        // Computable part of d alpha_2 / dt, eq. (39): chain rule through the
        // reference, the model of eq. (22) for dP_B/dt, dP_D/dt, and x2^' = a^.
        // The friction derivative keeps the bristle and viscous terms.
        let measured =
            PlantState { lift: r.lift, velocity: v, p_b: r.p_b, p_c: r.p_c, p_d: r.p_d, bristle: obs.bristle };
        let [p_b_rate, _, p_d_rate] = model.pressure_rates(&measured, v, opening);
        let friction_rate = model.friction_coefficient(r.lift, v) * (p.sigma0 * z_rate + p.sigma2 * a)
            + friction * v * model.seal_deformation_gradient();
        let other_rate = p_b_rate * p.a_b - p_d_rate * p.a_d - friction_rate - model.spring_stiffness(r.lift) * v;
        let z1_accel = a - x1d.acceleration;
        let alpha2_rate = (p.m * (x1d.jerk - k1 * z1_accel) - other_rate) / p.a_c - k2 * (z1_accel + k1 * z1_rate);

        // Step 2, eqs. (41)-(51).
        let z3 = r.p_c - alpha2;
        let flow_needed = p.v_c / p.beta_e * (alpha2_rate - obs.matched_disturbance)
            + p.c_lb * (r.p_c - r.p_b)
            + p.c_ld * (r.p_c - r.p_d)
            + p.a_c * v;
        let drop = if flow_needed >= 0.0 { p.p_h - r.p_c } else { r.p_c - p.p_l };
        let x_va = flow_needed / model.valve_flow_per_opening(drop);
        let x_vs = -(g.kvs1 + g.kvs2) / PA_PER_MPA * z3;
        let kvc = if g.kvc_scales_with_speed { g.kvc * cycle.spec.rpm / KVC_REFERENCE_RPM } else { g.kvc };
        let x_vc = if self.config.integral_flow { -kvc * self.integral_flow_error } else { 0.0 };
        let (lo, hi) = opening_range(p);
        let mut x_v = (x_va + x_vs + x_vc + feedforward).clamp(lo, hi);
        if self.config.seat_logic
            && self.seat.armed(
                t,
                at_rest(&x1d) && at_rest(&cycle.sample(t)),
                obs.lift,
                obs.velocity,
                self.config.seat_creep_time,
                self.config.seat_settle_time,
            )
        {
            x_v = x_v.min(-self.config.seat_drain_opening);
        }

        // Step 3, eqs. (52)-(54).
        let u = dead_zone_inverse(x_v, p).clamp(-p.spool_limit, p.spool_limit);

        if self.config.integral_flow {
            // Eqs. (45)-(46): z_4 = x_v - x_vd, the measured real opening
            // against the opening the last command asked for (eqs. 12-13).
            let z4 = opening - dead_band(self.previous_command, p);
            let pc = r.p_c.clamp(p.p_l, p.p_h);
            let roots = (2.0 / p.rho * (p.p_h - pc)).sqrt() + (2.0 / p.rho * (pc - p.p_l)).sqrt();
            self.integral_flow_error += self.dt * p.c_dc * p.omega * z4 * roots / M3_PER_CM3;
        }
        self.previous_command = u;
        u
    }
}
