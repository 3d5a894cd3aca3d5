use nalgebra::Matrix2;

use super::*;
use crate::closed_loop::sim::ClosedLoop;
use crate::control::{
    AnyController, BacksteppingGains, ControllerGains, ControllerKind, ControllerOptions, EstimatorConfig,
    EstimatorKind, GainSet,
};
use crate::physics::params::Params;
use crate::physics::sensors::Readings;

/// The default valve file: 0.3 ms dead time, 200 Hz spool.
const DEFAULT_VALVE: &str = "default-valve";

fn matched(valve: &str) -> ControllerGains {
    ControllerGains::shipped(GainSet::Matched, valve).unwrap()
}

/// Snapshots of the matched BIF trajectory on the valve file `valve`.
fn tracking_points(valve: &str) -> [(CyclePoint, ClosedLoop); 3] {
    let params = Params::preset(valve).unwrap();
    operating_points(&case_loop(params, ControllerKind::Bif, &matched(valve)).unwrap()).unwrap()
}

fn entry(lin: &Linearization, name: &str) -> usize {
    lin.index_of(name).unwrap_or_else(|| panic!("no entry {name}"))
}

fn radius(snapshot: &ClosedLoop, kind: ControllerKind, gains: &ControllerGains) -> Linearization {
    linearize_tick(&with_gains(snapshot, kind, gains).unwrap()).unwrap()
}

#[test]
fn pack_and_unpack_round_trip_and_name_every_entry() {
    let (_, sim) = &tracking_points(DEFAULT_VALVE)[0];
    let layout = state_layout(sim);
    // Plant 6, 15 pending commands (0.3 ms at 20 us), 3 more valve states,
    // observer 6, e_f and the previous command.
    assert_eq!(layout.len(), 6 + 15 + 3 + 6 + 2);
    assert_eq!(layout[6].name, "valve.pending[0]");
    assert!(layout.iter().all(|e| e.scale > 0.0));
    let x = pack_state(sim);
    assert_eq!(x.len(), layout.len());
    let mut copy = sim.clone();
    unpack_state(&mut copy, &x).unwrap();
    assert_eq!(&copy, sim);

    let mut moved = x.clone();
    moved[3] += 1e3;
    unpack_state(&mut copy, &moved).unwrap();
    assert_eq!(copy.state().p_c, sim.state().p_c + 1e3);
    assert_eq!(pack_state(&copy), moved);
    assert!(unpack_state(&mut copy, &x.rows(0, 5).into_owned()).is_err());

    // noBIF has no e_f; BIF+ILC packs its BIF; PID packs its three states.
    let printed = ControllerGains::printed();
    assert_eq!(state_layout(&with_gains(sim, ControllerKind::NoBif, &printed).unwrap()).len(), layout.len() - 1);
    let p = Params::preset(DEFAULT_VALVE).unwrap();
    let mut ilc_loop = case_loop(p, ControllerKind::BifIlc, &printed).unwrap();
    ilc_loop.run(10, None).unwrap();
    assert!(matches!(ilc_loop.controller(), AnyController::BifIlc(_)));
    assert_eq!(state_layout(&ilc_loop), layout);
    let mut pid_loop = case_loop(p, ControllerKind::Pid, &printed).unwrap();
    pid_loop.run(10, None).unwrap();
    let names: Vec<String> = state_layout(&pid_loop).into_iter().map(|e| e.name).collect();
    assert_eq!(names.len(), 6 + 15 + 3 + 3);
    assert_eq!(names[names.len() - 3..], ["pid.integral", "pid.derivative", "pid.previous_error"]);
    for looped in [&ilc_loop, &pid_loop] {
        let mut copy = looped.clone();
        unpack_state(&mut copy, &pack_state(looped)).unwrap();
        assert_eq!(&copy, looped);
    }
}

