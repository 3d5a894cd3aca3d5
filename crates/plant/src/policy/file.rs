//! The policy file: a `safetensors` container whose tensors are the network's
//! weights, the observation statistics and the action bounds, and whose
//! `__metadata__` entry [`METADATA_KEY`] holds the rest as JSON
//! ([`PolicyMetadata`]). `agents/export.py` writes it.

use std::path::Path;

use safetensors::tensor::Metadata;
use safetensors::{Dtype, SafeTensors};
use serde::Deserialize;
use sha2::{Digest, Sha256};

use super::error::PolicyError;
use crate::task::TaskConfig;

/// The `__metadata__` key whose value is the JSON of [`PolicyMetadata`].
pub const METADATA_KEY: &str = "fvvha_policy";
/// The format version this crate reads.
pub const FORMAT_VERSION: u32 = 1;
/// Files larger than this are refused before they are read.
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// Names of the tensors of dense layer `index`.
pub fn weight_name(index: usize) -> String {
    format!("layers.{index}.weight")
}
pub fn bias_name(index: usize) -> String {
    format!("layers.{index}.bias")
}
pub const OBSERVATION_MEAN: &str = "observation.mean";
pub const OBSERVATION_VAR: &str = "observation.var";
pub const ACTION_LOW: &str = "action.low";
pub const ACTION_HIGH: &str = "action.high";

/// The elementwise function after a dense layer.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    Identity,
    Relu,
    Tanh,
    /// ELU with alpha 1 (torch's default).
    Elu,
    /// Leaky ReLU with the given negative slope.
    LeakyRelu(f32),
}

impl Activation {
    pub(super) fn apply(self, x: f64) -> f64 {
        match self {
            Self::Identity => x,
            Self::Relu => x.max(0.0),
            Self::Tanh => x.tanh(),
            Self::Elu => {
                if x > 0.0 {
                    x
                } else {
                    x.exp_m1()
                }
            }
            Self::LeakyRelu(slope) => {
                if x >= 0.0 {
                    x
                } else {
                    f64::from(slope) * x
                }
            }
        }
    }
}

/// One dense layer: `layers.<i>.weight` (out x in), `layers.<i>.bias` (out), then the activation.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerMetadata {
    pub activation: Activation,
}

/// VecNormalize's observation normalization: `clip((obs - mean) / sqrt(var + epsilon), -clip, clip)`
/// with `observation.mean` and `observation.var` as tensors.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormalizationMetadata {
    pub epsilon: f64,
    pub clip: f64,
}

/// The squashing of the network's output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Squash {
    None,
    Tanh,
}

/// How the (squashed) output becomes an action within `action.low`..`action.high`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Bounds {
    /// From [-1, 1] to the bounds: `low + 0.5 (a + 1) (high - low)` (squashed policies).
    Unscale,
    /// Clipped to the bounds (Gaussian policies without squashing).
    Clip,
}

/// Everything of the file that is not a tensor.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyMetadata {
    pub format_version: u32,
    /// The policy's name (the run folder's, by default).
    pub name: String,
    /// The algorithm that trained it ("sac", "td3", "ppo").
    pub algorithm: String,
    /// The environment id and keyword arguments it was trained on.
    pub env_id: String,
    pub env_kwargs: serde_json::Value,
    /// The task those give, resolved (valve parameters and gain tables included).
    pub task_config: TaskConfig,
    pub observation_names: Vec<String>,
    pub layers: Vec<LayerMetadata>,
    pub normalization: Option<NormalizationMetadata>,
    /// A clip of the last layer's output before squashing (SAC's `clip_mean` with gSDE).
    pub pre_squash_clip: Option<f32>,
    pub squash: Squash,
    pub bounds: Bounds,
    /// SHA-256 of the data section (every tensor's bytes), hex.
    pub data_sha256: String,
}

