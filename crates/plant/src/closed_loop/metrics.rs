//! Per-cycle tracking metrics, computed as the cycle runs (no storage), and
//! the valve event's spec they are judged by. Tracking error is always the
//! true lift minus the untuned reference x_1d.

use serde::{Deserialize, Serialize};

use crate::reference::crossings::{HalfLiftCrossings, OFF_SEAT_LIFT};
use crate::reference::{deg_per_second, CycleAt};

/// The default limit on the hardest landing of a cycle, and of the landing
/// cost: 0.3 m/s \[m/s\]. Electro-hydraulic valve trains are designed to seat
/// at a few tenths of a m/s (a cam's closing ramp seats at about 0.2-0.5 m/s);
/// above that, seat wear and noise grow with the impact energy, i.e. with v^2.
pub const DEFAULT_LANDING_SPEED_LIMIT: f64 = 0.3;

/// The default limit on late closing \[deg CA\]. Assumed: no published
/// closing-timing tolerance of a camless valve train was found; 10 deg CA is
/// a coarse timing error for a cam-driven valve event, and at 1200 r/min it
/// is 1.4 ms.
pub const DEFAULT_LATE_CLOSING_LIMIT_DEG: f64 = 10.0;

/// What a valve event must do, besides tracking the lift: land softly, close
/// on time and stay on its seat once it has landed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ValveEventSpec {
    /// Hardest landing allowed in a cycle \[m/s\].
    pub landing_speed_limit: f64,
    /// Late closing allowed in a cycle \[deg CA\].
    pub late_closing_limit_deg: f64,
}

impl Default for ValveEventSpec {
    fn default() -> Self {
        Self {
            landing_speed_limit: DEFAULT_LANDING_SPEED_LIMIT,
            late_closing_limit_deg: DEFAULT_LATE_CLOSING_LIMIT_DEG,
        }
    }
}

impl ValveEventSpec {
    /// Whether a cycle meets every limit: its hardest landing and its late
    /// closing within theirs (a cycle whose reference did not close has no
    /// late closing to judge), and no bounce (no lift above [`OFF_SEAT_LIFT`]
    /// after the first touchdown).
    pub fn met_by(&self, landing_speed: f64, late_closing_deg: Option<f64>, bounce: f64) -> bool {
        landing_speed <= self.landing_speed_limit
            && late_closing_deg.is_none_or(|late| late <= self.late_closing_limit_deg)
            && bounce <= OFF_SEAT_LIFT
    }
}

/// Tracking quality of one engine cycle (SI; delays in deg CA).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CycleMetrics {
    /// 0-based engine cycle index.
    pub cycle: u64,
    /// Engine speed \[r/min\].
    pub rpm: f64,
    /// Reference maximum lift \[m\].
    pub max_lift: f64,
    /// max |y - x_1d| \[m\].
    pub max_abs_error: f64,
    /// RMS of y - x_1d over the cycle \[m\].
    pub rms_error: f64,
    /// Peak lift above the reference maximum, 0 if none \[m\].
    pub overshoot: f64,
    /// Largest landing speed on the seat in the cycle \[m/s\], 0 if it did not land.
    pub seating_velocity: f64,
    /// Whether the valve landed on the seat during the cycle.
    pub landed: bool,
    /// Lag of the lift behind x_1d at half lift while opening \[deg CA\].
    pub opening_delay_deg: Option<f64>,
    /// Lag at half lift while closing \[deg CA\].
    pub closing_delay_deg: Option<f64>,
    /// Mean of the opening and closing delays \[deg CA\].
    pub delay_deg: Option<f64>,
    /// RMS of the valve command u \[valve units\] (control effort).
    pub command_rms: f64,
    /// Late closing: from the reference's return to 0 until the valve was
    /// last off its seat (lift above [`OFF_SEAT_LIFT`]) in the cycle \[ms\];
    /// 0 if it was seated by then, None if the reference did not close in the cycle.
    #[serde(default)]
    pub late_closing_ms: Option<f64>,
    /// The late closing in crank angle \[deg CA\].
    #[serde(default)]
    pub late_closing_deg: Option<f64>,
    /// Bounce: the highest lift after the first touchdown while the reference
    /// is at 0 \[mm\]; 0 if the valve did not land after the reference closed.
    #[serde(default)]
    pub bounce_mm: f64,
    /// Whether the cycle met its [`ValveEventSpec`].
    #[serde(default)]
    pub spec_met: bool,
}

impl CycleMetrics {
    /// Names of [`CycleMetrics::to_array`]'s entries (SI, delays in deg CA).
    pub const NAMES: [&'static str; 16] = [
        "cycle",
        "rpm",
        "max_lift",
        "max_abs_error",
        "rms_error",
        "overshoot",
        "seating_velocity",
        "landed",
        "opening_delay_deg",
        "closing_delay_deg",
        "delay_deg",
        "command_rms",
        "late_closing_ms",
        "late_closing_deg",
        "bounce_mm",
        "spec_met",
    ];

