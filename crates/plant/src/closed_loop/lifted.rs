//! The lifted model of the norm-optimal ILC ([`crate::control::lifted_ilc`]),
//! identified by perturbing the nominal closed loop: BIF on the controller's
//! own nominal plant, ideal sensors, the operating point's steady cycle, the
//! loop's integrator. One run holds the profile at 0, and one more per knot
//! holds that knot at the identification step; each runs [`IDENTIFICATION_CYCLES`]
//! cycles with its profile in every cycle, and the error record of the last
//! gives a column of G (the periodic response, which is what the law meets
//! from one cycle to the next). The model is nominal: on a mismatched true
//! plant the law keeps it (docs/controllers.md shows where it still converges).
//!
//! The runs are independent: they share the machine's threads. A model is
//! kept per operating point (nominal plant, controller, law and integrator),
//! so that the episodes of a task identify it once.

use std::sync::Mutex;

use nalgebra::DMatrix;

use super::sim::{ClosedLoop, SimConfig};
use crate::control::lifted_ilc::{IlcLaw, LiftedIlc, LiftedModel, Lifting};
use crate::control::{BifIlc, Controller};
use crate::error::{Error, Result};
use crate::physics::params::Params;
use crate::physics::sensors::SensorConfig;
use crate::reference::{CycleSpec, LiftSchedule};

/// Cycles of each identification run: the first starts from rest, the
/// second repeats it (BIF's integral and the seat state carry over).
pub const IDENTIFICATION_CYCLES: u64 = 2;
/// The most models kept (the oldest is dropped first).
const CACHED_MODELS: usize = 32;

static MODELS: Mutex<Vec<(String, LiftedModel)>> = Mutex::new(Vec::new());

impl<C: Controller> ClosedLoop<C> {
    /// The closed loop of the true plant `params`, `controller` and
    /// `schedule`. A BIF+ILC with the norm-optimal law gets its lifted model
    /// here, identified for the schedule's first cycle (or found kept).
    pub fn new(params: Params, controller: C, schedule: LiftSchedule, config: SimConfig) -> Result<Self> {
        let mut controller = controller;
        if let Some(bif_ilc) = controller.unfitted_learning().and_then(|any| any.downcast_mut::<BifIlc>()) {
            fit(bif_ilc, schedule.cycles()[0], &config)?;
        }
        Self::assemble(params, controller, schedule, config)
    }
}

/// Identifies (or finds kept) the lifted model of `controller` at `spec`
/// and sets its norm-optimal law to learn with it.
pub fn fit(controller: &mut BifIlc, spec: CycleSpec, config: &SimConfig) -> Result<()> {
    let law = controller.law;
    law.validate()?;
    let mut bif = controller.bif.clone();
    Controller::reset(&mut bif);
    let key = serde_json::to_string(&(&bif, &law, &spec, config.method, config.substeps, config.held_shortcut))
        .map_err(|e| Error::Unsupported { operation: "lifted model", reason: e.to_string() })?;
    let kept = MODELS.lock().ok().and_then(|models| models.iter().find(|(k, _)| *k == key).map(|(_, m)| m.clone()));
    let model = match kept {
        Some(model) => model,
        None => {
            let model = identify(controller, spec, config)?;
            if let Ok(mut models) = MODELS.lock() {
                if models.len() >= CACHED_MODELS {
                    models.remove(0);
                }
                models.push((key, model.clone()));
            }
            model
        }
    };
    controller.lifted = Some(LiftedIlc::learning(law, model));
    Ok(())
}

/// The lifted model of `controller`'s BIF at `spec`, identified afresh on its nominal plant.
pub fn identify(controller: &BifIlc, spec: CycleSpec, config: &SimConfig) -> Result<LiftedModel> {
    identify_on(controller, controller.bif.nominal(), spec, config)
}

/// The lifted model of `controller` (its nominal model unchanged) running
/// the plant `truth`: G_true of the convergence check ([`contraction`]).
pub fn identify_on(controller: &BifIlc, truth: &Params, spec: CycleSpec, config: &SimConfig) -> Result<LiftedModel> {
    let law = controller.law;
    let lifting = Lifting::of(&spec, law.knots);
    let step = law.identification_step;
    let profiles: Vec<Vec<f64>> = (0..=law.knots)
        .map(|run| {
            let mut profile = vec![0.0; law.knots];
            if run > 0 {
                profile[run - 1] = step;
            }
            profile
        })
        .collect();
    let ideal = SimConfig { sensors: SensorConfig::default(), noise_seed: 0, ..*config };
    let truth = *truth;
    let run = |profile: &Vec<f64>| -> Result<Vec<f64>> {
        let mut held = BifIlc { lifted: Some(LiftedIlc::held(law, lifting, profile.clone())), ..controller.clone() };
        Controller::reset(&mut held);
        let mut sim = ClosedLoop::assemble(truth, held, LiftSchedule::steady(spec)?, ideal)?;
        sim.run_cycles(IDENTIFICATION_CYCLES, None)?;
        Ok(sim.controller().lifted.as_ref().expect("held profile").last_error().to_vec())
    };
    let threads = std::thread::available_parallelism().map_or(1, usize::from).min(profiles.len());
    let chunk = profiles.len().div_ceil(threads);
    let records: Vec<Result<Vec<f64>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = profiles
            .chunks(chunk)
            .map(|share| scope.spawn(move || share.iter().map(run).collect::<Vec<_>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| {
                h.join().unwrap_or_else(|_| {
                    vec![Err(Error::Unsupported { operation: "lifted model", reason: "a run panicked".into() })]
                })
            })
            .collect()
    });
    let records = records.into_iter().collect::<Result<Vec<_>>>()?;
    let bins = lifting.bins();
    let base = &records[0];
    let g = DMatrix::from_fn(bins, law.knots, |b, k| (records[k + 1][b] - base[b]) / step);
    let weights = bin_weights(&lifting, &spec, &law);
    let learning = learning_matrix(&g, &weights, law.effort_weight)?;
    Ok(LiftedModel { lifting, spec, g: row_major(&g), weights, learning: row_major(&learning) })
}