/// The loop without stops is the snapshot with only the spool limit changed,
/// and where no clamp acts its tick is the real one bit for bit.
#[test]
fn removing_the_stops_changes_only_the_spool_limit() {
    for (point, sim) in tracking_points(DEFAULT_VALVE) {
        let free = without_stops(&sim).unwrap();
        assert_eq!(pack_state(&free), pack_state(&sim));
        assert_eq!((free.ticks(), free.params().spool_limit), (sim.ticks(), UNSATURATED_SPOOL_LIMIT));
        assert_eq!(Params { spool_limit: sim.params().spool_limit, ..*free.params() }, *sim.params());
        let nominal = free.controller().as_backstepping().unwrap().nominal();
        assert_eq!(nominal.spool_limit, UNSATURATED_SPOOL_LIMIT);
        let lin = linearize_tick(&sim).unwrap();
        if !lin.saturated {
            let (mut real, mut small) = (sim.clone(), free.clone());
            assert_eq!(real.tick(0.0).unwrap().command, small.tick(0.0).unwrap().command, "{point:?}");
            assert_eq!(pack_state(&real), pack_state(&small), "{point:?}");
        }
    }
    // A command far beyond the stops: clamped in the real loop, not without stops.
    let (_, sim) = &tracking_points(DEFAULT_VALVE)[0];
    let mut pushed = sim.clone();
    pushed.controller_mut().as_backstepping_mut().unwrap().set_gains(BacksteppingGains::TABLE4).unwrap();
    let lin = linearize_tick(&pushed).unwrap();
    assert!(lin.saturated);
    let mut free = without_stops(&pushed).unwrap();
    assert!(free.tick(0.0).unwrap().command.abs() > pushed.params().spool_limit);
}

/// The spool is linear (x_s'' = w_n^2 (u_d - x_s) - 2 zeta w_n x_s', no
/// stops in the small-signal loop): over one tick its block of the Jacobian
/// is exp(A dt), the delayed command enters as (I - exp(A dt)) (1, 0)^T, and
/// the dead-time buffer shifts by one.
#[test]
fn valve_block_is_the_exact_spool_transition() {
    let p = Params::preset(DEFAULT_VALVE).unwrap();
    let w = 2.0 * std::f64::consts::PI * p.valve_natural_frequency;
    let a = Matrix2::new(0.0, 1.0, -w * w, -2.0 * p.valve_damping * w);
    let phi = (a * p.control_period()).exp();
    let printed = ControllerGains::printed();
    for (point, snapshot) in tracking_points(DEFAULT_VALVE) {
        // Also with the printed gains, whose commands the real loop clamps.
        for sim in [snapshot.clone(), with_gains(&snapshot, ControllerKind::NoBif, &printed).unwrap()] {
            let lin = linearize_tick(&sim).unwrap();
            let (x, v) = (entry(&lin, "valve.spool"), entry(&lin, "valve.spool_velocity"));
            let oldest = entry(&lin, "valve.pending[0]");
            let j = &lin.jacobian;
            // Compared in units of the steps, where rounding of the differences is ~1e-11.
            let close = |(row, col): (usize, usize), want: f64, what: &str| {
                let scale = lin.steps[col] / lin.steps[row];
                let (got, want) = (j[(row, col)] * scale, want * scale);
                assert!((got - want).abs() <= 1e-9 + 1e-7 * want.abs(), "{point:?} {what}: {got} vs {want}");
            };
            close((x, x), phi[(0, 0)], "dx/dx");
            close((x, v), phi[(0, 1)], "dx/dv");
            close((v, x), phi[(1, 0)], "dv/dx");
            close((v, v), phi[(1, 1)], "dv/dv");
            close((x, oldest), 1.0 - phi[(0, 0)], "dx/du_d");
            close((v, oldest), -phi[(1, 0)], "dv/du_d");
            for col in 0..j.ncols() {
                if ![x, v, oldest].contains(&col) {
                    assert_eq!(
                        (j[(x, col)], j[(v, col)]),
                        (0.0, 0.0),
                        "{point:?}: spool depends on {}",
                        lin.names[col]
                    );
                }
            }
            for i in 0..14 {
                let (row, col) =
                    (entry(&lin, &format!("valve.pending[{i}]")), entry(&lin, &format!("valve.pending[{}]", i + 1)));
                assert_eq!(j[(row, col)], 1.0);
                assert_eq!(j.row(row).sum(), 1.0, "pending[{i}] is a pure shift");
            }
        }
    }
}