    /// The metrics as numbers, in the order of [`CycleMetrics::NAMES`]:
    /// `landed` and `spec_met` as 0/1, a delay or late closing that could not
    /// be measured as NaN.
    pub fn to_array(&self) -> [f64; 16] {
        let delay = |d: Option<f64>| d.unwrap_or(f64::NAN);
        [
            self.cycle as f64,
            self.rpm,
            self.max_lift,
            self.max_abs_error,
            self.rms_error,
            self.overshoot,
            self.seating_velocity,
            f64::from(u8::from(self.landed)),
            delay(self.opening_delay_deg),
            delay(self.closing_delay_deg),
            delay(self.delay_deg),
            self.command_rms,
            delay(self.late_closing_ms),
            delay(self.late_closing_deg),
            self.bounce_mm,
            f64::from(u8::from(self.spec_met)),
        ]
    }
}

/// Accumulates one cycle's metrics tick by tick.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CycleAccumulator {
    cycle: CycleAt,
    samples: u64,
    sum_sq_error: f64,
    max_abs_error: f64,
    peak_lift: f64,
    max_landing: Option<f64>,
    sum_sq_command: f64,
    crossings: HalfLiftCrossings,
    reference_opened: bool,
    /// When the reference returned to 0 after opening, and when the valve
    /// was last off its seat after that \[s\].
    reference_closed_at: Option<f64>,
    last_off_seat: Option<f64>,
    /// Whether the valve has landed since the reference closed, and its
    /// highest lift since then \[m\].
    touched_down: bool,
    bounce: f64,
}

impl CycleAccumulator {
    pub fn new(cycle: CycleAt) -> Self {
        Self {
            cycle,
            samples: 0,
            sum_sq_error: 0.0,
            max_abs_error: 0.0,
            peak_lift: 0.0,
            max_landing: None,
            sum_sq_command: 0.0,
            crossings: HalfLiftCrossings::new(cycle.spec.max_lift_m),
            reference_opened: false,
            reference_closed_at: None,
            last_off_seat: None,
            touched_down: false,
            bounce: 0.0,
        }
    }

    pub fn cycle(&self) -> &CycleAt {
        &self.cycle
    }

    /// When the reference returned to 0 after opening in this cycle \[s\].
    pub fn reference_closed_at(&self) -> Option<f64> {
        self.reference_closed_at
    }

    /// Adds the state at the end of a tick.
    #[inline]
    pub fn observe(&mut self, t: f64, lift: f64, reference: f64, command: f64, landing: Option<f64>) {
        let error = lift - reference;
        self.samples += 1;
        self.sum_sq_error += error * error;
        self.max_abs_error = self.max_abs_error.max(error.abs());
        self.peak_lift = self.peak_lift.max(lift);
        self.sum_sq_command += command * command;
        if let Some(v) = landing {
            self.max_landing = Some(self.max_landing.map_or(v, |m| m.max(v)));
        }
        self.crossings.observe(t, lift);
        if reference > 0.0 {
            self.reference_opened = true;
        } else if self.reference_opened && self.reference_closed_at.is_none() {
            self.reference_closed_at = Some(t);
        }
        if self.reference_closed_at.is_some() {
            if lift > OFF_SEAT_LIFT {
                self.last_off_seat = Some(t);
            }
            if self.touched_down && reference == 0.0 {
                self.bounce = self.bounce.max(lift);
            }
            self.touched_down |= landing.is_some();
        }
    }

