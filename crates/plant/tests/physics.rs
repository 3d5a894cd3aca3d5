//! The plant against analytic facts.

use fvvha_plant::physics::plant::STATE_DIM;
use fvvha_plant::{AnyController, ClosedLoop, CycleSpec, LiftSchedule, Model, Params, PlantState, SimConfig};

fn model() -> Model {
    Model::new(Params::default()).unwrap()
}

#[test]
fn spring_force_matches_eq_17() {
    let m = model();
    // beta_1 (y + 0.0085)^2 + beta_2 (y + 0.0085) + beta_3.
    assert!((m.spring_force(0.0) - (248.0 * 0.0085f64.powi(2) + 23660.0 * 0.0085 + 26.69)).abs() < 1e-9);
    assert!((m.spring_force(0.0) - 227.82).abs() < 0.01, "preload {}", m.spring_force(0.0));
    assert!((m.spring_force(0.012) - 511.83).abs() < 0.01, "at 12 mm {}", m.spring_force(0.012));
    let h = 1e-7;
    let numeric = (m.spring_force(0.005 + h) - m.spring_force(0.005 - h)) / (2.0 * h);
    assert!((numeric - m.spring_stiffness(0.005)).abs() < 1e-3);
}

#[test]
fn lugre_bristle_settles_at_g_of_v_times_sign() {
    let m = model();
    for v in [-2.0, -0.1, 0.05, 0.3, 1.5] {
        let mut z = 0.0;
        let dt = 1e-7;
        for _ in 0..200_000 {
            z += dt * m.bristle_rate(v, z);
        }
        let expected = m.bristle_limit(v) * f64::signum(v);
        assert!((z - expected).abs() < 1e-9 * 1e3, "v = {v}: z = {z}, g(v) sgn(v) = {expected}");
        assert!(m.bristle_rate(v, expected).abs() < 1e-12);
    }
    // Static friction sigma_0 (alpha_0 + alpha_1) = 30 N, Coulomb sigma_0 alpha_0 = 20 N.
    let p = Params::default();
    assert!((p.sigma0 * m.bristle_limit(0.0) - 30.0).abs() < 1e-9);
    assert!((p.sigma0 * m.bristle_limit(5.0) - 20.0).abs() < 1e-9);
}

#[test]
fn sealed_chamber_pressure_follows_bulk_modulus_over_volume() {
    // No leakage, valve closed: dP_C/dt = -beta_e / V_C * A_C * v (eq. 3).
    let mut p = Params::default();
    p.c_lb = 0.0;
    p.c_ld = 0.0;
    let m = Model::new(p).unwrap();
    let s = PlantState { lift: 0.005, velocity: 0.3, p_c: 4e6, ..PlantState::at_rest(&p) };
    let rate = m.rhs(&s, 0.0).p_c;
    assert!((rate - (-p.beta_e / p.v_c * p.a_c * 0.3)).abs() < 1e-6 * rate.abs());
    // Integrated: a piston displacement dx changes P_C by -beta_e A_C dx / V_C.
    let dx = 1e-4;
    let expected = -p.beta_e * p.a_c * dx / p.v_c;
    let steps = 1000;
    let dt = dx / 0.3 / steps as f64;
    let mut pc = 4e6;
    for _ in 0..steps {
        pc += dt * m.rhs(&PlantState { p_c: pc, ..s }, 0.0).p_c;
    }
    assert!((pc - 4e6 - expected).abs() < 1e-9 * expected.abs(), "{} vs {expected}", pc - 4e6);
}

#[test]
fn at_rest_on_the_seat_with_the_valve_closed_nothing_moves() {
    let p = Params::default();
    let m = Model::new(p).unwrap();
    let rest = PlantState::at_rest(&p);
    assert_eq!(m.rhs(&rest, 0.0).to_array(), [0.0; STATE_DIM]);
    let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap();
    // No controller: command 0 keeps the spool inside the dead band.
    let mut sim = ClosedLoop::new(p, AnyController::None, schedule, SimConfig::default()).unwrap();
    sim.run(2000, None).unwrap();
    assert_eq!(*sim.state(), rest);
}