#[test]
fn halving_the_steps_leaves_the_spectral_radius() {
    let sets = [("printed", ControllerGains::printed()), ("matched", matched(DEFAULT_VALVE))];
    for (point, snapshot) in tracking_points(DEFAULT_VALVE) {
        for (set, gains) in &sets {
            for kind in [ControllerKind::Bif, ControllerKind::NoBif] {
                let sim = with_gains(&snapshot, kind, gains).unwrap();
                let full = linearize_tick(&sim).unwrap().spectral_radius();
                let half = linearize_tick_with_step(&sim, 0.5).unwrap().spectral_radius();
                assert!((full - half).abs() < 1e-3 * full, "{point:?} {set} {kind:?}: {full} vs {half}");
            }
        }
    }
}

/// The printed gains (BIF: Table 3, noBIF: Table 4) are unstable on every
/// realistic valve file: at one point at least, the small-signal loop has an
/// eigenvalue outside the unit circle.
#[test]
fn printed_gains_are_unstable_on_the_realistic_valves() {
    let printed = ControllerGains::printed();
    for valve in ["default-valve", "slow-valve", "fast-valve"] {
        let points = tracking_points(valve);
        for kind in [ControllerKind::Bif, ControllerKind::NoBif] {
            let radii: Vec<f64> = points.iter().map(|(_, sim)| radius(sim, kind, &printed).spectral_radius()).collect();
            assert!(radii.iter().any(|&r| r > 1.0), "{valve} {kind:?}: {radii:?}");
        }
    }
}

/// The matched BIF gains on the default valve, at the points of their own
/// trajectory (where the real loop is not clamped): no eigenvalue outside
/// 1 + 1e-6 at top and closing, and every mode but the e_f one of eq. (45)
/// inside the unit circle at all three points. At the opening the e_f mode
/// itself grows slowly, so the expected "no eigenvalue outside 1 + 1e-6"
/// does not hold there.
///
/// Measured with `gains/default-valve.toml` as tuned (BIF objective
/// 2.28 mm): spectral radius at opening 1.0000119 (the e_f mode: its
/// eigenvector is e_f to 0.9999; about 0.6 1/s, a factor 1.06 over a whole
/// 0.1 s cycle, after which e_f is reset; the next mode is 0.99904), at top
/// 1 + 2e-16 (e_f, a pure integrator while the spool is in the dead band;
/// next 0.99995), at closing 0.9999989 (e_f; next 0.99757).
#[test]
fn matched_bif_is_stable_on_the_default_valve_but_for_e_f_at_the_opening() {
    let gains = matched(DEFAULT_VALVE);
    for (point, sim) in tracking_points(DEFAULT_VALVE) {
        let lin = radius(&sim, ControllerKind::Bif, &gains);
        assert!(!lin.saturated, "{point:?}: the matched gains' own trajectory is clamped");
        let eigenvalues = lin.eigenvalues();
        assert!(eigenvalues[1].norm() < 1.0, "{point:?}: second mode {}", eigenvalues[1]);
        let bound = if point == CyclePoint::Opening { 1.0 + 1e-4 } else { 1.0 + 1e-6 };
        assert!(lin.spectral_radius() < bound, "{point:?}: {}", lin.spectral_radius());
    }
}

/// Where the observer's six entries end in the layout of a backstepping loop
/// on the default valve (plant 6, 15 pending commands, 3 more valve states).
const OBSERVER_END: usize = 6 + 15 + 3 + 6;

