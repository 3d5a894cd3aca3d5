//! The exported network as it acts: the file's tensors checked and prepared
//! into dense layers, evaluated in float64 without allocation.

use std::path::Path;

use nalgebra::{DMatrix, DVector};

use super::error::PolicyError;
use super::file::{self, Activation, Bounds, NormalizationMetadata, PolicyFile, PolicyMetadata, Squash};
use crate::task::TaskConfig;

/// One dense layer with its output buffer.
#[derive(Debug, Clone)]
struct Dense {
    weight: DMatrix<f64>,
    bias: DVector<f64>,
    activation: Activation,
    output: DVector<f64>,
}

/// The observation statistics, with `sqrt(var + epsilon)` computed once as VecNormalize does per call.
#[derive(Debug, Clone)]
struct Normalization {
    mean: Vec<f64>,
    std: Vec<f64>,
    clip: f64,
}

/// An exported policy, ready to act.
#[derive(Debug, Clone)]
pub struct Policy {
    metadata: PolicyMetadata,
    normalization: Option<Normalization>,
    layers: Vec<Dense>,
    input: DVector<f64>,
    low: Vec<f64>,
    high: Vec<f64>,
    action: Vec<f64>,
}

/// Rejects the first entry of `values` for which `ok` fails.
fn check_values<T: Copy + Into<f64>>(
    tensor: &str,
    values: &[T],
    allowed: &'static str,
    ok: impl Fn(f64) -> bool,
) -> Result<(), PolicyError> {
    match values.iter().map(|&v| v.into()).enumerate().find(|&(_, v)| !ok(v)) {
        Some((index, value)) => {
            Err(PolicyError::TensorValue { path: String::new(), tensor: tensor.to_string(), index, value, allowed })
        }
        None => Ok(()),
    }
}

