//! Layer 2, the lift reference: reference engine-valve lifts (Fig. 2,
//! section 2), the tuned reference of eqs. (18)-(20), the paper's cycle
//! schedules ([`paper`]) and level crossings ([`crossings`]).
//!
//! One engine cycle is 720 deg CA and lasts 120/rpm s. Within it the valve
//! opens at `open_angle_deg`, rises over `ramp_deg` deg CA, dwells at
//! `max_lift_m` and closes over `ramp_deg` deg CA, `duration_deg` deg CA after
//! opening. The ramps are
//! the quintic (3-4-5) polynomial s(r) = 10 r^3 - 15 r^4 + 6 r^5, which is C2:
//! lift, velocity and acceleration are continuous (the controller
//! differentiates the reference twice, eq. 30); the jerk it also uses (for the
//! time derivative of alpha_2, eq. 39) is bounded.

pub mod crossings;
pub mod paper;

use std::borrow::Cow;
use std::sync::atomic::AtomicU64;
use std::sync::atomic::Ordering::Relaxed;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Degrees of crank angle in one four-stroke engine cycle.
pub const CYCLE_DEG: f64 = 720.0;

/// Crank speed in deg CA per second at `rpm` r/min (360 deg per revolution).
#[inline]
pub fn deg_per_second(rpm: f64) -> f64 {
    6.0 * rpm
}

/// The lift event of one engine cycle. Each field is also read under its
/// name without the unit (`max_lift`, `open_angle`, `duration`, `ramp`), so
/// that schedules and policy files written with those names read the same.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CycleSpec {
    /// Engine speed \[r/min\] (paper: 120-1200).
    pub rpm: f64,
    /// Maximum lift \[m\] (paper: 5-12 mm).
    #[serde(alias = "max_lift")]
    pub max_lift_m: f64,
    /// Crank angle of the start of opening \[deg CA from cycle start\].
    #[serde(alias = "open_angle")]
    pub open_angle_deg: f64,
    /// Opening duration \[deg CA\] (paper: 220-300).
    #[serde(alias = "duration")]
    pub duration_deg: f64,
    /// Length of each ramp \[deg CA\] (paper: 80 deg CA minimum movement time).
    #[serde(alias = "ramp")]
    pub ramp_deg: f64,
}

impl CycleSpec {
    /// The paper's event: opening at 90 deg CA, 240 deg CA open, 80 deg CA
    /// ramps (at 1200 r/min and 12 mm the peak speed is 2.0 m/s, the
    /// "about 2 m/s" of section 5).
    pub fn paper(rpm: f64, max_lift_m: f64) -> Self {
        Self { rpm, max_lift_m, open_angle_deg: 90.0, duration_deg: 240.0, ramp_deg: 80.0 }
    }

    pub fn validate(&self) -> Result<()> {
        let check = |name: &'static str, value: f64, ok: bool, allowed: Cow<'static, str>| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(Error::InvalidInput { name, value, allowed })
            }
        };
        check("rpm", self.rpm, self.rpm > 0.0, "finite and > 0 r/min".into())?;
        check("max_lift_m", self.max_lift_m, self.max_lift_m > 0.0, "finite and > 0 m".into())?;
        check("ramp_deg", self.ramp_deg, self.ramp_deg > 0.0, "finite and > 0 deg CA".into())?;
        let duration_ok = self.duration_deg >= 2.0 * self.ramp_deg;
        check("duration_deg", self.duration_deg, duration_ok, "finite and >= 2 * ramp_deg deg CA".into())?;
        check(
            "open_angle_deg",
            self.open_angle_deg,
            self.open_angle_deg >= 0.0 && self.open_angle_deg + self.duration_deg <= CYCLE_DEG,
            format!("finite, >= 0, with open_angle_deg + duration_deg <= {CYCLE_DEG} deg CA").into(),
        )
    }

    /// Cycle period \[s\].
    pub fn period(&self) -> f64 {
        CYCLE_DEG / deg_per_second(self.rpm)
    }

    /// Crank angles where the reference passes half its maximum lift, rising
    /// and falling \[deg CA from cycle start\].
    pub fn half_lift_angles(&self) -> (f64, f64) {
        let up = self.open_angle_deg + 0.5 * self.ramp_deg;
        (up, self.open_angle_deg + self.duration_deg - 0.5 * self.ramp_deg)
    }

    /// Lift and its time derivatives at crank angle `theta` of this cycle.
    #[inline]
    pub fn sample(&self, theta: f64) -> RefSample {
        let phase = theta - self.open_angle_deg;
        if phase <= 0.0 || phase >= self.duration_deg {
            return RefSample::default();
        }
        let rate = deg_per_second(self.rpm) / self.ramp_deg; // d r / dt of the ramp coordinate
        let (r, sign) = if phase < self.ramp_deg {
            (phase / self.ramp_deg, 1.0)
        } else if phase > self.duration_deg - self.ramp_deg {
            ((self.duration_deg - phase) / self.ramp_deg, -1.0)
        } else {
            return RefSample { lift: self.max_lift_m, ..RefSample::default() };
        };
        let r2 = r * r;
        let h = self.max_lift_m;
        RefSample {
            lift: h * r2 * r * (10.0 - 15.0 * r + 6.0 * r2),
            velocity: sign * h * rate * 30.0 * r2 * (1.0 - r) * (1.0 - r),
            acceleration: h * rate * rate * 60.0 * r * (1.0 - 3.0 * r + 2.0 * r2),
            jerk: sign * h * rate * rate * rate * 60.0 * (1.0 - 6.0 * r + 6.0 * r2),
        }
    }
}

