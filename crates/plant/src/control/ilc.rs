//! Iterative learning control (ILC) on top of BIF: a feed-forward valve
//! opening indexed by crank angle, learned from one engine cycle to the next
//! and added to the backstepping controller's commanded opening x_v, before
//! its dead-zone inverse ("BIF+ILC"; added after the inverse, the
//! feed-forward would act through the dead band's discontinuous gain).
//!
//! The paper has no ILC; it is the classical method for repetitive tracking
//! and the strongest analytic baseline the learned controllers are compared
//! with. The learning law is the standard P-type law with a lead and a
//! zero-phase Q-filter (Bristow, Tharayil and Alleyne, "A survey of iterative
//! learning control", IEEE Control Systems Magazine, 2006):
//!
//! u_ff,j+1(theta) = Q[ u_ff,j(theta) + gamma e_j(theta + lead) ],
//!
//! with e_j = x_1d - y the lift error of cycle j in mm (against the untuned
//! reference, as the metrics measure it; 0 where x_1d = 0, so the landing is
//! left to BIF) and Q a forward-backward first-order
//! low-pass filter over crank angle, which has no phase lag (the filtered
//! feed-forward is cut to the open event, x_1d > 0). The lead
//! compensates the valve's and the hydraulics' delay: the command at theta
//! shows in the lift some ticks later. The feed-forward is forgotten on a
//! reset (an episode), never within one.

use serde::{Deserialize, Serialize};

use super::backstepping::Backstepping;
use super::controller::Controller;
use super::lifted_ilc::{IlcLaw, IlcLawKind, LiftedIlc};
use crate::error::{closed_range, Error, Result};
use crate::physics::params::Params;
use crate::physics::plant::Model;
use crate::physics::sensors::Readings;
use crate::physics::valve::valve_lag;
use crate::reference::{deg_per_second, CycleAt, LiftSchedule, CYCLE_DEG};

/// Width of one feed-forward bin \[deg CA\]: 3.5 ticks at 1200 r/min, 35 at 120 r/min.
pub const BIN_DEG: f64 = 0.5;
/// Feed-forward bins per engine cycle.
pub const BINS: usize = (CYCLE_DEG / BIN_DEG) as usize;
const MM: f64 = 1e-3;

/// Settings of the learning law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IlcSettings {
    /// Lead L \[control ticks\]: the feed-forward at a crank angle learns from
    /// the error L ticks later. Allowed 0..=500.
    pub lead_ticks: f64,
    /// Learning gain gamma \[valve units per mm of lift error\]. Allowed 0..=20.
    pub learning_gain: f64,
    /// Time constant of the zero-phase Q-filter \[deg CA\]. Allowed 0.01..=90.
    pub q_filter_deg: f64,
    /// Landing share s: on the closing ramp, below s times the maximum lift,
    /// the feed-forward fades out in proportion to x_1d / (s x_1d,max), so
    /// the last part of the closing is BIF's own, whose lag lands the valve
    /// softly. Allowed 0..=1; 0 (the default) learns the whole ramp, and is
    /// left out of the files (so the settings of earlier files read and write
    /// back unchanged).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub landing_share: f64,
}

fn is_zero(value: &f64) -> bool {
    *value == 0.0
}

impl IlcSettings {
    /// Start of the settings search (and the settings of the printed gain
    /// set, for which the paper has none; assumed): a lead of the valve's lag
    /// T_v in ticks; a gain that corrects a tenth of an error in one valve lag
    /// (a feed-forward opening u moves the lift at K_q u / A_C, K_q the valve's
    /// flow gain at half the supply-to-drain drop); a 5 deg CA Q-filter.
    pub fn from_rules(p: &Params) -> Self {
        let t_v = valve_lag(p);
        let model = Model::new(*p).expect("validated parameters");
        let k_q = model.valve_flow_per_opening(0.5 * (p.p_h - p.p_l));
        let per_metre = 0.1 * p.a_c / (k_q * t_v);
        Self {
            lead_ticks: (t_v / p.control_period()).clamp(0.0, 500.0),
            learning_gain: (per_metre * MM).clamp(0.0, 20.0),
            q_filter_deg: 5.0,
            landing_share: 0.0,
        }
    }

    pub fn validate(&self) -> Result<()> {
        let fields = [
            ("ilc.lead_ticks", self.lead_ticks, 0.0, 500.0, "ticks"),
            ("ilc.learning_gain", self.learning_gain, 0.0, 20.0, "valve units per mm"),
            ("ilc.q_filter_deg", self.q_filter_deg, 0.01, 90.0, "deg CA"),
            ("ilc.landing_share", self.landing_share, 0.0, 1.0, ""),
        ];
        for (name, value, lo, hi, unit) in fields {
            if !(value.is_finite() && (lo..=hi).contains(&value)) {
                return Err(Error::InvalidInput { name, value, allowed: closed_range(lo, hi, unit) });
            }
        }
        Ok(())
    }
}

