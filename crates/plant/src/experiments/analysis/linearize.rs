//! The Jacobian of one closed-loop tick, x_k -> x_{k+1} (the loop of eqs.
//! 1-17 and 22-54 over one 20 us control period), by central differences,
//! taken on the small-signal loop with the spool stops removed.

use nalgebra::{Complex, DMatrix, DVector};

use super::state::{pack_state, state_layout, unpack_state};
use crate::closed_loop::sim::ClosedLoop;
use crate::control::AnyController;
use crate::error::{Error, Result};
use crate::physics::params::Params;
use crate::physics::plant::Model;
use crate::physics::sensors::SensorConfig;

/// The spool limit x_v'max of the loop without stops \[valve units\]: far
/// beyond any command or spool position a tick of the loop reaches, so no
/// clamp acts (the real stops are at +-10).
pub const UNSATURATED_SPOOL_LIMIT: f64 = 1e6;

/// The linearized tick at one state.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization {
    /// Name of each state entry (rows and columns of the Jacobian).
    pub names: Vec<String>,
    /// Central-difference step used for each entry, in its own unit.
    pub steps: Vec<f64>,
    /// J_ij = d x_{k+1,i} / d x_{k,j} of the loop without spool stops
    /// ([`without_stops`]), in the entries' own units.
    pub jacobian: DMatrix<f64>,
    /// In the real loop (stops at +-x_v'max) a clamp acted on this tick: the
    /// command or the spool was held at a stop, so the real tick differs
    /// from the small-signal one the Jacobian describes.
    pub saturated: bool,
}

impl Linearization {
    /// Index of the entry called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// D^-1 J D with D = diag(steps): the Jacobian in units of each entry's
    /// step, similar to J (same eigenvalues) and far better balanced
    /// (pressures in Pa next to lifts in m span 16 decades in J).
    pub fn scaled_jacobian(&self) -> DMatrix<f64> {
        let s = &self.steps;
        DMatrix::from_fn(s.len(), s.len(), |i, j| self.jacobian[(i, j)] * s[j] / s[i])
    }

    /// Eigenvalues of the tick map, largest modulus first (computed on
    /// [`Self::scaled_jacobian`]).
    pub fn eigenvalues(&self) -> Vec<Complex<f64>> {
        let mut eigenvalues: Vec<Complex<f64>> = self.scaled_jacobian().complex_eigenvalues().iter().copied().collect();
        eigenvalues.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
        eigenvalues
    }

    /// Largest eigenvalue modulus: below 1 the frozen loop is stable at this
    /// state (small perturbations decay tick by tick), above 1 they grow.
    pub fn spectral_radius(&self) -> f64 {
        self.eigenvalues().first().map_or(0.0, |e| e.norm())
    }
}

/// `params` with the spool stops moved out to [`UNSATURATED_SPOOL_LIMIT`].
fn stops_removed(params: &Params) -> Params {
    Params { spool_limit: UNSATURATED_SPOOL_LIMIT, ..*params }
}

/// A copy of `sim` in the same state whose spool stops are removed: the
/// spool limit is [`UNSATURATED_SPOOL_LIMIT`] in the plant's parameters (the
/// command clamp of [`ClosedLoop::tick`], the valve's stops, the plant's
/// spool interpolant) and in the controller's nominal ones (the opening
/// clamp of [`crate::physics::valve::opening_range`] and the command clamp of
/// backstepping, BIF+ILC and PID). Everything else (state, time, gains,
/// measured delay) is that of `sim`.
pub fn without_stops(sim: &ClosedLoop) -> Result<ClosedLoop> {
    let mut free = sim.clone();
    free.model = Model::new(stops_removed(sim.params()))?;
    free.valve.limit = UNSATURATED_SPOOL_LIMIT;
    match free.controller_mut() {
        AnyController::Backstepping(b) => b.nominal = Model::new(stops_removed(b.nominal()))?,
        AnyController::BifIlc(c) => c.bif.nominal = Model::new(stops_removed(c.bif.nominal()))?,
        AnyController::Pid(p) => p.nominal = stops_removed(&p.nominal),
        AnyController::None => {}
    }
    unpack_state(&mut free, &pack_state(sim))?;
    Ok(free)
}

/// The Jacobian of `sim`'s next tick with respect to its state
/// ([`super::pack_state`]), with the entries' default steps.
pub fn linearize_tick(sim: &ClosedLoop) -> Result<Linearization> {
    linearize_tick_with_step(sim, 1.0)
}

/// As [`linearize_tick`] with every step multiplied by `step_factor` (for
/// checking that the result does not depend on the steps).
///
/// The map differentiated is one `tick(0.0)` of [`without_stops`]`(sim)`:
/// each column j is (F(x + h_j e_j) - F(x - h_j e_j)) / (2 h_j), with F the
/// tick of a clone whose state was set to the perturbed vector; time, tick
/// counter, gains and the measured delay are those of `sim` for every
/// column. [`Linearization::saturated`] compares one tick of `sim` itself
/// with the tick without stops. The sensors must be ideal (the default):
/// with quantization the map is piecewise constant.
pub fn linearize_tick_with_step(sim: &ClosedLoop, step_factor: f64) -> Result<Linearization> {
    if !(step_factor.is_finite() && step_factor > 0.0) {
        return Err(Error::InvalidInput { name: "step_factor", value: step_factor, allowed: "finite and > 0".into() });
    }
    if sim.config().sensors != SensorConfig::default() {
        return Err(Error::Unsupported {
            operation: "linearization",
            reason: "linearization needs ideal sensors (no noise, no quantization)".into(),
        });
    }
    let free = without_stops(sim)?;
    let layout = state_layout(&free);
    let x0 = pack_state(&free);
    let n = x0.len();

    // Without a clamp acting, both loops compute the same numbers bit for bit.
    let (mut real, mut small) = (sim.clone(), free.clone());
    let (real_report, small_report) = (real.tick(0.0)?, small.tick(0.0)?);
    let saturated = real_report.command != small_report.command || pack_state(&real) != pack_state(&small);

    let next_state = |x: &DVector<f64>| -> Result<DVector<f64>> {
        let mut perturbed = free.clone();
        unpack_state(&mut perturbed, x)?;
        perturbed.tick(0.0)?;
        Ok(pack_state(&perturbed))
    };
    let mut jacobian = DMatrix::zeros(n, n);
    let mut steps = Vec::with_capacity(n);
    for (j, entry) in layout.iter().enumerate() {
        let h = entry.scale * step_factor;
        let (mut up, mut down) = (x0.clone(), x0.clone());
        up[j] += h;
        down[j] -= h;
        // The steps actually represented, so rounding of x + h does not bias the slope.
        let span = up[j] - down[j];
        let column = (next_state(&up)? - next_state(&down)?) / span;
        jacobian.set_column(j, &column);
        steps.push(h);
    }
    Ok(Linearization { names: layout.into_iter().map(|e| e.name).collect(), steps, jacobian, saturated })
}
