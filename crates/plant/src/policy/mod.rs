//! Learned policies in the Rust loop: a multilayer perceptron exported from a
//! stable-baselines3 agent (`python -m agents.export`), evaluated with
//! `nalgebra` and no allocation per call, and [`Learned`], the baseline
//! controller with the policy acting on the task's observation every
//! `decimation` ticks.
//!
//! [`Policy::act`] computes what SB3's `model.predict(vec_normalize.normalize_obs(obs),
//! deterministic=True)` does: the observation normalized in float64 and
//! rounded to float32 (as SB3 feeds torch), the dense layers, an optional
//! clip and tanh squashing, then the action bounds. The file's float32
//! weights are evaluated in float64, so the result is the exact value of
//! the network that torch rounds in float32: the two differ by torch's
//! rounding, a few 1e-6 for the shipped networks.
//!
//! ```no_run
//! use fvvha_plant::policy::{Learned, Policy};
//!
//! let policy = Policy::load("agents/results/residual/policy.safetensors")?;
//! let config = policy.task_config().clone();
//! let mut learned = Learned::new(policy, config)?;
//! let episode = learned.run_episode(0, None)?;
//! println!("{} cycles, last RMS error {:.4} mm", episode.cycles.len(), episode.cycles[1].rms_error * 1e3);
//! # Ok::<(), fvvha_plant::PolicyError>(())
//! ```

mod error;
mod file;
mod learned;
mod network;

pub use error::PolicyError;
pub use file::{
    Activation, Bounds, LayerMetadata, NormalizationMetadata, PolicyMetadata, Squash, FORMAT_VERSION, METADATA_KEY,
};
pub use learned::{Episode, Learned};
pub use network::Policy;
