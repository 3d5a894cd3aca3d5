//! Layer 4, the closed loop: plant, valve, sensors, controller and reference
//! stepped tick by tick ([`sim`]), many loops ticked together ([`batch`]), and what each engine cycle measured
//! ([`metrics`]).

pub mod batch;
pub mod metrics;
pub mod sim;
