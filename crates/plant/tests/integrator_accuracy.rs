//! Choice of the plant integrator by measured accuracy and cost.
//!
//! Reference: RK4 with 256 substeps per 20 us tick, every substep integrating
//! the full plant (no held-valve shortcut). Over one full engine
//! cycle at 1200 r/min and 12 mm under closed-loop BIF control, the default
//! integrator must keep the lift within 1 um RMS and P_C within 1 kPa RMS.
//! Two comparisons are made:
//! * closed loop: both runs close the loop with BIF, so they differ by the
//!   integrator *and* by how the controller reacts to the difference;
//! * replay: the reference run's valve commands are fed open loop to the
//!   integrator under test, which isolates the integration error along the
//!   closed-loop trajectory.
//!
//! With the matched gains on the default valve the closed-loop difference
//! converges with the substep count (it did not with the paper's printed
//! gains, which switch hard on tiny differences); it is larger than the
//! replay's because the controller amplifies the integration error: at the
//! default 8 substeps the closed-loop lift RMS is just above 1 um. The lift
//! and P_C criteria are asserted for the replay, the convergence for the
//! closed loop.

use fvvha_plant::closed_loop::sim::DEFAULT_SUBSTEPS;
use fvvha_plant::physics::ode::Method;
use fvvha_plant::{
    AnyController, ClosedLoop, ControllerGains, ControllerKind, CycleSpec, LiftSchedule, Params, SimConfig, Trajectory,
};

const CYCLE_TICKS: u64 = 5000; // 100 ms at 50 kHz

/// How the plant is integrated: method, substeps per tick, held-valve shortcut.
type Integrator = (Method, usize, bool);

fn closed_loop(kind: ControllerKind, (method, substeps, held_shortcut): Integrator) -> ClosedLoop {
    let p = Params::default();
    let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap();
    let controller = AnyController::new(kind, p, &ControllerGains::matched()).unwrap();
    let config = SimConfig { method, substeps, held_shortcut, ..SimConfig::default() };
    ClosedLoop::new(p, controller, schedule, config).unwrap()
}

fn rms(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
}

fn bif_cycle(integrator: Integrator) -> Trajectory {
    let mut sim = closed_loop(ControllerKind::Bif, integrator);
    let mut t = Trajectory::with_capacity(CYCLE_TICKS as usize, 1);
    sim.run(CYCLE_TICKS, Some(&mut t)).unwrap();
    t
}

/// (lift RMS \[m\], P_C RMS \[Pa\]) of replaying `reference`'s commands with `integrator`.
fn replay_error(reference: &Trajectory, integrator: Integrator) -> (f64, f64) {
    let mut sim = closed_loop(ControllerKind::None, integrator);
    let mut t = Trajectory::with_capacity(CYCLE_TICKS as usize, 1);
    for &u in &reference.command {
        t.record(&sim.tick(u).unwrap());
    }
    (rms(&t.lift, &reference.lift), rms(&t.p_c, &reference.p_c))
}

/// Largest step for which RK4 is stable on the stiffest mode, the chamber-B
/// port in its laminar region: lambda = beta_e / V_B * C_dB A_vB * d(orifice)/d(dP)
/// at dP = 0, and RK4's stability interval on the negative real axis is 2.785.
fn rk4_stable_step(p: &Params) -> f64 {
    let slope_at_zero = 1.25 * (2.0 / p.rho * p.laminar_dp).sqrt() / p.laminar_dp;
    let lambda = p.beta_e / p.v_b * p.c_db * p.a_vb * slope_at_zero;
    2.785 / lambda
}