#[test]
fn orifice_law_is_c1_at_the_laminar_boundary() {
    let p = Params::default();
    let m = model();
    let dp = p.laminar_dp;
    let h = 1e-3;
    let inside = m.orifice(dp - h);
    let outside = m.orifice(dp + h);
    assert!((outside - inside).abs() < 1e-6, "value jump");
    let slope_in = (m.orifice(dp - h) - m.orifice(dp - 2.0 * h)) / h;
    let slope_out = (m.orifice(dp + 2.0 * h) - m.orifice(dp + h)) / h;
    assert!((slope_in - slope_out).abs() < 1e-3 * slope_out, "{slope_in} vs {slope_out}");
    assert_eq!(m.orifice(0.0), 0.0);
    assert_eq!(m.orifice(-5e5), -m.orifice(5e5));
    assert!((m.orifice(4e6) - (2.0 / p.rho * 4e6_f64).sqrt()).abs() < 1e-12);
}

#[test]
fn pressures_stop_at_the_cavitation_floor() {
    let p = Params::default();
    let m = model();
    // Chamber D emptying while the valve opens fast, already at the floor.
    let s = PlantState { lift: 0.005, velocity: -4.0, p_d: p.p_min, p_b: p.p_min, ..PlantState::at_rest(&p) };
    let d = m.rhs(&s, 0.0);
    assert!(d.p_d >= 0.0 && d.p_b >= 0.0, "{d:?}");
}

#[test]
fn a_falling_valve_lands_on_the_seat_and_its_speed_is_recorded() {
    let p = Params::default();
    let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap();
    let mut sim = ClosedLoop::new(p, AnyController::None, schedule, SimConfig::default()).unwrap();
    // Open fully for 3 ms, then drain: the spring slams the valve shut.
    let mut landing = None;
    let mut top: f64 = 0.0;
    for k in 0..2000 {
        let u = if k < 150 { 10.0 } else { -10.0 };
        let r = sim.tick(u).unwrap();
        top = top.max(r.state.lift);
        assert!(r.state.lift >= 0.0 && r.state.lift <= p.stroke_end);
        if let Some(v) = r.landing {
            landing = Some(v);
            break;
        }
    }
    let v = landing.expect("the valve landed");
    assert!(top > 0.003, "it opened first ({top} m)");
    assert!(v > 0.5, "a spring-driven landing is fast: {v} m/s");
    // It then stays seated (oil compressed in C by the landing may lift it by
    // a fraction of a nanometre for a moment).
    for _ in 0..500 {
        sim.tick(-10.0).unwrap();
        assert!(sim.state().lift < 1e-9, "lift {}", sim.state().lift);
    }
    assert_eq!(sim.state().lift, 0.0);
}

#[test]
fn port_rates_are_the_pressure_jacobian_of_chambers_b_and_d() {
    let p = Params::default();
    let m = model();
    for (p_b, p_d) in [(p.p_l + 3e3, p.p_l - 2e3), (p.p_l + 2e5, p.p_l - 1.5e5)] {
        let s = PlantState { lift: 0.004, velocity: 0.5, p_b, p_d, p_c: 5e6, bristle: 0.0 };
        let (lb, ld) = m.port_rates(&s);
        let h = 1.0;
        let db = (m.rhs(&PlantState { p_b: p_b + h, ..s }, 1.0).p_b
            - m.rhs(&PlantState { p_b: p_b - h, ..s }, 1.0).p_b)
            / (2.0 * h);
        let dd = (m.rhs(&PlantState { p_d: p_d + h, ..s }, 1.0).p_d
            - m.rhs(&PlantState { p_d: p_d - h, ..s }, 1.0).p_d)
            / (2.0 * h);
        assert!((lb - db).abs() < 1e-5 * db.abs(), "{lb} vs {db}");
        assert!((ld - dd).abs() < 1e-5 * dd.abs(), "{ld} vs {dd}");
    }
}

#[test]
fn the_shipped_slow_valve_file_loads_and_slows_the_spool() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/params/slow-valve.toml");
    let p = Params::load(path).unwrap();
    assert_eq!((p.valve_dead_time, p.valve_natural_frequency), (5e-4, 150.0));
    let default = Params::default();
    let valve_only = Params {
        valve_dead_time: default.valve_dead_time,
        valve_natural_frequency: default.valve_natural_frequency,
        ..p
    };
    assert_eq!(valve_only, default, "the file changes only the valve");
    // A step command reaches the spool only after the dead time.
    let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.012)).unwrap();
    let mut sim = ClosedLoop::new(p, AnyController::None, schedule, SimConfig::default()).unwrap();
    for _ in 0..25 {
        assert_eq!(sim.tick(5.0).unwrap().spool, 0.0);
    }
    assert!(sim.tick(5.0).unwrap().spool > 0.0);
}
