//! Domain randomization: the *true* plant of an episode, drawn around the
//! controller's nominal parameters, factor by factor.

use super::config::TaskConfig;
use crate::error::{Error, Result};
use crate::physics::params::Params;
use crate::physics::rng::Rng;

/// `nominal` with parameter `name` scaled by `factor`, validated.
pub(super) fn randomized(nominal: &Params, name: &str, factor: f64) -> Result<Params> {
    let mut p = *nominal;
    let value = p.get(name).ok_or_else(|| Error::UnknownParameter(name.to_string()))?;
    p.set(name, value * factor)?;
    p.validate()?;
    Ok(p)
}

/// The true plant of an episode: the nominal one for a share of
/// `nominal_share` of the episodes, else every factor of `randomize` drawn
/// uniformly in its range and applied in name order.
pub(super) fn draw_truth(nominal: &Params, config: &TaskConfig, rng: &mut Rng) -> Result<Params> {
    // Drawn only with a positive share, so that a share of 0 leaves every episode as before.
    let nominal_episode = config.nominal_share > 0.0 && rng.uniform() < config.nominal_share;
    let mut truth = *nominal;
    if !nominal_episode {
        for (name, &[lo, hi]) in &config.randomize {
            truth = randomized(&truth, name, lo + (hi - lo) * rng.uniform())?;
        }
    }
    Ok(truth)
}
