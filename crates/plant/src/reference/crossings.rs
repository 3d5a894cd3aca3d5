//! Where a lift signal crosses levels of its cycle: half the maximum lift
//! (the delay of eqs. 18-20) and the off-seat level. The controllers measure
//! their delay with these, and the cycle metrics report them.

use super::{deg_per_second, CycleAt};

/// Lift above which the valve counts as off its seat for the late-closing
/// metric and the seat logic \[m\] (20 um: above the lift sensor's noise).
pub const OFF_SEAT_LIFT: f64 = 20e-6;

/// Finds when a lift signal passes half the cycle's maximum lift, rising and
/// then falling, interpolated between samples. Used for the delay metrics and
/// by the backstepping controller's delay measurement (eqs. 18-20).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HalfLiftCrossings {
    level: f64,
    previous: Option<(f64, f64)>,
    pub rising: Option<f64>,
    pub falling: Option<f64>,
}

impl HalfLiftCrossings {
    pub fn new(max_lift_m: f64) -> Self {
        Self { level: 0.5 * max_lift_m, previous: None, rising: None, falling: None }
    }

    #[inline]
    pub fn observe(&mut self, t: f64, lift: f64) {
        if let Some((t0, y0)) = self.previous {
            let crossing = |t0: f64, y0: f64| t0 + (t - t0) * (self.level - y0) / (lift - y0);
            if self.rising.is_none() && y0 < self.level && lift >= self.level {
                self.rising = Some(crossing(t0, y0));
            } else if self.rising.is_some() && self.falling.is_none() && y0 >= self.level && lift < self.level {
                self.falling = Some(crossing(t0, y0));
            }
        }
        self.previous = Some((t, lift));
    }

    /// (opening, closing) lag behind the untuned reference \[deg CA\], positive
    /// when the signal is late.
    pub fn delays_deg(&self, cycle: &CycleAt) -> (Option<f64>, Option<f64>) {
        let dps = deg_per_second(cycle.spec.rpm);
        let (up, down) = cycle.spec.half_lift_angles();
        let lag = |measured: Option<f64>, angle: f64| measured.map(|t| (t - cycle.start) * dps - angle);
        (lag(self.rising, up), lag(self.falling, down))
    }
}