/// The learned feed-forward and the error record of the running cycle.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Ilc {
    pub settings: IlcSettings,
    dt: f64,
    /// u_ff per bin \[valve units\], applied in the running cycle.
    feedforward: Vec<f64>,
    /// Sum and count of the lift error e = x_1d - y \[mm\] per bin in the running cycle.
    error_sum: Vec<f64>,
    error_count: Vec<u32>,
    cycle: Option<CycleAt>,
}

impl Ilc {
    pub fn new(settings: IlcSettings, dt: f64) -> Result<Self> {
        settings.validate()?;
        Ok(Self {
            settings,
            dt,
            feedforward: vec![0.0; BINS],
            error_sum: vec![0.0; BINS],
            error_count: vec![0; BINS],
            cycle: None,
        })
    }

    /// Forgets everything learned.
    pub fn reset(&mut self) {
        self.feedforward.fill(0.0);
        self.clear_record();
        self.cycle = None;
    }

    /// The learned feed-forward per bin \[valve units\].
    pub fn feedforward(&self) -> &[f64] {
        &self.feedforward
    }

    fn clear_record(&mut self) {
        self.error_sum.fill(0.0);
        self.error_count.fill(0);
    }

    /// Records this tick's error and returns the feed-forward for it
    /// (linear between bin centres).
    #[inline]
    pub fn command(&mut self, t: f64, lift: f64, schedule: &LiftSchedule) -> f64 {
        let cycle = schedule.cycle_at(t);
        if self.cycle.map(|c| c.index) != Some(cycle.index) {
            if let Some(finished) = self.cycle {
                self.learn(&finished);
            }
            self.cycle = Some(cycle);
        }
        let theta = cycle.crank_angle(t).clamp(0.0, CYCLE_DEG);
        let bin = ((theta / BIN_DEG) as usize).min(BINS - 1);
        let reference = cycle.spec.sample(theta).lift;
        // Only the open event is learned: where x_1d = 0 the landing is BIF's
        // (learning the late closing there would slam the valve on its seat).
        if reference > 0.0 {
            self.error_sum[bin] += (reference - lift) / MM;
        }
        self.error_count[bin] += 1;
        interpolate(&self.feedforward, theta / BIN_DEG - 0.5)
    }

    /// End of a cycle: u_ff += gamma e(. + lead), then the Q-filter.
    fn learn(&mut self, finished: &CycleAt) {
        // Mean error per bin, in place of the sum; bins without a tick keep 0.
        for (sum, &count) in self.error_sum.iter_mut().zip(&self.error_count) {
            *sum = if count > 0 { *sum / f64::from(count) } else { 0.0 };
        }
        let lead_bins = self.settings.lead_ticks * self.dt * deg_per_second(finished.spec.rpm) / BIN_DEG;
        let gain = self.settings.learning_gain;
        for (i, u) in self.feedforward.iter_mut().enumerate() {
            *u += gain * interpolate(&self.error_sum, i as f64 + lead_bins);
        }
        zero_phase_low_pass(&mut self.feedforward, BIN_DEG / self.settings.q_filter_deg);
        // The filter spreads the feed-forward past the open event; where x_1d = 0
        // it would push a seated valve onto its seat (or off it), so it is cut
        // there, and faded out over the landing share of the closing ramp.
        let fade_below = self.settings.landing_share * finished.spec.max_lift_m;
        for (i, u) in self.feedforward.iter_mut().enumerate() {
            let reference = finished.spec.sample((i as f64 + 0.5) * BIN_DEG);
            if reference.lift <= 0.0 {
                *u = 0.0;
            } else if reference.velocity < 0.0 && reference.lift < fade_below {
                *u *= reference.lift / fade_below;
            }
        }
        self.clear_record();
    }
}

/// `values` at fractional index `x`, linear between entries, held at the ends.
#[inline]
fn interpolate(values: &[f64], x: f64) -> f64 {
    let last = values.len() - 1;
    if x <= 0.0 {
        return values[0];
    }
    let i = x.floor() as usize;
    if i >= last {
        return values[last];
    }
    let w = x - i as f64;
    values[i] * (1.0 - w) + values[i + 1] * w
}

/// First-order low-pass run forwards then backwards (zero phase), with
/// sample-to-time-constant ratio `ratio`.
fn zero_phase_low_pass(values: &mut [f64], ratio: f64) {
    let a = 1.0 - (-ratio).exp();
    let mut y = values[0];
    for v in values.iter_mut() {
        y += a * (*v - y);
        *v = y;
    }
    let mut y = values[values.len() - 1];
    for v in values.iter_mut().rev() {
        y += a * (*v - y);
        *v = y;
    }
}