/// Reference lift and derivatives at one instant (SI).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefSample {
    pub lift: f64,
    pub velocity: f64,
    pub acceleration: f64,
    pub jerk: f64,
}

/// Which cycle an instant belongs to.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CycleAt {
    /// 0-based engine cycle index.
    pub index: u64,
    /// Start time of the cycle \[s\].
    pub start: f64,
    /// The cycle's lift event.
    pub spec: CycleSpec,
}

impl CycleAt {
    /// Crank angle of time `t` within this cycle \[deg CA\].
    #[inline]
    pub fn crank_angle(&self, t: f64) -> f64 {
        (t - self.start) * deg_per_second(self.spec.rpm)
    }

    /// The untuned reference at time `t` of this cycle: what
    /// [`LiftSchedule::sample`] gives where `t` lies in it.
    #[inline]
    pub fn sample(&self, t: f64) -> RefSample {
        self.spec.sample(self.crank_angle(t))
    }
}

/// A sequence of engine cycles; after the last listed cycle the last one
/// repeats forever. One entry gives the paper's steady cases; several give
/// cycle-to-cycle changes of lift and engine speed (transient cases 3, 4).
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct LiftSchedule {
    cycles: Vec<CycleSpec>,
    starts: Vec<f64>,
    /// The index of the cycle [`cycle_at`](Self::cycle_at) found last: a
    /// closed loop asks for the same cycle tick after tick, which is then
    /// confirmed by comparisons instead of found again by a division and a
    /// `floor` (the same values: see `cached_cycle`). Atomic so that a
    /// schedule stays `Sync`; a relaxed load or store is a plain move.
    #[serde(skip)]
    last_found: AtomicU64,
}

impl Clone for LiftSchedule {
    fn clone(&self) -> Self {
        Self {
            cycles: self.cycles.clone(),
            starts: self.starts.clone(),
            last_found: AtomicU64::new(self.last_found.load(Relaxed)),
        }
    }
}

/// Two schedules are equal when their cycles are: the lookup cache is not part of one.
impl PartialEq for LiftSchedule {
    fn eq(&self, other: &Self) -> bool {
        self.cycles == other.cycles && self.starts == other.starts
    }
}

impl LiftSchedule {
    pub fn new(cycles: Vec<CycleSpec>) -> Result<Self> {
        if cycles.is_empty() {
            return Err(Error::InvalidInput { name: "schedule", value: 0.0, allowed: "at least one cycle".into() });
        }
        for c in &cycles {
            c.validate()?;
        }
        let mut starts = Vec::with_capacity(cycles.len());
        let mut t = 0.0;
        for c in &cycles {
            starts.push(t);
            t += c.period();
        }
        Ok(Self { cycles, starts, last_found: AtomicU64::new(0) })
    }

    pub fn steady(spec: CycleSpec) -> Result<Self> {
        Self::new(vec![spec])
    }

    pub fn cycles(&self) -> &[CycleSpec] {
        &self.cycles
    }