impl Policy {
    /// Reads, checks and prepares the policy file at `path`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, PolicyError> {
        let path = path.as_ref();
        let file = PolicyFile::read(path)?;
        Self::from_file(file).map_err(|e| e.in_file(&path.display().to_string()))
    }

    fn from_file(file: PolicyFile) -> Result<Self, PolicyError> {
        let PolicyFile { metadata, layers, mean_var, low, high } = file;
        let metadata_error = |message: String| PolicyError::Metadata { path: String::new(), message };
        let finite = |v: f64| v.is_finite();
        let mut dense = Vec::with_capacity(layers.len());
        for (index, ((weight, rows, columns, bias), spec)) in layers.into_iter().zip(&metadata.layers).enumerate() {
            check_values(&file::weight_name(index), &weight, "finite", finite)?;
            check_values(&file::bias_name(index), &bias, "finite", finite)?;
            if let Activation::LeakyRelu(slope) = spec.activation {
                if !slope.is_finite() {
                    return Err(metadata_error(format!("layer {index}: leaky_relu slope {slope} must be finite")));
                }
            }
            dense.push(Dense {
                weight: DMatrix::from_row_slice(rows, columns, &weight).map(f64::from),
                bias: DVector::from_iterator(rows, bias.into_iter().map(f64::from)),
                activation: spec.activation,
                output: DVector::zeros(rows),
            });
        }
        check_values(file::ACTION_LOW, &low, "finite", finite)?;
        check_values(file::ACTION_HIGH, &high, "finite", finite)?;
        if let Some(index) = low.iter().zip(&high).position(|(lo, hi)| lo > hi) {
            return Err(PolicyError::TensorValue {
                path: String::new(),
                tensor: file::ACTION_HIGH.to_string(),
                index,
                value: f64::from(high[index]),
                allowed: "at least action.low",
            });
        }
        if let Some(clip) = metadata.pre_squash_clip.filter(|c| !(c.is_finite() && *c > 0.0)) {
            return Err(metadata_error(format!("pre_squash_clip {clip} must be finite and > 0")));
        }
        let normalization = match (metadata.normalization, mean_var) {
            (Some(NormalizationMetadata { epsilon, clip }), Some((mean, var))) => {
                if !(epsilon.is_finite() && epsilon > 0.0) {
                    return Err(metadata_error(format!("normalization.epsilon {epsilon} must be finite and > 0")));
                }
                if !(clip.is_finite() && clip > 0.0) {
                    return Err(metadata_error(format!("normalization.clip {clip} must be finite and > 0")));
                }
                check_values(file::OBSERVATION_MEAN, &mean, "finite", finite)?;
                check_values(file::OBSERVATION_VAR, &var, "finite and >= 0", |v| v.is_finite() && v >= 0.0)?;
                let std = var.iter().map(|v| (v + epsilon).sqrt()).collect();
                Some(Normalization { mean, std, clip })
            }
            _ => None,
        };
        let obs_dim = metadata.observation_names.len();
        let action_dim = low.len();
        Ok(Self {
            metadata,
            normalization,
            layers: dense,
            input: DVector::zeros(obs_dim),
            low: low.into_iter().map(f64::from).collect(),
            high: high.into_iter().map(f64::from).collect(),
            action: vec![0.0; action_dim],
        })
    }

    /// Everything of the file that is not a tensor.
    pub fn metadata(&self) -> &PolicyMetadata {
        &self.metadata
    }
    pub fn name(&self) -> &str {
        &self.metadata.name
    }
    /// The task the policy was trained on (valve, gains, action mode, decimation, ...).
    pub fn task_config(&self) -> &TaskConfig {
        &self.metadata.task_config
    }
    pub fn observation_names(&self) -> &[String] {
        &self.metadata.observation_names
    }
    pub fn obs_dim(&self) -> usize {
        self.input.len()
    }
    pub fn action_dim(&self) -> usize {
        self.action.len()
    }
    /// Widths of the dense layers' outputs, the last being the action's.
    pub fn layer_sizes(&self) -> Vec<usize> {
        self.layers.iter().map(|l| l.output.len()).collect()
    }

    /// The deterministic action for one raw (unnormalized) observation.
    /// Allocation-free; the returned slice is overwritten by the next call.
    pub fn act<T: Copy + Into<f64>>(&mut self, observation: &[T]) -> Result<&[f64], PolicyError> {
        if observation.len() != self.input.len() {
            return Err(PolicyError::ObservationLength { expected: self.input.len(), found: observation.len() });
        }
        for (index, (slot, &raw)) in self.input.iter_mut().zip(observation).enumerate() {
            let value: f64 = raw.into();
            if !value.is_finite() {
                let name = self.metadata.observation_names[index].clone();
                return Err(PolicyError::NonFiniteObservation { index, name, value });
            }
            let normalized = match &self.normalization {
                Some(n) => ((value - n.mean[index]) / n.std[index]).clamp(-n.clip, n.clip),
                None => value,
            };
            // SB3 hands torch float32 observations.
            *slot = f64::from(normalized as f32);
        }
        for index in 0..self.layers.len() {
            let (done, rest) = self.layers.split_at_mut(index);
            let input = done.last().map_or(&self.input, |previous| &previous.output);
            let layer = &mut rest[0];
            layer.output.gemv(1.0, &layer.weight, input, 0.0);
            layer.output += &layer.bias;
            let activation = layer.activation;
            layer.output.apply(|x| *x = activation.apply(*x));
        }
        let output = &self.layers.last().expect("at least one layer").output;
        for (index, (slot, &raw)) in self.action.iter_mut().zip(output.iter()).enumerate() {
            let mut a = raw;
            if let Some(clip) = self.metadata.pre_squash_clip {
                let clip = f64::from(clip);
                a = a.clamp(-clip, clip);
            }
            if self.metadata.squash == Squash::Tanh {
                a = a.tanh();
            }
            let (low, high) = (self.low[index], self.high[index]);
            a = match self.metadata.bounds {
                Bounds::Unscale => low + 0.5 * (a + 1.0) * (high - low),
                Bounds::Clip => a.clamp(low, high),
            };
            if !a.is_finite() {
                return Err(PolicyError::NonFiniteAction { policy: self.metadata.name.clone(), index, value: a });
            }
            *slot = a;
        }
        Ok(&self.action)
    }
}