#[test]
fn default_integrator_meets_the_replay_target_converges_in_closed_loop_and_is_the_cheapest() {
    let p = Params::default();
    let reference = bif_cycle((Method::Rk4, 256, false));
    println!("| method | substeps | held shortcut | replay lift RMS um | replay P_C RMS kPa | closed-loop lift RMS um | closed-loop P_C RMS kPa |");
    println!("|---|---|---|---|---|---|---|");
    let mut measured = Vec::new();
    for integrator in [
        (Method::Rk4, 4, true),
        (Method::Rk4, 6, true),
        (Method::Rk4, DEFAULT_SUBSTEPS, true),
        (Method::Rk4, DEFAULT_SUBSTEPS, false),
        (Method::Rk4, 16, true),
        (Method::Rk4, 128, true),
        (Method::EtdRk4, 4, true),
        (Method::EtdRk4, 5, true),
        (Method::EtdRk4, 6, true),
        (Method::Ros2, 2, true),
        (Method::Ros2, 3, true),
        (Method::Ros2, 4, true),
    ] {
        let run = bif_cycle(integrator);
        let closed = (rms(&run.lift, &reference.lift), rms(&run.p_c, &reference.p_c));
        let replay = replay_error(&reference, integrator);
        let (method, substeps, shortcut) = integrator;
        println!(
            "| {method:?} | {substeps} | {} | {:.3} | {:.3} | {:.3} | {:.2} |",
            if shortcut { "yes" } else { "no" },
            replay.0 * 1e6,
            replay.1 * 1e-3,
            closed.0 * 1e6,
            closed.1 * 1e-3
        );
        measured.push((integrator, replay, closed));
    }
    let find = |key: Integrator| measured.iter().find(|m| m.0 == key).map(|m| (m.1, m.2)).unwrap();

    let ((replay_lift, replay_pc), (closed_lift, closed_pc)) = find((Method::Rk4, DEFAULT_SUBSTEPS, true));
    assert!(replay_lift < 1e-6, "replay lift RMS {replay_lift} m");
    assert!(replay_pc < 1e3, "replay P_C RMS {replay_pc} Pa");
    assert!(closed_lift < 2e-6, "closed-loop lift RMS {closed_lift} m");
    // The closed loop converges: more substeps, smaller difference.
    let (_, (lift16, pc16)) = find((Method::Rk4, 16, true));
    let (_, (lift128, pc128)) = find((Method::Rk4, 128, true));
    assert!(lift128 < lift16 && lift16 < closed_lift, "lift {closed_lift} {lift16} {lift128} m");
    assert!(pc128 < pc16 && pc16 < closed_pc, "P_C {closed_pc} {pc16} {pc128} Pa");

    // Cheapest RK4: one substep fewer is unstable on the port mode (it rings
    // instead of decaying), and half as many also misses the accuracy.
    let dt = p.control_period();
    assert!(dt / DEFAULT_SUBSTEPS as f64 <= rk4_stable_step(&p));
    assert!(dt / (DEFAULT_SUBSTEPS - 1) as f64 > rk4_stable_step(&p));
    let ((lift4, pc4), _) = find((Method::Rk4, DEFAULT_SUBSTEPS / 2, true));
    assert!(lift4 > 1e-6 || pc4 > 1e3, "half the substeps would also do: {lift4} m, {pc4} Pa");

    // The exponential integrator, stable on the ports at any step, meets the
    // target with 6 substeps (the method for stiffer, randomized plants).
    let ((etd_lift, etd_pc), _) = find((Method::EtdRk4, 6, true));
    assert!(etd_lift < 1e-6 && etd_pc < 1e3, "ETD-RK4 x6: {etd_lift} m, {etd_pc} Pa");
}

#[test]
fn held_valve_substeps_match_the_full_plant_on_the_seat() {
    // The first 12.5 ms at 1200 r/min: the valve sits on its seat while BIF
    // dithers the spool across the dead band to hold P_C.
    let seated_ticks = 600;
    let run = |integrator: Integrator| {
        let mut sim = closed_loop(ControllerKind::Bif, integrator);
        let mut t = Trajectory::with_capacity(seated_ticks, 1);
        sim.run(seated_ticks as u64, Some(&mut t)).unwrap();
        t
    };
    let reference = run((Method::Rk4, 256, false));
    let worst = |a: &Trajectory| {
        let diff = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(u, v)| (u - v).abs()).fold(0.0, f64::max);
        [diff(&a.p_b, &reference.p_b), diff(&a.p_c, &reference.p_c), diff(&a.p_d, &reference.p_d)]
    };
    let shortcut = run((Method::Rk4, DEFAULT_SUBSTEPS, true));
    let full = run((Method::Rk4, DEFAULT_SUBSTEPS, false));
    assert!(shortcut.lift.iter().all(|&y| y == 0.0), "the valve stayed seated");
    assert_ne!(shortcut.p_b, full.p_b, "the shortcut was taken");
    let (with, without) = (worst(&shortcut), worst(&full));
    println!("worst |P - P_ref| over the seated start [Pa] (B, C, D): shortcut {with:?}, full RK4 x8 {without:?}");
    // B and D take a first-order exponential step: a few pascals of 0.5 MPa
    // (1e-4 N on the valve), where RK4 x8 is within 0.02 Pa; P_C, the
    // pressure that matters, is as accurate as with the full plant.
    assert!(with[0] < 5.0 && with[2] < 5.0, "shortcut B, D errors {with:?} Pa");
    assert!(with[1] < without[1] + 5.0, "shortcut P_C error {} Pa against {} Pa", with[1], without[1]);
}

