//! Layer 5, experiments, beside the RL task: the paper's cases ([`cases`]),
//! the gain-tuning procedure ([`tuning`]), the closed loop's stability
//! analysis ([`analysis`]), and the runner that runs their independent
//! simulations together ([`batch`]). Built on the closed loop; the task and the
//! learned policy are not used here.

pub mod analysis;
pub mod batch;
pub mod cases;
pub mod tuning;
