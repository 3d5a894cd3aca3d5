//! The engine operation of an episode: steady, drawn at random, the paper's
//! transient cases, or a listed schedule.

use serde::{Deserialize, Serialize};

use crate::error::{closed_range, Error, Result};
use crate::physics::rng::Rng;
use crate::reference::{paper, CycleSpec, LiftSchedule};

/// The most cycles of a listed schedule.
pub const MAX_SCHEDULE_CYCLES: usize = 10_000;
/// The engine speeds a scenario may have \[r/min\] (the paper's are
/// 120-1200): with the sample rate they set the ticks of one cycle.
pub const RPM_RANGE: [f64; 2] = [10.0, 20_000.0];

/// The engine operation of an episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Scenario {
    /// The paper's steady cases: one engine speed \[r/min\] and lift \[mm\].
    Steady { rpm: f64, lift_mm: f64 },
    /// One cycle shape drawn uniformly per episode within these ranges
    /// (paper section 2: 120-1200 r/min, 5-12 mm, 220-300 deg CA).
    Random { rpm: [f64; 2], lift_mm: [f64; 2], duration_deg: [f64; 2] },
    /// Paper case 3: lift 12, 8, 10, 5, 12 mm at 1200 r/min.
    TransientLift,
    /// Paper case 4: 1200, 120, 1200 r/min at 12 mm.
    TransientSpeed,
    /// An explicit list of cycles (the last repeats).
    Schedule { cycles: Vec<CycleSpec> },
}

impl Scenario {
    /// The paper's random ranges.
    pub fn random() -> Self {
        Self::Random { rpm: [120.0, 1200.0], lift_mm: [5.0, 12.0], duration_deg: [220.0, 300.0] }
    }

    /// The schedule of one episode; `rng` is used only by `Random`.
    pub fn schedule(&self, rng: &mut Rng) -> Result<LiftSchedule> {
        match self {
            Self::Steady { rpm, lift_mm } => LiftSchedule::steady(CycleSpec::paper(*rpm, lift_mm * 1e-3)),
            Self::Random { rpm, lift_mm, duration_deg } => {
                let mut draw = |name: &'static str, [lo, hi]: [f64; 2]| {
                    if lo.is_finite() && hi.is_finite() && lo <= hi {
                        Ok(lo + (hi - lo) * rng.uniform())
                    } else {
                        Err(Error::InvalidInput {
                            name,
                            value: lo,
                            allowed: "a finite range [low, high], low <= high".into(),
                        })
                    }
                };
                let mut spec =
                    CycleSpec::paper(draw("scenario.rpm", *rpm)?, draw("scenario.lift_mm", *lift_mm)? * 1e-3);
                spec.duration_deg = draw("scenario.duration_deg", *duration_deg)?;
                LiftSchedule::steady(spec)
            }
            Self::TransientLift => LiftSchedule::new(paper::transient_lift()),
            Self::TransientSpeed => LiftSchedule::new(paper::transient_speed()),
            Self::Schedule { cycles } => LiftSchedule::new(cycles.clone()),
        }
    }

    /// Checks the scenario: its cycles (at most [`MAX_SCHEDULE_CYCLES`]
    /// listed) and engine speeds within [`RPM_RANGE`].
    pub fn validate(&self) -> Result<()> {
        let rpm_ok = |rpm: f64| {
            if (RPM_RANGE[0]..=RPM_RANGE[1]).contains(&rpm) {
                Ok(())
            } else {
                Err(Error::InvalidInput {
                    name: "scenario.rpm",
                    value: rpm,
                    allowed: closed_range(RPM_RANGE[0], RPM_RANGE[1], "r/min"),
                })
            }
        };
        match self {
            Self::Steady { rpm, .. } => rpm_ok(*rpm)?,
            Self::Random { rpm: [lo, hi], .. } => {
                rpm_ok(*lo)?;
                rpm_ok(*hi)?;
            }
            Self::Schedule { cycles } if cycles.len() > MAX_SCHEDULE_CYCLES => {
                return Err(Error::InvalidInput {
                    name: "scenario.cycles",
                    value: cycles.len() as f64,
                    allowed: format!("a list of 1 to {MAX_SCHEDULE_CYCLES} cycles").into(),
                });
            }
            Self::Schedule { cycles } => cycles.iter().try_for_each(|c| rpm_ok(c.rpm))?,
            Self::TransientLift | Self::TransientSpeed => {}
        }
        self.schedule(&mut Rng::new(0)).map(|_| ())
    }

    /// Default episode length in engine cycles: the whole listed schedule, or 2
    /// (one cycle for the delay measurement to settle, one more).
    pub fn default_cycles(&self) -> u64 {
        match self {
            Self::TransientLift | Self::TransientSpeed => {
                self.schedule(&mut Rng::new(0)).map_or(2, |s| s.cycles().len() as u64)
            }
            Self::Schedule { cycles } => cycles.len().max(1) as u64,
            _ => 2,
        }
    }
}
