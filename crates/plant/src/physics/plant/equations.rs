//! The plant's equations, written once over [`Lane`]: for one plant
//! ([`Model`], `f64`) and for four at once ([`ModelLanes`], [`F64x4`]).
//! [`Model`]'s methods of the same names call these; their documentation
//! carries the physics. Each branch of the printed laws is a
//! [`Lane::pick`], so a lane takes exactly its own plant's arithmetic.

use super::model::Model;
use super::state::{PlantState, STATE_DIM};
use crate::physics::lanes::{F64x4, Lane, LANES};
use crate::physics::ode::Arrow;

/// The constants the equations read: a plant's parameters and the
/// combinations [`Model`] prepares from them, for one plant or per lane.
macro_rules! coefficients {
    ($($(#[$doc:meta])* $name:ident = |$model:ident| $value:expr;)*) => {
        /// The constants of eqs. (1)-(11), (14)-(17), (22) as the equations read them.
        pub(crate) trait Coefficients<L: Lane> {
            $($(#[$doc])* fn $name(&self) -> L;)*
        }

        impl Coefficients<f64> for Model {
            $(#[inline(always)] fn $name(&self) -> f64 { let $model = self; $value })*
        }

        /// The constants of [`LANES`] plants, one per lane (structure of arrays).
        #[derive(Debug, Clone, Copy)]
        pub(crate) struct ModelLanes<L = F64x4> {
            $($name: L,)*
        }

        impl<L: Lane> Coefficients<L> for ModelLanes<L> {
            $(#[inline(always)] fn $name(&self) -> L { self.$name })*
        }

        impl ModelLanes {
            /// The constants of `models`, lane i from `models[i]`.
            pub(crate) fn gather(models: [&Model; LANES]) -> Self {
                Self { $($name: F64x4::from_array(models.map(|$model| $value)),)* }
            }
        }

        impl<L: Copy> ModelLanes<L> {
            /// The same constants in another lane type.
            #[inline(always)]
            pub(crate) fn map<M>(&self, f: impl Fn(L) -> M) -> ModelLanes<M> {
                ModelLanes { $($name: f(self.$name),)* }
            }
        }
    };
}

coefficients! {
    /// P_l \[Pa\].
    p_l = |m| m.params.p_l;
    /// P_h \[Pa\].
    p_h = |m| m.params.p_h;
    /// P_min \[Pa\].
    p_min = |m| m.params.p_min;
    /// C_lB \[m^3/(s Pa)\].
    c_lb = |m| m.params.c_lb;
    /// C_lD \[m^3/(s Pa)\].
    c_ld = |m| m.params.c_ld;
    /// A_B \[m^2\].
    a_b = |m| m.params.a_b;
    /// A_C \[m^2\].
    a_c = |m| m.params.a_c;
    /// A_D \[m^2\].
    a_d = |m| m.params.a_d;
    /// m \[kg\].
    mass = |m| m.params.m;
    /// g \[m/s^2\].
    gravity = |m| m.params.gravity;
    /// x_0 \[m\].
    spring_precompression = |m| m.params.spring_precompression;
    spring_beta1 = |m| m.params.spring_beta1;
    spring_beta2 = |m| m.params.spring_beta2;
    spring_beta3 = |m| m.params.spring_beta3;
    alpha0 = |m| m.params.alpha0;
    alpha1 = |m| m.params.alpha1;
    mu_d_pos = |m| m.params.mu_d_pos;
    mu_d_neg = |m| m.params.mu_d_neg;
    sigma0 = |m| m.params.sigma0;
    sigma1 = |m| m.params.sigma1;
    sigma2 = |m| m.params.sigma2;
    /// The stroke end \[m\].
    stroke_end = |m| m.params.stroke_end;
    /// The spool stops \[valve units\].
    spool_limit = |m| m.params.spool_limit;
    dead_band_pos = |m| m.params.dead_band_pos;
    dead_band_neg = |m| m.params.dead_band_neg;
    two_over_rho = |m| m.two_over_rho;
    laminar_root = |m| m.laminar_root;
    inv_laminar_dp = |m| m.inv_laminar_dp;
    inv_stribeck_velocity = |m| m.inv_stribeck_velocity;
    stribeck_cutoff = |m| m.stribeck_cutoff;
    inv_four_x_max = |m| m.inv_four_x_max;
    inv_m = |m| m.inv_m;
    beta_over_v_b = |m| m.beta_over_v_b;
    beta_over_v_c = |m| m.beta_over_v_c;
    beta_over_v_d = |m| m.beta_over_v_d;
    port_b = |m| m.port_b;
    port_d = |m| m.port_d;
    valve_gain = |m| m.valve_gain;
}

#[inline(always)]
fn c<L: Lane>(value: f64) -> L {
    L::splat(value)
}

/// [`Model::orifice`], eqs. (5)-(7).
#[inline(always)]
pub(crate) fn orifice<L: Lane>(m: &impl Coefficients<L>, dp: L) -> L {
    let s = dp * m.inv_laminar_dp();
    L::pick(
        s.abs().ge(c(1.0)),
        #[inline(always)]
        || (m.two_over_rho() * dp.abs()).sqrt().copysign(dp),
        #[inline(always)]
        || m.laminar_root() * 0.25 * s * (c::<L>(5.0) - s * s),
    )
}

/// [`Model::orifice_slope`].
#[inline(always)]
pub(crate) fn orifice_slope<L: Lane>(m: &impl Coefficients<L>, dp: L) -> L {
    let s = dp * m.inv_laminar_dp();
    L::pick(
        s.abs().ge(c(1.0)),
        #[inline(always)]
        || m.two_over_rho() * 0.5 / (m.two_over_rho() * dp.abs()).sqrt(),
        #[inline(always)]
        || m.laminar_root() * 0.25 * (c::<L>(5.0) - s * 3.0 * s) * m.inv_laminar_dp(),
    )
}

/// The drop across the open valve, eq. (6) with s(x_v) of eq. (11).
#[inline(always)]
pub(crate) fn valve_drop<L: Lane>(m: &impl Coefficients<L>, x_v: L, p_c: L) -> L {
    L::pick(
        x_v.ge(c(0.0)),
        #[inline(always)]
        || m.p_h() - p_c,
        #[inline(always)]
        || p_c - m.p_l(),
    )
}

/// [`Model::valve_flow`], eq. (6).
#[inline(always)]
pub(crate) fn valve_flow<L: Lane>(m: &impl Coefficients<L>, x_v: L, p_c: L) -> L {
    m.valve_gain() * x_v * orifice(m, valve_drop(m, x_v, p_c))
}

/// [`Model::spring_force`], eq. (17).
#[inline(always)]
pub(crate) fn spring_force<L: Lane>(m: &impl Coefficients<L>, lift: L) -> L {
    let compression = lift + m.spring_precompression();
    (m.spring_beta1() * compression + m.spring_beta2()) * compression + m.spring_beta3()
}

/// [`Model::spring_stiffness`].
#[inline(always)]
pub(crate) fn spring_stiffness<L: Lane>(m: &impl Coefficients<L>, lift: L) -> L {
    m.spring_beta1() * 2.0 * (lift + m.spring_precompression()) + m.spring_beta2()
}

/// [`Model::bristle_limit`], eq. (22).
#[inline(always)]
pub(crate) fn bristle_limit<L: Lane>(m: &impl Coefficients<L>, velocity: L) -> L {
    let r = velocity * m.inv_stribeck_velocity();
    let r2 = r * r;
    L::pick(
        r2.gt(m.stribeck_cutoff()),
        #[inline(always)]
        || m.alpha0(),
        #[inline(always)]
        || m.alpha0() + m.alpha1() * (-r2).exp(),
    )
}

/// [`Model::bristle_rate`], eq. (22).
#[inline(always)]
pub(crate) fn bristle_rate<L: Lane>(m: &impl Coefficients<L>, velocity: L, bristle: L) -> L {
    L::pick(
        velocity.eq(c(0.0)),
        #[inline(always)]
        || c(0.0),
        #[inline(always)]
        || velocity - velocity.abs() / bristle_limit(m, velocity) * bristle,
    )
}

/// [`Model::friction_coefficient`], eqs. (15)-(16).
#[inline(always)]
pub(crate) fn friction_coefficient<L: Lane>(m: &impl Coefficients<L>, lift: L, velocity: L) -> L {
    let mu = L::select(velocity.ge(c(0.0)), m.mu_d_pos(), m.mu_d_neg());
    L::pick(
        lift.eq(c(0.0)),
        #[inline(always)]
        || mu,
        #[inline(always)]
        || mu * (lift * m.inv_four_x_max()).exp(),
    )
}

/// [`Model::friction_force`], eq. (14).
#[inline(always)]
pub(crate) fn friction_force<L: Lane>(m: &impl Coefficients<L>, lift: L, velocity: L, bristle: L, rate: L) -> L {
    friction_coefficient(m, lift, velocity) * (m.sigma0() * bristle + m.sigma1() * rate + m.sigma2() * velocity)
}

/// [`Model::other_forces`], eq. (1).
#[inline(always)]
pub(crate) fn other_forces<L: Lane>(m: &impl Coefficients<L>, lift: L, p_b: L, p_d: L, friction: L) -> L {
    p_b * m.a_b() - p_d * m.a_d() + m.mass() * m.gravity() - friction - spring_force(m, lift)
}

/// [`Model::net_force`], eq. (1).
#[inline(always)]
pub(crate) fn net_force<L: Lane>(m: &impl Coefficients<L>, s: &PlantState<L>, friction: L) -> L {
    other_forces(m, s.lift, s.p_b, s.p_d, friction) + s.p_c * m.a_c()
}

/// [`Model::held_by_stop`].
#[inline(always)]
pub(crate) fn held_by_stop<L: Lane>(m: &impl Coefficients<L>, s: &PlantState<L>, force: L) -> L::Mask {
    // All six comparisons are taken (a few instructions; no short circuit needed).
    let zero = c::<L>(0.0);
    let on_seat = s.lift.le(zero) & s.velocity.le(zero) & force.le(zero);
    let at_stroke_end = s.lift.ge(m.stroke_end()) & s.velocity.ge(zero) & force.ge(zero);
    on_seat | at_stroke_end
}

/// [`Model::chamber_b_rate`], eqs. (2), (5), (8).
#[inline(always)]
pub(crate) fn chamber_b_rate<L: Lane>(m: &impl Coefficients<L>, p_b: L, p_c: L, lift_rate: L) -> (L, L) {
    let q_b = m.port_b() * orifice(m, m.p_l() - p_b);
    let q_cb = m.c_lb() * (p_c - p_b);
    let slope = -m.beta_over_v_b() * (m.port_b() * orifice_slope(m, m.p_l() - p_b) + m.c_lb());
    (m.beta_over_v_b() * (q_b + q_cb - m.a_b() * lift_rate), slope)
}

/// [`Model::chamber_d_rate`], eqs. (4), (7), (9).
#[inline(always)]
pub(crate) fn chamber_d_rate<L: Lane>(m: &impl Coefficients<L>, p_d: L, p_c: L, lift_rate: L) -> (L, L) {
    let q_d = m.port_d() * orifice(m, m.p_l() - p_d);
    let q_cd = m.c_ld() * (p_c - p_d);
    let slope = -m.beta_over_v_d() * (m.port_d() * orifice_slope(m, m.p_l() - p_d) + m.c_ld());
    (m.beta_over_v_d() * (q_d + q_cd + m.a_d() * lift_rate), slope)
}

/// [`Model::pressure_rates`], eqs. (2)-(9).
#[inline(always)]
pub(crate) fn pressure_rates<L: Lane>(m: &impl Coefficients<L>, s: &PlantState<L>, lift_rate: L, x_v: L) -> [L; 3] {
    let q_cb = m.c_lb() * (s.p_c - s.p_b);
    let q_cd = m.c_ld() * (s.p_c - s.p_d);
    let q_c = valve_flow(m, x_v, s.p_c);
    [
        chamber_b_rate(m, s.p_b, s.p_c, lift_rate).0,
        m.beta_over_v_c() * (q_c - q_cb - q_cd - m.a_c() * lift_rate),
        chamber_d_rate(m, s.p_d, s.p_c, lift_rate).0,
    ]
}

/// [`Model::port_rates`].
#[inline(always)]
pub(crate) fn port_rates<L: Lane>(m: &impl Coefficients<L>, s: &PlantState<L>) -> (L, L) {
    (chamber_b_rate(m, s.p_b, s.p_c, c(0.0)).1, chamber_d_rate(m, s.p_d, s.p_c, c(0.0)).1)
}

/// d(dP_C/dt)/dP_C, eqs. (3), (6), (8)-(9).
#[inline(always)]
pub(crate) fn chamber_c_slope<L: Lane>(m: &impl Coefficients<L>, p_c: L, x_v: L) -> L {
    let valve = -x_v.abs() * orifice_slope(m, valve_drop(m, x_v, p_c));
    m.beta_over_v_c() * (m.valve_gain() * valve - m.c_lb() - m.c_ld())
}

/// d(dP_C/dt)/dt at fixed P_C while the opening moves at `opening_rate`.
#[inline(always)]
pub(crate) fn chamber_c_time_rate<L: Lane>(m: &impl Coefficients<L>, p_c: L, x_v: L, opening_rate: L) -> L {
    m.beta_over_v_c() * m.valve_gain() * orifice(m, valve_drop(m, x_v, p_c)) * opening_rate
}

/// [`Model::arrow_jacobian`]. Where a stop holds a lane's valve, its entries
/// but the pressures' self-rates are 0.
#[inline(always)]
pub(crate) fn arrow_jacobian<L: Lane>(
    m: &impl Coefficients<L>,
    s: &PlantState<L>,
    x_v: L,
    opening_rate: L,
) -> Arrow<STATE_DIM, L> {
    let zero = c::<L>(0.0);
    let (b_slope, d_slope) = port_rates(m, s);
    let c_slope = chamber_c_slope(m, s.p_c, x_v);
    let mut time_rate = [zero; STATE_DIM];
    time_rate[3] = chamber_c_time_rate(m, s.p_c, x_v, opening_rate);
    let v = s.velocity;
    let z_rate = bristle_rate(m, v, s.bristle);
    let friction = friction_force(m, s.lift, v, s.bristle, z_rate);
    let mut arrow = Arrow {
        hub: 1,
        diagonal: [zero, zero, b_slope, c_slope, d_slope, zero],
        column: [zero; STATE_DIM],
        row: [zero; STATE_DIM],
        time_rate,
    };
    let held = held_by_stop(m, s, net_force(m, s, friction));
    if L::all(held) {
        return arrow;
    }
    let moving = |value: L| L::select(held, zero, value);
    let coefficient = friction_coefficient(m, s.lift, v);
    let still = v.eq(zero);
    let z_self = L::pick(
        still,
        #[inline(always)]
        || zero,
        #[inline(always)]
        || -v.abs() / bristle_limit(m, v),
    );
    let z_of_v = L::pick(
        still,
        #[inline(always)]
        || c(1.0),
        #[inline(always)]
        || c::<L>(1.0) - c::<L>(1.0).copysign(v) * s.bristle / bristle_limit(m, v),
    );
    arrow.diagonal[5] = moving(z_self);
    arrow.diagonal[1] = moving(-coefficient * (m.sigma1() * z_of_v + m.sigma2()) * m.inv_m());
    arrow.column =
        [c(1.0), zero, -m.beta_over_v_b() * m.a_b(), -m.beta_over_v_c() * m.a_c(), m.beta_over_v_d() * m.a_d(), z_of_v]
            .map(moving);
    let friction_of_lift = L::pick(
        s.lift.eq(zero),
        #[inline(always)]
        || zero,
        #[inline(always)]
        || friction * m.inv_four_x_max(),
    );
    arrow.row = [
        -(spring_stiffness(m, s.lift) + friction_of_lift) * m.inv_m(),
        zero,
        m.a_b() * m.inv_m(),
        m.a_c() * m.inv_m(),
        -m.a_d() * m.inv_m(),
        -coefficient * (m.sigma0() + m.sigma1() * z_self) * m.inv_m(),
    ]
    .map(moving);
    arrow
}

/// [`Model::rhs`], eqs. (1)-(11), (14)-(17), (22), with the stops and the
/// cavitation floor.
#[inline(always)]
pub(crate) fn rhs<L: Lane>(m: &impl Coefficients<L>, s: &PlantState<L>, x_v: L) -> PlantState<L> {
    let zero = c::<L>(0.0);
    let v = s.velocity;
    let z_rate = bristle_rate(m, v, s.bristle);
    let force = net_force(m, s, friction_force(m, s.lift, v, s.bristle, z_rate));
    let held = held_by_stop(m, s, force);
    let lift_rate = L::select(held, zero, v);
    let [p_b_rate, p_c_rate, p_d_rate] = pressure_rates(m, s, lift_rate, x_v);
    let p_min = m.p_min();
    let floor = |pressure: L, rate: L| {
        L::select(
            L::both(
                pressure.le(p_min),
                #[inline(always)]
                || rate.lt(zero),
            ),
            zero,
            rate,
        )
    };
    PlantState {
        lift: lift_rate,
        velocity: L::select(held, zero, force * m.inv_m()),
        p_b: floor(s.p_b, p_b_rate),
        p_c: floor(s.p_c, p_c_rate),
        p_d: floor(s.p_d, p_d_rate),
        bristle: L::select(held, zero, z_rate),
    }
}
