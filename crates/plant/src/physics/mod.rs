//! Layer 1, physics: the plant's parameters and equations (eqs. 1-17, 22),
//! the proportional valve, the sensors, the integrators and the arithmetic
//! and random sources they share. Imports only [`crate::error`].

pub mod exp;
pub mod lanes;
pub mod math;
pub mod ode;
pub mod params;
pub mod plant;
pub mod rng;
pub mod sensors;
pub mod valve;