fn names(sim: &ClosedLoop) -> Vec<String> {
    state_layout(sim).into_iter().map(|e| e.name).collect()
}

/// The case-1 loop of `kind` with the matched gains, the estimator `kind` of
/// `estimator` and the seat logic as `seat_logic` says, run for `ticks`.
fn estimator_loop(kind: ControllerKind, estimator: EstimatorKind, seat_logic: bool, ticks: u64) -> ClosedLoop {
    let p = Params::preset(DEFAULT_VALVE).unwrap();
    let options =
        ControllerOptions { estimator: EstimatorConfig::of(estimator), seat_logic, ..ControllerOptions::default() };
    let mut sim = case_loop_with(p, kind, &matched(DEFAULT_VALVE), options).unwrap();
    sim.run(ticks, None).unwrap();
    sim
}

fn estimate(sim: &ClosedLoop) -> Option<Readings> {
    match sim.controller() {
        AnyController::Pid(p) => p.estimator.estimate,
        other => other.as_backstepping().unwrap().estimator.estimate,
    }
}

/// The model estimator adds P_B^ and P_D^ after the observer, and nothing
/// else; `lowpass` adds its five channels, for PID the lift alone. Every
/// layout round-trips, and a fresh loop has the layout of a running one.
#[test]
fn the_estimator_states_join_the_layout_after_the_observer() {
    let measured = names(&estimator_loop(ControllerKind::Bif, EstimatorKind::Measured, false, 10));
    let v2 = estimator_loop(ControllerKind::Bif, EstimatorKind::Model, true, 10);
    let with_model = names(&v2);
    assert_eq!(with_model.len(), measured.len() + 2);
    assert_eq!(with_model[OBSERVER_END - 1], "observer.matched_disturbance");
    assert_eq!(with_model[OBSERVER_END..OBSERVER_END + 2], ["estimator.p_b", "estimator.p_d"]);
    let mut others = with_model.clone();
    others.drain(OBSERVER_END..OBSERVER_END + 2);
    assert_eq!(others, measured);

    let x = pack_state(&v2);
    let mut copy = v2.clone();
    unpack_state(&mut copy, &x).unwrap();
    assert_eq!(copy, v2);
    let mut moved = x.clone();
    moved[OBSERVER_END] += 1e3;
    moved[OBSERVER_END + 1] -= 1e3;
    unpack_state(&mut copy, &moved).unwrap();
    let (before, after) = (estimate(&v2).unwrap(), estimate(&copy).unwrap());
    assert_eq!((after.p_b, after.p_d), (before.p_b + 1e3, before.p_d - 1e3));
    assert_eq!(pack_state(&copy), moved);

    // Before the first tick: the same layout, P^ packed at P_l (where the
    // first tick starts), and no estimate made up by unpacking.
    let fresh = estimator_loop(ControllerKind::Bif, EstimatorKind::Model, true, 0);
    assert_eq!(names(&fresh), with_model);
    let x0 = pack_state(&fresh);
    let p_l = fresh.params().p_l;
    assert_eq!((x0[OBSERVER_END], x0[OBSERVER_END + 1]), (p_l, p_l));
    let mut copy = fresh.clone();
    unpack_state(&mut copy, &x0.add_scalar(1.0)).unwrap();
    assert_eq!(estimate(&copy), None);

    let lowpass = estimator_loop(ControllerKind::Bif, EstimatorKind::Lowpass, false, 10);
    let channels = ["lift", "p_b", "p_c", "p_d", "spool"].map(|c| format!("estimator.{c}"));
    assert_eq!(names(&lowpass)[OBSERVER_END..OBSERVER_END + 5], channels);
    assert_eq!(names(&lowpass).len(), measured.len() + 5);
    let pid_lowpass = estimator_loop(ControllerKind::Pid, EstimatorKind::Lowpass, false, 10);
    let pid_names = names(&pid_lowpass);
    assert_eq!(pid_names[pid_names.len() - 2..], ["pid.previous_error", "estimator.lift"]);
    let pid_model = estimator_loop(ControllerKind::Pid, EstimatorKind::Model, false, 10);
    assert_eq!(names(&pid_model).last().unwrap(), "pid.previous_error", "PID's model estimator passes the lift");
    for looped in [&lowpass, &pid_lowpass, &pid_model] {
        let mut copy = looped.clone();
        unpack_state(&mut copy, &pack_state(looped)).unwrap();
        assert_eq!(&copy, looped);
    }
}