/// BIF with the learned feed-forward added to its opening, learned by the
/// P-type law ([`Ilc`]) or by the norm-optimal law ([`LiftedIlc`]) as `law` says.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BifIlc {
    pub bif: Backstepping,
    pub ilc: Ilc,
    /// The learning law (default P-type: left out, so earlier snapshots read
    /// and write back unchanged).
    #[serde(default, skip_serializing_if = "IlcLaw::is_default")]
    pub law: IlcLaw,
    /// The norm-optimal law's state, once its model is identified (the
    /// closed loop identifies it when it is built: `closed_loop::lifted`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lifted: Option<LiftedIlc>,
}

impl BifIlc {
    /// Whether the norm-optimal law still waits for its lifted model.
    pub fn needs_lifted_model(&self) -> bool {
        self.law.kind == IlcLawKind::NormOptimal && self.lifted.is_none()
    }
}

impl Controller for BifIlc {
    fn reset(&mut self) {
        self.bif.reset();
        self.ilc.reset();
        if let Some(lifted) = &mut self.lifted {
            lifted.reset();
        }
    }

    #[inline]
    fn command(&mut self, t: f64, readings: &Readings, schedule: &LiftSchedule) -> f64 {
        let feedforward = match (self.law.kind, &mut self.lifted) {
            (IlcLawKind::PType, _) => self.ilc.command(t, readings.lift, schedule),
            (IlcLawKind::NormOptimal, Some(lifted)) => lifted.command(t, readings.lift, schedule),
            // Built outside a closed loop and never fitted: BIF alone.
            (IlcLawKind::NormOptimal, None) => 0.0,
        };
        self.bif.command_with_feedforward(t, readings, schedule, feedforward)
    }

    fn applied(&mut self, command: f64) {
        self.bif.applied(command);
    }

    fn unfitted_learning(&mut self) -> Option<&mut dyn std::any::Any> {
        if self.needs_lifted_model() {
            Some(self)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_q_filter_has_no_phase_lag_and_keeps_a_constant() {
        let mut bump: Vec<f64> = (0..200).map(|i| if (90..110).contains(&i) { 1.0 } else { 0.0 }).collect();
        zero_phase_low_pass(&mut bump, 0.2);
        let peak = bump.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0;
        assert!((99..=100).contains(&peak), "peak moved to {peak}");
        let mut constant = vec![2.5; 50];
        zero_phase_low_pass(&mut constant, 0.3);
        assert!(constant.iter().all(|v| (v - 2.5).abs() < 1e-12));
    }

    #[test]
    fn learning_adds_the_led_error_and_reset_forgets() {
        let schedule = LiftSchedule::steady(crate::reference::CycleSpec::paper(1200.0, 0.012)).unwrap();
        let dt = 2e-5;
        let settings = IlcSettings { lead_ticks: 0.0, learning_gain: 0.5, q_filter_deg: 0.01, landing_share: 0.0 };
        let mut ilc = Ilc::new(settings, dt).unwrap();
        // A valve that never moves: the error is the reference itself.
        let period_ticks = (schedule.cycles()[0].period() / dt).round() as usize;
        for k in 0..=period_ticks {
            assert_eq!(ilc.command(k as f64 * dt, 0.0, &schedule), 0.0, "nothing learned in the first cycle");
        }
        // Mid plateau (12 mm error) the feed-forward is 0.5 valve units/mm * 12 mm.
        let plateau = (90.0 + 120.0) / BIN_DEG;
        assert!((ilc.feedforward()[plateau as usize] - 6.0).abs() < 1e-6);
        assert!(ilc.feedforward()[10].abs() < 1e-9, "closed phase learns nothing");
        ilc.reset();
        assert!(ilc.feedforward().iter().all(|&u| u == 0.0));
    }

    #[test]
    fn settings_out_of_range_are_rejected_by_name() {
        let good = IlcSettings::from_rules(&Params::default());
        good.validate().unwrap();
        for (bad, name) in [
            (IlcSettings { lead_ticks: -1.0, ..good }, "ilc.lead_ticks"),
            (IlcSettings { lead_ticks: 1e9, ..good }, "ilc.lead_ticks"),
            (IlcSettings { learning_gain: f64::NAN, ..good }, "ilc.learning_gain"),
            (IlcSettings { q_filter_deg: 0.0, ..good }, "ilc.q_filter_deg"),
        ] {
            assert!(matches!(bad.validate(), Err(Error::InvalidInput { name: n, .. }) if n == name), "{name}");
        }
    }
}
