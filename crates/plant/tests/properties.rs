//! Random valid parameters and random command sequences never give a
//! non-finite state, and the state respects the stops and the cavitation floor.

use fvvha_plant::physics::params::FIELDS;
use fvvha_plant::{
    AnyController, ClosedLoop, ControllerGains, ControllerKind, CycleSpec, LiftSchedule, Params, SimConfig,
};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

/// Every parameter of the plant scaled by its own factor in [0.5, 2]; the
/// sample rate stays at 50 kHz, and sets that fail validation are skipped.
fn perturbed_params() -> impl Strategy<Value = Params> {
    prop::collection::vec(0.5f64..2.0, FIELDS.len()).prop_filter_map("inconsistent parameters", |factors| {
        let mut p = Params::default();
        for (info, factor) in FIELDS.iter().zip(factors) {
            if info.name != "sample_rate" && info.rule.min != 0.0 {
                p.set(info.name, info.default * factor).unwrap();
            }
        }
        p.validate().ok().map(|_| p)
    })
}

/// Commands held for 1-40 ticks each.
fn command_sequence() -> impl Strategy<Value = Vec<(f64, u8)>> {
    prop::collection::vec((-10.0f64..10.0, 1u8..40), 20..120)
}

proptest! {
    // A fixed seed keeps CI reproducible; widen `cases` or change the seed to explore.
    #![proptest_config(ProptestConfig { cases: 48, rng_seed: RngSeed::Fixed(2026), ..ProptestConfig::default() })]

    #[test]
    fn random_plants_and_commands_stay_finite(p in perturbed_params(), commands in command_sequence(), bif in any::<bool>()) {
        let schedule = LiftSchedule::steady(CycleSpec::paper(1200.0, 0.008)).unwrap();
        let controller = if bif {
            AnyController::new(ControllerKind::Bif, Params::default(), &ControllerGains::matched()).unwrap()
        } else {
            AnyController::None
        };
        let mut sim = ClosedLoop::new(p, controller, schedule, SimConfig::default()).unwrap();
        for (u, hold) in commands {
            for _ in 0..hold {
                let r = sim.tick(if bif { 0.3 * u } else { u }).unwrap();
                let s = r.state;
                prop_assert!(s.is_finite(), "{s:?}");
                prop_assert!(s.lift >= 0.0 && s.lift <= p.stroke_end);
                prop_assert!(s.p_b >= p.p_min && s.p_c >= p.p_min && s.p_d >= p.p_min);
                prop_assert!(r.spool.abs() <= p.spool_limit);
            }
        }
    }
}