/// BIF with the `-v2` options (the model estimator and the seat logic) and
/// the matched gains on the default valve, at the points of its own
/// trajectory (not clamped there).
///
/// The estimator's own block is stable at every point: its backward-Euler
/// step x = x0 + dt (f(x) + L (y - x)) has dx/dx0 = 1 / (1 + dt (L - f'(x)))
/// in (0, 1) for any port stiffness f' < 0 (central differences reproduce
/// it to about 1e-7), and B and D do not couple.
///
/// The whole loop has no eigenvalue outside 1 + 1e-6 at top and closing,
/// and every mode but e_f's inside the unit circle there. At the opening it
/// does not hold. Measured with `gains/default-valve.toml` (tuned for the
/// readings as they are): spectral radius at opening 1.000649, a complex pair
/// at 200 Hz (the spool's natural frequency) growing at 32 1/s, then e_f at
/// 1.0000148; at top 1 + 4e-16 (e_f; next 0.99995); at closing 1.00000025
/// (e_f; next 0.99948). The pair is the estimator's doing: the same opening
/// state read through `measured` has radius 1.0000148 (e_f; noBIF 0.99994),
/// and the `-v1` trajectory's opening state read through `model` has
/// 1.00039 (noBIF 1.00046). The estimator's diagonal entries there are 0.21
/// (P_B^) and 0.39 (P_D^), at top 0.047 and 0.069, at closing 0.25 and 0.44.
#[test]
fn v2_bif_estimator_is_stable_and_the_loop_is_at_top_and_closing() {
    let p = Params::preset(DEFAULT_VALVE).unwrap();
    let trajectory = case_loop_with(p, ControllerKind::Bif, &matched(DEFAULT_VALVE), ControllerOptions::v2()).unwrap();
    let dt = p.control_period();
    for (point, sim) in operating_points(&trajectory).unwrap() {
        let lin = linearize_tick(&sim).unwrap();
        assert!(!lin.saturated, "{point:?}: the trajectory is clamped");
        let b = sim.controller().as_backstepping().unwrap();
        let (p_c, velocity, l) = (sim.state().p_c, b.observer().velocity, b.estimator.config().pressure_correction);
        let mut next = sim.clone();
        next.tick(0.0).unwrap();
        let x = estimate(&next).unwrap();
        let (i_b, i_d) = (entry(&lin, "estimator.p_b"), entry(&lin, "estimator.p_d"));
        for (i, slope) in [
            (i_b, b.nominal.chamber_b_rate(x.p_b, p_c, velocity).1),
            (i_d, b.nominal.chamber_d_rate(x.p_d, p_c, velocity).1),
        ] {
            let (got, want) = (lin.jacobian[(i, i)], 1.0 / (1.0 + dt * (l - slope)));
            assert!(
                got > 0.0 && got < 1.0 && (got - want).abs() < 1e-6 * want,
                "{point:?} {}: {got} vs {want}",
                lin.names[i]
            );
        }
        assert_eq!((lin.jacobian[(i_b, i_d)], lin.jacobian[(i_d, i_b)]), (0.0, 0.0), "{point:?}");
        if point != CyclePoint::Opening {
            let eigenvalues = lin.eigenvalues();
            assert!(lin.spectral_radius() < 1.0 + 1e-6, "{point:?}: {}", lin.spectral_radius());
            assert!(eigenvalues[1].norm() < 1.0, "{point:?}: second mode {}", eigenvalues[1]);
        }
    }
}
