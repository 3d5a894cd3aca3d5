//! The errors of policy files and of a policy's input, apart from the
//! policy so that the file reader and the episode runner name them too.

use thiserror::Error;

/// What can be wrong with a policy file or a policy's input.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum PolicyError {
    /// The file cannot be read (missing, unreadable, too large).
    #[error("policy file `{path}`: {message}")]
    Io { path: String, message: String },
    /// Not a valid safetensors container: truncated, a corrupt header, or tensor data that does not match its checksum.
    #[error("policy file `{path}`: not a valid policy container: {message}")]
    Container { path: String, message: String },
    /// The JSON metadata is missing, malformed or inconsistent.
    #[error("policy file `{path}`: metadata: {message}")]
    Metadata { path: String, message: String },
    /// A tensor the metadata needs is not in the file.
    #[error("policy file `{path}`: missing tensor `{tensor}`")]
    MissingTensor { path: String, tensor: String },
    /// A tensor has the wrong dtype or shape.
    #[error("policy file `{path}`: tensor `{tensor}`: {problem}")]
    TensorShape { path: String, tensor: String, problem: String },
    /// A tensor holds a value that cannot be used (NaN or infinite weights, negative variance, ...).
    #[error("policy file `{path}`: tensor `{tensor}` entry {index} is {value}: must be {allowed}")]
    TensorValue { path: String, tensor: String, index: usize, value: f64, allowed: &'static str },
    /// An observation of the wrong length.
    #[error("observation has {found} entries; the policy takes {expected}")]
    ObservationLength { expected: usize, found: usize },
    /// An observation entry that is NaN or infinite.
    #[error("observation entry {index} (`{name}`) is {value}: must be finite")]
    NonFiniteObservation { index: usize, name: String, value: f64 },
    /// The network produced a non-finite action (for example from an overflow); it is never returned.
    #[error("policy `{policy}` produced a non-finite action entry {index} ({value})")]
    NonFiniteAction { policy: String, index: usize, value: f64 },
    /// The policy does not fit the task it is asked to drive (observation names, action length).
    #[error("policy `{policy}` does not fit the task: {message}")]
    TaskMismatch { policy: String, message: String },
    /// An episode under the policy ended in a numerical failure.
    #[error("{case}: the episode failed: {message}")]
    EpisodeFailed { case: String, message: String },
    /// The task or closed loop under the policy rejected an input or failed.
    #[error(transparent)]
    Task(#[from] crate::error::Error),
}

impl PolicyError {
    /// The error with the file's path filled in.
    pub(super) fn in_file(self, file: &str) -> Self {
        let mut error = self;
        match &mut error {
            Self::Io { path, .. }
            | Self::Container { path, .. }
            | Self::Metadata { path, .. }
            | Self::MissingTensor { path, .. }
            | Self::TensorShape { path, .. }
            | Self::TensorValue { path, .. } => *path = file.to_string(),
            Self::ObservationLength { .. }
            | Self::NonFiniteObservation { .. }
            | Self::NonFiniteAction { .. }
            | Self::TaskMismatch { .. }
            | Self::EpisodeFailed { .. }
            | Self::Task(_) => {}
        }
        error
    }
}
