//! The parameters prepared for the plant's equations ([`super::equations`]
//! reads them, [`Model`]'s methods in the parent module call those).

use crate::physics::params::Params;

/// The parameters prepared for the right-hand side: the combinations the
/// equations use, computed once (divisions and square roots out of the
/// per-step path). Every physics function of the plant is a method of this.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Model {
    pub(super) params: Params,
    pub(super) two_over_rho: f64,
    pub(super) laminar_root: f64,
    pub(super) inv_laminar_dp: f64,
    pub(super) inv_stribeck_velocity: f64,
    /// (v/v_s)^2 above which alpha_1 exp(-(v/v_s)^2) < alpha_0 eps / 7, below
    /// half an ulp of alpha_0, so adding it cannot change the sum.
    pub(super) stribeck_cutoff: f64,
    pub(super) inv_four_x_max: f64,
    pub(super) inv_m: f64,
    pub(super) beta_over_v_b: f64,
    pub(super) beta_over_v_c: f64,
    pub(super) beta_over_v_d: f64,
    pub(super) port_b: f64,
    pub(super) port_d: f64,
    pub(super) valve_gain: f64,
}

impl Model {
    /// Validates the parameters and prepares them.
    pub fn new(params: Params) -> crate::error::Result<Self> {
        params.validate()?;
        let p = params;
        Ok(Self {
            two_over_rho: 2.0 / p.rho,
            laminar_root: (2.0 / p.rho * p.laminar_dp).sqrt(),
            inv_laminar_dp: 1.0 / p.laminar_dp,
            inv_stribeck_velocity: 1.0 / p.stribeck_velocity,
            stribeck_cutoff: (p.alpha1 / (p.alpha0 * f64::EPSILON)).ln().max(0.0) + 2.0,
            inv_four_x_max: 1.0 / (4.0 * p.x_max),
            inv_m: 1.0 / p.m,
            beta_over_v_b: p.beta_e / p.v_b,
            beta_over_v_c: p.beta_e / p.v_c,
            beta_over_v_d: p.beta_e / p.v_d,
            port_b: p.c_db * p.a_vb,
            port_d: p.c_dd * p.a_vd,
            valve_gain: p.c_dc * p.omega,
            params,
        })
    }

    pub fn params(&self) -> &Params {
        &self.params
    }
}
