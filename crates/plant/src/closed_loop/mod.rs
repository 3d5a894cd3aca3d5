//! Layer 4, the closed loop: plant, valve, sensors, controller and reference
//! stepped tick by tick ([`sim`]), many loops ticked together ([`batch`]), the norm-optimal ILC's lifted model identified on it ([`lifted`]), and what each engine cycle measured
//! ([`metrics`]).

pub mod batch;
pub mod lifted;
pub mod metrics;
pub mod sim;
