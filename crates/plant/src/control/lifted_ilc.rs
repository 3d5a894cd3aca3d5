//! Norm-optimal iterative learning control on the lifted closed loop: the
//! model-based learning law of BIF+ILC (`ilc_law = "norm-optimal"`).
//!
//! The feed-forward is a piecewise-linear profile over crank angle, `knots`
//! values evenly spaced over the open event's window (from
//! [`BEFORE_OPENING_DEG`] before the reference opens to [`AFTER_CLOSING_DEG`]
//! after it closes, 0 at both ends and outside), added to BIF's opening x_v
//! before the dead-zone inverse, as the P-type law's is. The error record of
//! a cycle is the mean lift error e = x_1d - y \[mm\] in `2 knots` bins over
//! the same window, taken on the *measured* lift: the sensor's noise is zero
//! mean and averages out over a bin's ticks and over cycles, while the
//! estimator's lift carries the nominal model's bias on a mismatched plant.
//! The window includes the closed phase after the reference returns to 0, so
//! a valve still off its seat there is an error the law corrects (the late
//! closing).
//!
//! The lifted model G (bins x knots) is the change of the error record per
//! unit of each knot, identified once per operating point by perturbing the
//! nominal closed loop (BIF on the controller's nominal plant, ideal
//! sensors; `closed_loop::lifted`). The update after each cycle j is the
//! norm-optimal one (Amann, Owens and Rogers, "Iterative learning control
//! for discrete-time systems with exponential rate of convergence", IEE
//! Proc. Control Theory Appl. 143(2), 1996), which minimizes
//! ||e_j+1||^2 + ||u_j+1 - u_j||^2_R on the model:
//!
//! u_j+1 = u_j + beta L e_j, with L = -(G^T G + R)^-1 G^T,
//!
//! R = rho (trace(G^T G) / knots) I, rho the `effort_weight` and beta the
//! `learning_step` (beta < 1 averages the noise of e_j over about 1 / beta
//! cycles). The matrix product runs once per cycle, off the tick path, into
//! buffers allocated when the law is built: no tick allocates.

use serde::{Deserialize, Serialize};

use crate::error::{closed_range, Error, Result};
use crate::reference::{CycleAt, CycleSpec, LiftSchedule};

/// The profile's window starts this long before the reference opens \[deg CA\]
/// (the valve's and the hydraulics' delay: a command shows in the lift later).
pub const BEFORE_OPENING_DEG: f64 = 10.0;
/// ... and ends this long after it closes \[deg CA\]: the landing and the
/// late closing (BIF's latest, 20 ms at 1200 r/min, is 144 deg CA; the
/// profile's last knots act on the part of it where the valve still moves).
pub const AFTER_CLOSING_DEG: f64 = 90.0;
/// Error bins per knot.
pub const BINS_PER_KNOT: usize = 2;
/// Largest |u_ff| of the profile \[valve units\]: the residual range of the
/// `-v2` and `-v3` ids (a residual action of 1 is 1 valve unit).
pub const FEEDFORWARD_LIMIT: f64 = 1.0;
/// The most knots of a profile.
pub const MAX_KNOTS: usize = 400;
const MM: f64 = 1e-3;

/// Which learning law BIF+ILC uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum IlcLawKind {
    /// The P-type law with a lead and a Q-filter ([`super::ilc`]); the law of
    /// every id up to `-v3`.
    #[default]
    #[serde(rename = "p-type")]
    PType,
    /// The norm-optimal law on the identified lifted model (this module).
    #[serde(rename = "norm-optimal")]
    NormOptimal,
}

/// The learning law and the norm-optimal law's settings (assumed, not
/// tuned: docs/controllers.md says how they were chosen).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IlcLaw {
    pub kind: IlcLawKind,
    /// Knots of the feed-forward profile over the window, in [2, 400]
    /// (default 50: doubling them changes the oracle's RMS by under 10 %).
    pub knots: usize,
    /// rho, the weight of the update's size against the predicted error, in
    /// [0, 1e3] (relative to the mean of diag(G^T G); default 0.01).
    pub effort_weight: f64,
    /// beta, the share of the norm-optimal update applied per cycle, in
    /// (0, 1] (default 0.25).
    pub learning_step: f64,
    /// Q's weight of the error where the reference approaches the seat
    /// (`closed_loop::lifted::bin_weights`; 1 elsewhere), in [0, 1e4]
    /// (default 0.1: the linear model does not see the seat, so a full
    /// weight there makes the law cut the slow approach and slam the valve).
    pub landing_weight: f64,
    /// Below this reference lift on the closing ramp the landing weight
    /// applies \[mm\], in [0, 20] (default 3).
    pub landing_lift_mm: f64,
    /// Perturbation of one knot in the identification \[valve units\], in
    /// [1e-4, 0.5] (default 0.05).
    pub identification_step: f64,
}