    /// The cycle containing time `t` (t < 0 belongs to cycle 0).
    #[inline]
    pub fn cycle_at(&self, t: f64) -> CycleAt {
        if let Some(cycle) = self.cached_cycle(self.last_found.load(Relaxed), t) {
            return cycle;
        }
        let cycle = self.find_cycle(t);
        self.last_found.store(cycle.index, Relaxed);
        cycle
    }

    /// Cycle `index` if `t` certainly lies in it, with the values
    /// [`find_cycle`](Self::find_cycle) gives; None where that is not certain.
    /// A listed cycle is confirmed by the comparisons its search makes. A
    /// repeat of the last one is confirmed when `t` lies inside it by more
    /// than a margin at both ends: a 1e-9 share of the period, plus a 1e-12
    /// share of the time since the last listed cycle began, far above the
    /// rounding of the search's subtraction and division (a few 1e-16 of
    /// that time), so that its `floor` would give the same count; the start
    /// is then computed by the search's formula.
    #[inline]
    fn cached_cycle(&self, index: u64, t: f64) -> Option<CycleAt> {
        let last = self.cycles.len() - 1;
        if let Ok(listed) = usize::try_from(index) {
            if listed < last {
                let inside = self.starts[listed] <= t && t < self.starts[listed + 1];
                return inside.then(|| CycleAt { index, start: self.starts[listed], spec: self.cycles[listed] });
            }
        }
        let spec = self.cycles[last];
        let period = spec.period();
        let extra = (index - last as u64) as f64;
        let since_last = t - self.starts[last];
        let into = since_last - extra * period;
        let margin = 1e-9 * period + 1e-12 * since_last.abs();
        (into > margin && into < period - margin).then(|| CycleAt {
            index,
            start: self.starts[last] + extra * period,
            spec,
        })
    }

    /// The cycle containing time `t`, searched for.
    fn find_cycle(&self, t: f64) -> CycleAt {
        let last = self.cycles.len() - 1;
        let listed = self.starts.partition_point(|&s| s <= t).saturating_sub(1);
        if listed < last {
            return CycleAt { index: listed as u64, start: self.starts[listed], spec: self.cycles[listed] };
        }
        let spec = self.cycles[last];
        let period = spec.period();
        let extra = ((t - self.starts[last]) / period).floor().max(0.0);
        CycleAt { index: last as u64 + extra as u64, start: self.starts[last] + extra * period, spec }
    }

    /// Start time of cycle `index` \[s\].
    pub fn cycle_start(&self, index: u64) -> f64 {
        let last = self.cycles.len() - 1;
        match usize::try_from(index) {
            Ok(i) if i <= last => self.starts[i],
            _ => self.starts[last] + (index - last as u64) as f64 * self.cycles[last].period(),
        }
    }

    /// The untuned reference x_1d and its derivatives at time `t`.
    #[inline]
    pub fn sample(&self, t: f64) -> RefSample {
        self.cycle_at(t).sample(t)
    }