/// Paper case 1 (1200 r/min) at 12, 10, 8 and 5 mm and case 2 (120 r/min, 12
/// mm) under BIF: the largest |lift error| of each cycle after the first, over
/// `cycles` cycles, for one integrator.
fn paper_case_errors(integrator: Integrator, cycles: u64) -> Vec<f64> {
    let (method, substeps, held_shortcut) = integrator;
    let p = Params::default();
    let cases = [(1200.0, 0.012), (1200.0, 0.010), (1200.0, 0.008), (1200.0, 0.005), (120.0, 0.012)];
    cases
        .iter()
        .map(|&(rpm, lift)| {
            let schedule = LiftSchedule::steady(CycleSpec::paper(rpm, lift)).unwrap();
            let controller = AnyController::new(ControllerKind::Bif, p, &ControllerGains::matched()).unwrap();
            let config = SimConfig { method, substeps, held_shortcut, ..SimConfig::default() };
            let mut sim = ClosedLoop::new(p, controller, schedule, config).unwrap();
            let metrics = sim.run_cycles(cycles, None).unwrap();
            metrics[1..].iter().map(|m| m.max_abs_error).fold(0.0, f64::max)
        })
        .collect()
}

#[test]
fn the_rosenbrock_method_meets_the_replay_and_paper_case_targets_against_rk4_x256() {
    let reference = bif_cycle((Method::Rk4, 256, false));
    let exact = paper_case_errors((Method::Rk4, 256, false), 5);
    println!(
        "| method | substeps | replay lift RMS um | replay P_C RMS kPa | paper-case max errors against RK4 x256 [%] |"
    );
    println!("|---|---|---|---|---|");
    for integrator in
        [(Method::Rk4, 8, true), (Method::Ros2, 2, true), (Method::Ros2, 3, true), (Method::Ros2, 4, true)]
    {
        let (lift, p_c) = replay_error(&reference, integrator);
        let errors = paper_case_errors(integrator, 5);
        let relative: Vec<f64> = errors.iter().zip(&exact).map(|(e, x)| 100.0 * (e - x) / x).collect();
        let (method, substeps, _) = integrator;
        let shown: Vec<String> = relative.iter().map(|r| format!("{r:+.2}")).collect();
        println!("| {method:?} | {substeps} | {:.3} | {:.3} | {} |", lift * 1e6, p_c * 1e-3, shown.join(" "));
        if integrator == ROS2_X2 {
            assert!(lift <= 0.5e-6 && p_c <= 0.5e3, "ROS2 x2 replay: {lift} m, {p_c} Pa");
            assert!(relative.iter().all(|r| r.abs() <= 2.0), "ROS2 x2 paper-case max errors: {shown:?} %");
        }
    }
}

/// The Rosenbrock-W method at 2 substeps, with the seat contact located.
const ROS2_X2: Integrator = (Method::Ros2, 2, true);

#[test]
fn the_rosenbrock_method_stays_stable_where_rk4_x8_rings_on_the_stiffest_randomized_plant() {
    // The corner of the default randomization that stiffens the ports most:
    // the stiffest oil (beta_e x 1.3) in the smallest chamber C (v_c x 0.8).
    let mut p = Params::default();
    p.beta_e *= 1.3;
    p.v_c *= 0.8;
    let run = |(method, substeps, held_shortcut): Integrator| {
        let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap();
        let controller = AnyController::new(ControllerKind::Bif, p, &ControllerGains::matched()).unwrap();
        let config = SimConfig { method, substeps, held_shortcut, ..SimConfig::default() };
        let mut sim = ClosedLoop::new(p, controller, schedule, config).unwrap();
        let mut t = Trajectory::with_capacity(CYCLE_TICKS as usize, 1);
        sim.run(CYCLE_TICKS, Some(&mut t)).map(|_| t)
    };
    let reference = run((Method::Rk4, 256, false)).unwrap();
    let ros2 = run(ROS2_X2).expect("ROS2 x2 stays finite");
    let largest = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let lift = rms(&ros2.lift, &reference.lift);
    let p_b = largest(&ros2.p_b, &reference.p_b);
    let rk4_p_b = run((Method::Rk4, 8, true)).map_or(f64::INFINITY, |t| largest(&t.p_b, &reference.p_b));
    println!(
        "stiffest corner against RK4 x256: ROS2 x2 lift RMS {:.3} um, largest P_B difference {:.1} kPa; RK4 x8 {:.1} kPa",
        lift * 1e6,
        p_b * 1e-3,
        rk4_p_b * 1e-3
    );
    assert!(lift < 5e-6, "ROS2 x2 lift RMS {lift} m");
    assert!(p_b < rk4_p_b / 10.0, "ROS2 x2 P_B {p_b} Pa against RK4 x8's {rk4_p_b} Pa");
    // RK4 x8 is past its stability limit on this plant's ports.
    assert!(8.0 * rk4_stable_step(&p) < p.control_period(), "the corner is beyond RK4 x8");
}