/// Q, the weight of each bin's error: `landing_weight` where the reference
/// at the bin's centre is on the closing ramp below `landing_lift_mm` or
/// back at 0 (the approach to the seat, the landing and the late closing),
/// 1 elsewhere. The seat is a contact the lifted model, linear about BIF's
/// late and soft closing, does not see: weighed in full, the law cuts the
/// ramp's slow approach and slams the valve; weighed lightly, the closing is
/// learned last, once the lift is tracked.
pub fn bin_weights(lifting: &Lifting, spec: &CycleSpec, law: &IlcLaw) -> Vec<f64> {
    let width = (lifting.end_deg - lifting.start_deg) / lifting.bins() as f64;
    let closing_starts = spec.open_angle_deg + 0.5 * spec.duration_deg;
    (0..lifting.bins())
        .map(|b| {
            let theta = lifting.start_deg + (b as f64 + 0.5) * width;
            let lift_mm = spec.sample(theta).lift * 1e3;
            let landing = theta > closing_starts && lift_mm < law.landing_lift_mm;
            if landing {
                law.landing_weight
            } else {
                1.0
            }
        })
        .collect()
}

/// L = -(G^T Q G + R)^-1 G^T Q with R = rho (trace(G^T Q G) / knots) I.
pub fn learning_matrix(g: &DMatrix<f64>, weights: &[f64], effort_weight: f64) -> Result<DMatrix<f64>> {
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(weights));
    let gtq = g.transpose() * q;
    let gtqg = &gtq * g;
    let knots = gtqg.nrows();
    let scale = gtqg.trace() / knots as f64;
    let regularized = &gtqg + DMatrix::identity(knots, knots) * (effort_weight * scale).max(1e-12 * scale.max(1e-300));
    let inverse = regularized.cholesky().ok_or_else(|| Error::Unsupported {
        operation: "lifted model",
        reason: "G^T Q G + R is not positive definite: the profile does not move the lift (raise effort_weight)".into(),
    })?;
    Ok(-inverse.solve(&gtq))
}

/// The spectral norm of I + beta L G_true on the profiles the law can
/// reach (the range of L, where every update lies): below 1, the update
/// converges monotonically on the plant whose lifted model is `g_true`
/// (knots that do not move the lift, such as those after the seat, are
/// never updated and left out).
pub fn contraction(model: &LiftedModel, g_true: &[f64], learning_step: f64) -> f64 {
    let knots = model.lifting.knots;
    let bins = model.lifting.bins();
    let l = DMatrix::from_row_slice(knots, bins, &model.learning);
    let g = DMatrix::from_row_slice(bins, knots, g_true);
    let map = DMatrix::identity(knots, knots) + &l * g * learning_step;
    let svd = l.svd(true, false);
    let largest = svd.singular_values.max();
    let u = svd.u.expect("left singular vectors");
    let reached: Vec<_> = (0..svd.singular_values.len())
        .filter(|&i| svd.singular_values[i] > 1e-9 * largest)
        .map(|i| u.column(i))
        .collect();
    let basis = DMatrix::from_columns(&reached);
    (basis.transpose() * map * &basis).singular_values().max()
}

fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    m.transpose().as_slice().to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{AnyController, ControllerGains, ControllerKind, ControllerOptions, IlcLawKind};

    #[test]
    fn the_learning_matrix_inverts_a_well_conditioned_model() {
        let g = DMatrix::from_row_slice(3, 2, &[-1.0, 0.0, 0.0, -2.0, 0.0, 0.0]);
        let l = learning_matrix(&g, &[1.0; 3], 0.0).unwrap();
        let identity = &l * &g * -1.0;
        assert!((identity - DMatrix::identity(2, 2)).abs().max() < 1e-6);
    }

    #[test]
    fn a_model_of_the_nominal_loop_is_a_contraction_there() {
        let options = ControllerOptions {
            ilc_law: IlcLaw { knots: 12, ..IlcLaw::of(IlcLawKind::NormOptimal) },
            ..ControllerOptions::default()
        };
        let AnyController::BifIlc(controller) = AnyController::with_options(
            ControllerKind::BifIlc,
            Params::default(),
            &ControllerGains::matched(),
            options,
        )
        .unwrap() else {
            unreachable!()
        };
        let spec = CycleSpec::paper(1200.0, 0.012);
        let config = SimConfig::default();
        let model = identify(&controller, spec, &config).unwrap();
        let norm = contraction(&model, &model.g, controller.law.learning_step);
        assert!(norm < 1.0, "||I + beta L G|| = {norm}");
        // Opening sooner raises the lift: the error falls where a knot acts.
        let knots = model.lifting.knots;
        let diagonal: f64 = (0..knots).map(|k| model.g[(2 * k + 1) * knots + k]).sum();
        assert!(diagonal < 0.0, "sum of G's diagonal {diagonal}");
    }
}