    /// The tuned reference x_1d'(t) = x_1d(t + tau / (6 rpm)) of eqs. (18)-(20):
    /// the sample shift k_tau = k_r tau with k_r = sr / (6 rpm), taken here as
    /// the exact time shift it stands for, so no rounding to whole samples.
    /// `now` is the cycle of `t` ([`cycle_at`](Self::cycle_at)), whose
    /// engine speed converts the shift; a caller that has it already saves
    /// the lookup.
    #[inline]
    pub fn sample_advanced(&self, now: &CycleAt, t: f64, tau_deg: f64) -> RefSample {
        self.sample(t + tau_deg / deg_per_second(now.spec.rpm))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `cycle_at` (with its cache) gives what the search gives, bit for bit,
    /// tick after tick across cycle ends, at cycle ends exactly, at jumps back
    /// and forth, before 0 and far out, on a steady and a changing schedule.
    #[test]
    fn the_cached_cycle_is_the_searched_one() {
        let steady = LiftSchedule::steady(spec()).unwrap();
        let changing =
            LiftSchedule::new(vec![spec(), CycleSpec::paper(120.0, 0.008), CycleSpec::paper(600.0, 0.005)]).unwrap();
        for schedule in [&steady, &changing] {
            let mut times: Vec<f64> = (0..400_000).map(|k| k as f64 * 20e-6 - 0.01).collect();
            for index in 0..200 {
                let start = schedule.cycle_start(index);
                times.extend([start, start.next_down(), start.next_up(), start + 1e-12, start - 1e-12]);
            }
            times.extend([1e3, 0.05, 1e6 + 0.05, 7.3, -5.0, 1e9, 3.0, f64::MIN_POSITIVE]);
            for t in times {
                let (cached, searched) = (schedule.cycle_at(t), schedule.find_cycle(t));
                assert_eq!(cached.index, searched.index, "t = {t}");
                assert_eq!(cached.start.to_bits(), searched.start.to_bits(), "t = {t}");
                assert_eq!(cached.spec, searched.spec, "t = {t}");
            }
        }
    }

    fn spec() -> CycleSpec {
        CycleSpec::paper(1200.0, 0.012)
    }

    #[test]
    fn derivatives_are_consistent_and_continuous() {
        let s = spec();
        let dps = deg_per_second(s.rpm);
        let d_theta = 1e-4;
        let dt = d_theta / dps;
        let mut theta = 0.0;
        while theta < 720.0 {
            let a = s.sample(theta);
            let b = s.sample(theta + d_theta);
            let tol = |x: f64| 1e-5 * x.abs().max(1.0);
            assert!(((b.lift - a.lift) / dt - 0.5 * (a.velocity + b.velocity)).abs() < tol(a.velocity) * 10.0);
            assert!(
                ((b.velocity - a.velocity) / dt - 0.5 * (a.acceleration + b.acceleration)).abs()
                    < tol(a.acceleration) * 10.0
            );
            // C2: no jumps in lift, velocity or acceleration.
            assert!((b.lift - a.lift).abs() < 1e-6);
            assert!((b.velocity - a.velocity).abs() < 1e-3);
            assert!((b.acceleration - a.acceleration).abs() < 1.0);
            theta += 0.37;
        }
        let peak = (0..7200).map(|i| s.sample(i as f64 * 0.1).velocity.abs()).fold(0.0, f64::max);
        assert!((peak - 2.025).abs() < 0.01, "peak velocity {peak}");
        assert_eq!(s.sample(200.0).lift, 0.012);
        let (up, down) = s.half_lift_angles();
        assert!((s.sample(up).lift - 0.006).abs() < 1e-12);
        assert!((s.sample(down).lift - 0.006).abs() < 1e-12);
    }

    #[test]
    fn schedule_repeats_the_last_cycle_and_shifts_in_crank_angle() {
        let slow = CycleSpec::paper(120.0, 0.008);
        let schedule = LiftSchedule::new(vec![spec(), slow]).unwrap();
        assert_eq!(schedule.cycle_at(0.05).index, 0);
        let c = schedule.cycle_at(0.1 + 2.5);
        assert_eq!((c.index, c.start), (3, 0.1 + 2.0));
        assert_eq!(schedule.cycle_start(3), 2.1);
        assert_eq!(c.spec, slow);
        // Advancing by tau deg CA equals sampling tau deg later.
        let t = 0.01;
        let advanced = schedule.sample_advanced(&schedule.cycle_at(t), t, 10.0);
        assert_eq!(advanced, schedule.sample(t + 10.0 / 7200.0));
    }

    #[test]
    fn specs_written_with_the_unit_less_names_read_the_same() {
        let old = r#"{"rpm": 1200.0, "max_lift": 0.012, "open_angle": 90.0, "duration": 240.0, "ramp": 80.0}"#;
        assert_eq!(serde_json::from_str::<CycleSpec>(old).unwrap(), spec());
        let written = serde_json::to_string(&spec()).unwrap();
        assert_eq!(
            written,
            r#"{"rpm":1200.0,"max_lift_m":0.012,"open_angle_deg":90.0,"duration_deg":240.0,"ramp_deg":80.0}"#
        );
        assert_eq!(serde_json::from_str::<CycleSpec>(&written).unwrap(), spec());
    }

    #[test]
    fn invalid_specs_are_rejected_by_name() {
        let mut s = spec();
        s.duration_deg = 100.0;
        let err = LiftSchedule::steady(s).unwrap_err();
        assert!(matches!(err, Error::InvalidInput { name: "duration_deg", .. }), "{err}");
        s = spec();
        s.rpm = f64::NAN;
        assert!(matches!(LiftSchedule::steady(s).unwrap_err(), Error::InvalidInput { name: "rpm", .. }));
        assert!(LiftSchedule::new(vec![]).is_err());
    }
}