/// One dense layer's tensors: the weight as rows x columns in row-major
/// order, rows, columns, and the bias.
pub(super) type DenseTensors = (Vec<f32>, usize, usize, Vec<f32>);

/// The observation's mean and variance.
pub(super) type ObservationStatistics = (Vec<f64>, Vec<f64>);

/// The parsed file: metadata and the tensors it names, as plain vectors.
pub(super) struct PolicyFile {
    pub metadata: PolicyMetadata,
    pub layers: Vec<DenseTensors>,
    pub mean_var: Option<ObservationStatistics>,
    pub low: Vec<f32>,
    pub high: Vec<f32>,
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl PolicyFile {
    pub fn read(path: &Path) -> Result<Self, PolicyError> {
        let shown = path.display().to_string();
        let io = |message: String| PolicyError::Io { path: shown.clone(), message };
        let size = std::fs::metadata(path).map_err(|e| io(e.to_string()))?.len();
        if size > MAX_FILE_BYTES {
            return Err(io(format!("{size} bytes; a policy file has at most {MAX_FILE_BYTES}")));
        }
        let bytes = std::fs::read(path).map_err(|e| io(e.to_string()))?;
        Self::parse(&bytes).map_err(|problem| problem.in_file(&shown))
    }

    /// Parses the bytes of a file; errors carry an empty path until [`PolicyError::in_file`].
    fn parse(bytes: &[u8]) -> Result<Self, PolicyError> {
        let tensors = SafeTensors::deserialize(bytes).map_err(|e| container_error(e.to_string()))?;
        let (header_len, header) = SafeTensors::read_metadata(bytes).map_err(|e| container_error(e.to_string()))?;
        let metadata = parse_metadata(&header)?;
        // The data section follows the 8-byte length and the header.
        check_digest(&bytes[8 + header_len..], &metadata.data_sha256)?;
        let tensors = Tensors(tensors);
        let layers = read_layers(&tensors, &metadata)?;
        // The action bounds have the last layer's outputs (`read_layers` refuses no layers).
        let action_dim = layers.last().map_or(0, |&(_, rows, _, _)| rows);
        let low = tensors.f32_vector(ACTION_LOW, action_dim)?;
        let high = tensors.f32_vector(ACTION_HIGH, action_dim)?;
        let mean_var = read_normalization(&tensors, &metadata)?;
        Ok(Self { metadata, layers, mean_var, low, high })
    }
}

fn container_error(message: String) -> PolicyError {
    PolicyError::Container { path: String::new(), message }
}

fn metadata_error(message: String) -> PolicyError {
    PolicyError::Metadata { path: String::new(), message }
}

fn shape_error(tensor: &str, problem: String) -> PolicyError {
    PolicyError::TensorShape { path: String::new(), tensor: tensor.to_string(), problem }
}

/// The policy's metadata from the container's header: present, of the
/// metadata's shape and of the format version this crate reads.
fn parse_metadata(header: &Metadata) -> Result<PolicyMetadata, PolicyError> {
    let text = header
        .metadata()
        .as_ref()
        .and_then(|m| m.get(METADATA_KEY))
        .ok_or_else(|| metadata_error(format!("no `{METADATA_KEY}` entry: not an exported policy")))?;
    let metadata: PolicyMetadata = serde_json::from_str(text).map_err(|e| metadata_error(e.to_string()))?;
    if metadata.format_version != FORMAT_VERSION {
        return Err(metadata_error(format!(
            "format_version {} (this version reads {FORMAT_VERSION})",
            metadata.format_version
        )));
    }
    Ok(metadata)
}

/// Checks the data section against the SHA-256 the metadata `recorded`.
fn check_digest(data: &[u8], recorded: &str) -> Result<(), PolicyError> {
    let digest = hex(&Sha256::digest(data));
    if digest != recorded {
        return Err(container_error(format!(
            "the tensor data's SHA-256 is {digest}, the metadata records {recorded}: the file was altered"
        )));
    }
    Ok(())
}

/// The dense layers' weights and biases as [`PolicyFile::layers`] holds
/// them, each layer taking the previous one's outputs (the first the
/// observation).
fn read_layers(tensors: &Tensors, metadata: &PolicyMetadata) -> Result<Vec<DenseTensors>, PolicyError> {
    if metadata.layers.is_empty() {
        return Err(metadata_error("no layers".into()));
    }
    let obs_dim = metadata.observation_names.len();
    if obs_dim == 0 {
        return Err(metadata_error("no observation_names".into()));
    }
    let mut layers = Vec::with_capacity(metadata.layers.len());
    let mut inputs = obs_dim;
    for index in 0..metadata.layers.len() {
        let (weight_key, bias_key) = (weight_name(index), bias_name(index));
        let (weight, shape) = tensors.f32s(&weight_key)?;
        let &[rows, columns] = shape.as_slice() else {
            return Err(shape_error(&weight_key, format!("shape {shape:?}, expected [outputs, {inputs}]")));
        };
        if columns != inputs || rows == 0 {
            return Err(shape_error(&weight_key, format!("shape {shape:?}, expected [outputs, {inputs}]")));
        }
        let bias = tensors.f32_vector(&bias_key, rows)?;
        layers.push((weight, rows, columns, bias));
        inputs = rows;
    }
    Ok(layers)
}

/// The observation's mean and variance, if the metadata normalizes it.
fn read_normalization(
    tensors: &Tensors,
    metadata: &PolicyMetadata,
) -> Result<Option<ObservationStatistics>, PolicyError> {
    let obs_dim = metadata.observation_names.len();
    match metadata.normalization {
        None => Ok(None),
        Some(_) => {
            let mean = tensors.f64_vector(OBSERVATION_MEAN, obs_dim)?;
            let var = tensors.f64_vector(OBSERVATION_VAR, obs_dim)?;
            Ok(Some((mean, var)))
        }
    }
}

/// The container's tensors by name, each checked for its dtype (and, as a
/// vector, its length) as it is read.
struct Tensors<'data>(SafeTensors<'data>);

