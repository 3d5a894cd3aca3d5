//! A task's complete state as bytes, for pickling and copying an
//! environment mid-episode without replaying it: the configuration, the
//! seed streams, the plant, valve, sensors, controller and the episode's
//! progress. Restoring reads no files and continues exactly as the original.
//!
//! Layout: [`MAGIC`], the format number, the crate version, a SHA-256 digest
//! of the payload, then the payload (the task in CBOR). The digest is checked
//! before anything is decoded, so a truncated or altered snapshot is an
//! error, not a different task. Like any pickle, a snapshot is trusted
//! input: it is the state of a task this crate built.

use sha2::{Digest, Sha256};

use super::Task;
use crate::error::{Error, Result};

/// The first bytes of a task snapshot.
pub const MAGIC: &[u8; 8] = b"FVVHATSK";
/// The layout's number; a snapshot of another layout is refused.
const FORMAT: u16 = 1;
const VERSION: &str = env!("CARGO_PKG_VERSION");
const DIGEST_BYTES: usize = 32;

fn snapshot_error(message: impl Into<String>) -> Error {
    Error::Snapshot { message: message.into() }
}

impl Task {
    /// The task's complete state (see the module documentation).
    pub fn snapshot(&self) -> Vec<u8> {
        let mut payload = Vec::new();
        ciborium::into_writer(self, &mut payload).expect("a task encodes into memory");
        let mut bytes = Vec::with_capacity(payload.len() + 64);
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&FORMAT.to_le_bytes());
        bytes.push(VERSION.len() as u8);
        bytes.extend_from_slice(VERSION.as_bytes());
        bytes.extend_from_slice(&Sha256::digest(&payload));
        bytes.extend_from_slice(&payload);
        bytes
    }

    /// The task of a [`Task::snapshot`] of this crate version.
    pub fn from_snapshot(bytes: &[u8]) -> Result<Self> {
        let rest = bytes.strip_prefix(MAGIC).ok_or_else(|| snapshot_error("not a task snapshot"))?;
        let (format, rest) = rest.split_at_checked(2).ok_or_else(|| snapshot_error("truncated"))?;
        if format != FORMAT.to_le_bytes() {
            return Err(snapshot_error(format!("format {format:?}, expected {FORMAT}")));
        }
        let (&length, rest) = rest.split_first().ok_or_else(|| snapshot_error("truncated"))?;
        let (version, rest) = rest.split_at_checked(length.into()).ok_or_else(|| snapshot_error("truncated"))?;
        if version != VERSION.as_bytes() {
            return Err(snapshot_error(format!(
                "written by fvvha-plant {}, this is {VERSION}",
                String::from_utf8_lossy(version)
            )));
        }
        let (digest, payload) = rest.split_at_checked(DIGEST_BYTES).ok_or_else(|| snapshot_error("truncated"))?;
        if Sha256::digest(payload).as_slice() != digest {
            return Err(snapshot_error("the digest does not match: truncated or altered"));
        }
        let task: Self = ciborium::from_reader(payload).map_err(|e| snapshot_error(e.to_string()))?;
        let nominal = task.config.validate()?;
        if nominal != task.nominal || task.last_obs.len() != Self::obs_dim_of(&task.config) {
            return Err(snapshot_error("the state does not belong to its configuration"));
        }
        Ok(task)
    }
}