    /// The cycle's metrics, judged by `spec`.
    pub fn finish(&self, spec: &ValveEventSpec) -> CycleMetrics {
        let n = self.samples.max(1) as f64;
        let (opening, closing) = self.crossings.delays_deg(&self.cycle);
        let late_closing = self.reference_closed_at.map(|closed| self.last_off_seat.map_or(0.0, |t| t - closed));
        let late_closing_deg = late_closing.map(|s| s * deg_per_second(self.cycle.spec.rpm));
        let landing_speed = self.max_landing.unwrap_or(0.0);
        CycleMetrics {
            cycle: self.cycle.index,
            rpm: self.cycle.spec.rpm,
            max_lift: self.cycle.spec.max_lift_m,
            max_abs_error: self.max_abs_error,
            rms_error: (self.sum_sq_error / n).sqrt(),
            overshoot: (self.peak_lift - self.cycle.spec.max_lift_m).max(0.0),
            seating_velocity: landing_speed,
            landed: self.max_landing.is_some(),
            opening_delay_deg: opening,
            closing_delay_deg: closing,
            delay_deg: opening.zip(closing).map(|(a, b)| 0.5 * (a + b)),
            command_rms: (self.sum_sq_command / n).sqrt(),
            late_closing_ms: late_closing.map(|s| s * 1e3),
            late_closing_deg,
            bounce_mm: self.bounce * 1e3,
            spec_met: spec.met_by(landing_speed, late_closing_deg, self.bounce),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::{CycleSpec, LiftSchedule};

    #[test]
    fn a_delayed_copy_of_the_reference_has_that_delay_and_error() {
        let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap();
        let cycle = schedule.cycle_at(0.0);
        let mut acc = CycleAccumulator::new(cycle);
        let lag_deg = 5.0;
        let lag = lag_deg / deg_per_second(1200.0);
        let dt = 2e-5;
        for k in 1..=5000 {
            let t = k as f64 * dt;
            let reference = schedule.sample(t).lift;
            let lift = schedule.sample(t - lag).lift;
            acc.observe(t, lift, reference, 1.0, None);
        }
        let m = acc.finish(&ValveEventSpec::default());
        assert!((m.opening_delay_deg.unwrap() - lag_deg).abs() < 1e-3, "{m:?}");
        assert!((m.closing_delay_deg.unwrap() - lag_deg).abs() < 1e-3);
        // Max error of a shifted quintic ~ peak velocity * lag.
        assert!((m.max_abs_error - 2.025 * lag).abs() < 0.03 * 2.025 * lag, "{}", m.max_abs_error);
        assert_eq!(m.overshoot, 0.0);
        assert!(!m.landed);
        assert!((m.command_rms - 1.0).abs() < 1e-12);
        // The lift returns to 0 `lag` after the reference: off its seat that long.
        let late = m.late_closing_ms.unwrap();
        assert!(late > 0.0 && late < lag * 1e3, "late closing {late} ms, lag {} ms", lag * 1e3);
        assert!((m.late_closing_deg.unwrap() - late * 1e-3 * deg_per_second(1200.0)).abs() < 1e-9);
    }

    const DT: f64 = 2e-5;

    /// One 1200 r/min, 12 mm cycle of 5000 ticks whose lift and landing
    /// `valve(reference, time since the reference closed)` gives, and the
    /// time the reference closed \[s\].
    fn run_cycle(mut valve: impl FnMut(f64, Option<f64>) -> (f64, Option<f64>)) -> (CycleMetrics, f64) {
        let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap();
        let mut acc = CycleAccumulator::new(schedule.cycle_at(0.0));
        let (mut opened, mut closed_at) = (false, None);
        for k in 1..=5000 {
            let t = k as f64 * DT;
            let reference = schedule.sample(t).lift;
            opened |= reference > 0.0;
            if opened && reference == 0.0 && closed_at.is_none() {
                closed_at = Some(t);
            }
            let (lift, landing) = valve(reference, closed_at.map(|c| t - c));
            acc.observe(t, lift, reference, 0.0, landing);
        }
        (acc.finish(&ValveEventSpec::default()), closed_at.unwrap())
    }

    #[test]
    fn a_valve_that_stays_open_closes_late_until_the_cycle_ends() {
        let (m, closed_at) = run_cycle(|_, _| (1e-3, None));
        let expected = (5000.0 * DT - closed_at) * 1e3;
        assert!((m.late_closing_ms.unwrap() - expected).abs() < 1e-9, "{m:?}");
        let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap();
        let never_opened = CycleAccumulator::new(schedule.cycle_at(0.0)).finish(&ValveEventSpec::default());
        assert_eq!(never_opened.late_closing_ms, None);
    }

    /// A cycle that follows the reference exactly, then, once the reference
    /// is at 0, lands at `landing` m/s and hops to `hop` m for 1 ms.
    fn landing_then_hop(landing: f64, hop: f64) -> CycleMetrics {
        let (m, _) = run_cycle(|reference, since| match since {
            Some(s) if (1e-3..2e-3).contains(&s) => (hop, None),
            Some(0.0) => (reference, Some(landing)),
            _ => (reference, None),
        });
        m
    }

    #[test]
    fn the_spec_judges_the_landing_the_closing_and_the_bounce() {
        let soft = landing_then_hop(0.2, 0.0);
        assert!(soft.spec_met && soft.bounce_mm == 0.0 && soft.late_closing_ms == Some(0.0), "{soft:?}");
        let hard = landing_then_hop(0.5, 0.0);
        assert!(!hard.spec_met && hard.seating_velocity == 0.5, "{hard:?}");
        // A hop of 5 um stays below the off-seat lift: no bounce, no late closing.
        let small = landing_then_hop(0.2, 5e-6);
        assert!(small.spec_met && (small.bounce_mm - 5e-3).abs() < 1e-12, "{small:?}");
        // A hop of 0.1 mm is a bounce, and the valve was off its seat 2 ms after
        // the reference closed: 14.4 deg CA at 1200 r/min, beyond the 10 allowed.
        let bounced = landing_then_hop(0.2, 1e-4);
        assert!((bounced.bounce_mm - 0.1).abs() < 1e-12, "{bounced:?}");
        assert!((bounced.late_closing_deg.unwrap() - 14.4).abs() < 0.2 && !bounced.spec_met, "{bounced:?}");
        let lenient = ValveEventSpec { late_closing_limit_deg: 20.0, ..ValveEventSpec::default() };
        assert!(!lenient.met_by(0.2, bounced.late_closing_deg, 1e-4), "a bounce fails the spec by itself");
        assert!(lenient.met_by(0.2, bounced.late_closing_deg, 0.0));
    }
}