impl Tensors<'_> {
    fn bytes(&self, name: &str, dtype: Dtype) -> Result<(&[u8], Vec<usize>), PolicyError> {
        let view = self
            .0
            .tensor(name)
            .map_err(|_| PolicyError::MissingTensor { path: String::new(), tensor: name.to_string() })?;
        if view.dtype() != dtype {
            return Err(shape_error(name, format!("dtype {:?}, expected {dtype:?}", view.dtype())));
        }
        Ok((view.data(), view.shape().to_vec()))
    }

    fn f32s(&self, name: &str) -> Result<(Vec<f32>, Vec<usize>), PolicyError> {
        let (data, shape) = self.bytes(name, Dtype::F32)?;
        let values = data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
        Ok((values, shape))
    }

    fn f64s(&self, name: &str) -> Result<(Vec<f64>, Vec<usize>), PolicyError> {
        let (data, shape) = self.bytes(name, Dtype::F64)?;
        let values = data.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes"))).collect();
        Ok((values, shape))
    }

    fn f32_vector(&self, name: &str, len: usize) -> Result<Vec<f32>, PolicyError> {
        let (values, shape) = self.f32s(name)?;
        vector_of(name, &shape, len)?;
        Ok(values)
    }

    fn f64_vector(&self, name: &str, len: usize) -> Result<Vec<f64>, PolicyError> {
        let (values, shape) = self.f64s(name)?;
        vector_of(name, &shape, len)?;
        Ok(values)
    }
}

/// Checks that the tensor `name` of `shape` is a vector of `len` entries.
fn vector_of(name: &str, shape: &[usize], len: usize) -> Result<(), PolicyError> {
    if shape == [len] {
        Ok(())
    } else {
        Err(shape_error(name, format!("shape {shape:?}, expected [{len}]")))
    }
}