impl Default for IlcLaw {
    fn default() -> Self {
        Self {
            kind: IlcLawKind::PType,
            knots: 50,
            effort_weight: 0.1,
            learning_step: 0.25,
            landing_weight: 0.1,
            landing_lift_mm: 3.0,
            identification_step: 0.05,
        }
    }
}

impl IlcLaw {
    /// The defaults of `kind`.
    pub fn of(kind: IlcLawKind) -> Self {
        Self { kind, ..Self::default() }
    }

    /// Whether these are the defaults: the P-type law, the law of every id
    /// (left out of configurations and snapshots).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    pub fn validate(&self) -> Result<()> {
        if !(2..=MAX_KNOTS).contains(&self.knots) {
            return Err(Error::InvalidInput {
                name: "ilc_law.knots",
                value: self.knots as f64,
                allowed: format!("an integer in [2, {MAX_KNOTS}]").into(),
            });
        }
        for (name, value, lo, hi, unit, open_low) in [
            ("ilc_law.effort_weight", self.effort_weight, 0.0, 1e3, "", false),
            ("ilc_law.learning_step", self.learning_step, 0.0, 1.0, "", true),
            ("ilc_law.landing_weight", self.landing_weight, 0.0, 1e4, "", false),
            ("ilc_law.landing_lift_mm", self.landing_lift_mm, 0.0, 20.0, "mm", false),
            ("ilc_law.identification_step", self.identification_step, 1e-4, 0.5, "valve units", false),
        ] {
            let inside = value.is_finite() && value <= hi && if open_low { value > lo } else { value >= lo };
            if !inside {
                let allowed = if open_low { format!("in ({lo}, {hi}]").into() } else { closed_range(lo, hi, unit) };
                return Err(Error::InvalidInput { name, value, allowed });
            }
        }
        Ok(())
    }
}

/// Where the profile and the error record lie in a cycle: the window over
/// crank angle, its knots and its bins.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lifting {
    /// Window \[deg CA from cycle start\].
    pub start_deg: f64,
    pub end_deg: f64,
    pub knots: usize,
}

impl Lifting {
    /// The window of `spec`'s open event.
    pub fn of(spec: &CycleSpec, knots: usize) -> Self {
        Self {
            start_deg: spec.open_angle_deg - BEFORE_OPENING_DEG,
            end_deg: spec.open_angle_deg + spec.duration_deg + AFTER_CLOSING_DEG,
            knots,
        }
    }

    pub fn bins(&self) -> usize {
        self.knots * BINS_PER_KNOT
    }

    /// The profile's value at crank angle `theta`: linear between knots,
    /// 0 at the window's ends and outside it.
    #[inline]
    pub fn feedforward(&self, profile: &[f64], theta: f64) -> f64 {
        let spacing = (self.end_deg - self.start_deg) / (self.knots + 1) as f64;
        let x = (theta - self.start_deg) / spacing;
        if !(x > 0.0 && x < (self.knots + 1) as f64) {
            return 0.0;
        }
        let node = x.floor() as usize; // in 0..=knots
        let w = x - node as f64;
        let at = |j: usize| if j == 0 || j > self.knots { 0.0 } else { profile[j - 1] };
        at(node) * (1.0 - w) + at(node + 1) * w
    }

    /// The error bin of crank angle `theta`, if inside the window.
    #[inline]
    pub fn bin(&self, theta: f64) -> Option<usize> {
        let x = (theta - self.start_deg) / (self.end_deg - self.start_deg) * self.bins() as f64;
        (x >= 0.0 && x < self.bins() as f64).then_some(x as usize)
    }
}

/// The identified lifted model of one operating point and the learning
/// matrix built from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LiftedModel {
    pub lifting: Lifting,
    /// The operating point it was identified at.
    pub spec: CycleSpec,
    /// G, row-major (bins x knots): d(mean error of a bin \[mm\]) / d(knot \[valve unit\]).
    pub g: Vec<f64>,
    /// Q, the weight of each bin's error.
    pub weights: Vec<f64>,
    /// L = -(G^T Q G + R)^-1 G^T Q, row-major (knots x bins).
    pub learning: Vec<f64>,
}

/// The learning state of the norm-optimal law: the profile, the running
/// cycle's error record and the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LiftedIlc {
    pub law: IlcLaw,
    lifting: Lifting,
    /// None: the profile is held as it is (the identification's runs).
    model: Option<LiftedModel>,
    /// u_ff per knot \[valve units\].
    profile: Vec<f64>,
    error_sum: Vec<f64>,
    error_count: Vec<u32>,
    /// The mean error per bin of the last finished cycle \[mm\].
    last_error: Vec<f64>,
    cycle: Option<CycleAt>,
}

