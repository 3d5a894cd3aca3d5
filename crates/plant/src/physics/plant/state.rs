//! The plant's state (eq. 21), of one plant or of several on lanes.

use crate::physics::params::Params;

/// Number of plant state variables.
pub const STATE_DIM: usize = 6;

/// Plant state (eq. 21), SI units: of one plant, or of several, one per
/// lane of `L` (the batched step).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlantState<L = f64> {
    /// Engine-valve lift y = x_1 \[m\], 0 on the seat.
    pub lift: L,
    /// Engine-valve velocity x_2 \[m/s\], positive opening.
    pub velocity: L,
    /// Chamber B pressure x_3 \[Pa\], absolute.
    pub p_b: L,
    /// Chamber C pressure x_4 \[Pa\], absolute.
    pub p_c: L,
    /// Chamber D pressure x_5 \[Pa\], absolute.
    pub p_d: L,
    /// LuGre bristle deflection x_6 = z \[m\].
    pub bristle: L,
}

impl<L: Copy> PlantState<L> {
    pub fn to_array(&self) -> [L; STATE_DIM] {
        [self.lift, self.velocity, self.p_b, self.p_c, self.p_d, self.bristle]
    }

    pub fn from_array(x: &[L; STATE_DIM]) -> Self {
        Self { lift: x[0], velocity: x[1], p_b: x[2], p_c: x[3], p_d: x[4], bristle: x[5] }
    }
}

impl PlantState {
    /// At rest on the seat with every chamber at the low pressure P_l.
    pub fn at_rest(p: &Params) -> Self {
        Self { lift: 0.0, velocity: 0.0, p_b: p.p_l, p_c: p.p_l, p_d: p.p_l, bristle: 0.0 }
    }

    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}
