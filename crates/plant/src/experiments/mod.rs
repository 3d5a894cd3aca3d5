//! Layer 5, experiments, beside the RL task: the paper's cases ([`cases`]),
//! the gain-tuning procedure ([`tuning`]) and the closed loop's stability
//! analysis ([`analysis`]). Built on the closed loop; the task and the
//! learned policy are not used here.

pub mod analysis;
pub mod cases;
pub mod tuning;