impl LiftedIlc {
    /// The law learning with `model`, from a profile of 0.
    pub fn learning(law: IlcLaw, model: LiftedModel) -> Self {
        let mut ilc = Self::held(law, model.lifting, vec![0.0; model.lifting.knots]);
        ilc.model = Some(model);
        ilc
    }

    /// `profile` applied every cycle, nothing learned (identification).
    pub fn held(law: IlcLaw, lifting: Lifting, profile: Vec<f64>) -> Self {
        let bins = lifting.bins();
        Self {
            law,
            lifting,
            model: None,
            error_sum: vec![0.0; bins],
            error_count: vec![0; bins],
            last_error: vec![0.0; bins],
            profile,
            cycle: None,
        }
    }

    pub fn model(&self) -> Option<&LiftedModel> {
        self.model.as_ref()
    }

    /// The learned profile \[valve units per knot\].
    pub fn profile(&self) -> &[f64] {
        &self.profile
    }

    /// The mean lift error per bin of the last finished cycle \[mm\].
    pub fn last_error(&self) -> &[f64] {
        &self.last_error
    }

    /// Forgets what was learned (a held profile is kept).
    pub fn reset(&mut self) {
        if self.model.is_some() {
            self.profile.fill(0.0);
        }
        self.error_sum.fill(0.0);
        self.error_count.fill(0);
        self.last_error.fill(0.0);
        self.cycle = None;
    }

    /// Records this tick's error and returns the feed-forward for it.
    #[inline]
    pub fn command(&mut self, t: f64, lift: f64, schedule: &LiftSchedule) -> f64 {
        let cycle = schedule.cycle_at(t);
        if self.cycle.map(|c| c.index) != Some(cycle.index) {
            if self.cycle.is_some() {
                self.learn();
            }
            self.cycle = Some(cycle);
        }
        let theta = cycle.crank_angle(t);
        if let Some(bin) = self.lifting.bin(theta) {
            self.error_sum[bin] += (cycle.spec.sample(theta).lift - lift) / MM;
            self.error_count[bin] += 1;
        }
        self.lifting.feedforward(&self.profile, theta)
    }

    /// End of a cycle: the mean error per bin, then u += beta L e.
    fn learn(&mut self) {
        for ((mean, sum), &count) in self.last_error.iter_mut().zip(&mut self.error_sum).zip(&self.error_count) {
            *mean = if count > 0 { *sum / f64::from(count) } else { 0.0 };
            *sum = 0.0;
        }
        self.error_count.fill(0);
        let Some(model) = &self.model else { return };
        let bins = self.lifting.bins();
        for (u, row) in self.profile.iter_mut().zip(model.learning.chunks_exact(bins)) {
            let du: f64 = row.iter().zip(&self.last_error).map(|(l, e)| l * e).sum();
            *u = (*u + self.law.learning_step * du).clamp(-FEEDFORWARD_LIMIT, FEEDFORWARD_LIMIT);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_profile_is_linear_between_knots_and_zero_outside() {
        let lifting = Lifting { start_deg: 100.0, end_deg: 130.0, knots: 2 };
        let profile = [1.0, -2.0];
        assert_eq!(lifting.feedforward(&profile, 99.0), 0.0);
        assert_eq!(lifting.feedforward(&profile, 110.0), 1.0);
        assert_eq!(lifting.feedforward(&profile, 120.0), -2.0);
        assert!((lifting.feedforward(&profile, 115.0) + 0.5).abs() < 1e-12);
        assert!((lifting.feedforward(&profile, 105.0) - 0.5).abs() < 1e-12);
        assert_eq!(lifting.feedforward(&profile, 131.0), 0.0);
        assert_eq!(lifting.bin(100.0), Some(0));
        assert_eq!(lifting.bin(129.9), Some(3));
        assert_eq!(lifting.bin(130.0), None);
    }

    #[test]
    fn bad_settings_are_refused_by_name() {
        let good = IlcLaw::of(IlcLawKind::NormOptimal);
        good.validate().unwrap();
        for (bad, name) in [
            (IlcLaw { knots: 1, ..good }, "ilc_law.knots"),
            (IlcLaw { knots: 100_000, ..good }, "ilc_law.knots"),
            (IlcLaw { effort_weight: f64::NAN, ..good }, "ilc_law.effort_weight"),
            (IlcLaw { learning_step: 0.0, ..good }, "ilc_law.learning_step"),
            (IlcLaw { learning_step: 1.5, ..good }, "ilc_law.learning_step"),
            (IlcLaw { identification_step: -1.0, ..good }, "ilc_law.identification_step"),
        ] {
            assert!(matches!(bad.validate(), Err(Error::InvalidInput { name: n, .. }) if n == name), "{name}");
        }
    }
}
