//! Domain randomization: the *true* plant of an episode, drawn around the
//! controller's nominal parameters, factor by factor.

use std::collections::BTreeMap;

use crate::error::{Error, Result};
use crate::physics::params::{Params, CROSS_FIELD_CONSTRAINTS};
use crate::physics::rng::Rng;

/// `nominal` with every parameter of `factors` scaled by its factor, then
/// validated as a whole (so the order of the factors cannot matter).
pub(super) fn randomized<'a>(nominal: &Params, factors: impl IntoIterator<Item = (&'a str, f64)>) -> Result<Params> {
    let mut p = *nominal;
    for (name, factor) in factors {
        let value = p.get(name).ok_or_else(|| Error::UnknownParameter { field: name.to_string() })?;
        p.set(name, value * factor)?;
    }
    p.validate()?;
    Ok(p)
}

/// Checks that every draw of `ranges` gives a valid plant. Each parameter's
/// own range is an interval and each cross-field constraint compares fields
/// linearly, so both are tightest at the corners of the ranges: the corners
/// over the randomized fields that share a constraint are tried (at most
/// 2^8), the others are checked alone at their ends by the caller.
pub(super) fn check_corners(nominal: &Params, ranges: &BTreeMap<String, [f64; 2]>) -> Result<()> {
    let constrained = |name: &str| CROSS_FIELD_CONSTRAINTS.iter().any(|fields| fields.contains(&name));
    let coupled: Vec<(&str, [f64; 2])> =
        ranges.iter().filter(|(name, _)| constrained(name)).map(|(name, &range)| (name.as_str(), range)).collect();
    for corner in 0..1usize << coupled.len() {
        let factors = coupled
            .iter()
            .enumerate()
            .map(|(i, &(name, [low, high]))| (name, if corner >> i & 1 == 1 { high } else { low }));
        let Err(error) = randomized(nominal, factors.clone()) else { continue };
        let Error::InconsistentParameters { fields, reason } = error else { return Err(error) };
        let named: Vec<String> = fields.iter().filter(|f| ranges.contains_key(**f)).map(|f| f.to_string()).collect();
        let corner = factors
            .filter(|(name, _)| named.iter().any(|n| n == name))
            .map(|(name, factor)| format!("{name} x {factor}"))
            .collect::<Vec<_>>()
            .join(", ");
        return Err(Error::InfeasibleRandomization { fields: named, corner, reason });
    }
    Ok(())
}

/// The true plant of an episode: the nominal one for a share of
/// `nominal_share` of the episodes, else every factor of `randomize` drawn
/// uniformly in its range, in name order.
pub(super) fn draw_truth(
    nominal: &Params,
    nominal_share: f64,
    randomize: &BTreeMap<String, [f64; 2]>,
    rng: &mut Rng,
) -> Result<Params> {
    // Drawn only with a positive share, so that a share of 0 leaves every episode as before.
    let nominal_episode = nominal_share > 0.0 && rng.uniform() < nominal_share;
    if nominal_episode {
        return Ok(*nominal);
    }
    randomized(nominal, randomize.iter().map(|(name, &[lo, hi])| (name.as_str(), lo + (hi - lo) * rng.uniform())))
}
