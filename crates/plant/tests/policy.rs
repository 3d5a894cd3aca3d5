//! Policy files: the network's arithmetic against values computed here, the
//! shipped policies in the task, and every kind of bad file and input.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use fvvha_plant::policy::{Learned, Policy, PolicyError, METADATA_KEY};
use fvvha_plant::task::{OBSERVATION_NAMES, OBS_BOUND};
use fvvha_plant::TaskConfig;
use safetensors::Dtype;
use serde_json::{json, Value};
use sha2::{Digest, Sha256};

/// The shipped residual agent's export.
fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../agents/results").join(name).join("policy.safetensors")
}

/// A tensor of the test files: name, dtype, shape, little-endian bytes.
struct Tensor(String, Dtype, Vec<usize>, Vec<u8>);

fn f32s(name: &str, shape: &[usize], values: &[f32]) -> Tensor {
    Tensor(name.into(), Dtype::F32, shape.to_vec(), values.iter().flat_map(|v| v.to_le_bytes()).collect())
}
fn f64s(name: &str, shape: &[usize], values: &[f64]) -> Tensor {
    Tensor(name.into(), Dtype::F64, shape.to_vec(), values.iter().flat_map(|v| v.to_le_bytes()).collect())
}

/// A safetensors container, written out here by its documented layout: the
/// header's length (u64 little-endian), the JSON header padded to 8 bytes, the data.
fn container(tensors: &[Tensor], metadata: Option<HashMap<String, String>>) -> Vec<u8> {
    let mut header = serde_json::Map::new();
    let mut data = Vec::new();
    for Tensor(name, dtype, shape, bytes) in tensors {
        let dtype = format!("{dtype:?}");
        let offsets = [data.len(), data.len() + bytes.len()];
        header.insert(name.clone(), json!({"dtype": dtype, "shape": shape, "data_offsets": offsets}));
        data.extend_from_slice(bytes);
    }
    if let Some(metadata) = metadata {
        header.insert("__metadata__".into(), json!(metadata));
    }
    let mut text = Value::Object(header).to_string().into_bytes();
    text.resize(text.len().div_ceil(8) * 8, b' ');
    let mut out = (text.len() as u64).to_le_bytes().to_vec();
    out.extend(text);
    out.extend(data);
    out
}

/// Writes a policy file as the exporter does: the metadata with the data section's checksum.
fn write(dir: &Path, name: &str, tensors: &[Tensor], mut metadata: Value) -> PathBuf {
    let unsigned = container(tensors, None);
    let header = u64::from_le_bytes(unsigned[..8].try_into().unwrap()) as usize;
    let digest: String = Sha256::digest(&unsigned[8 + header..]).iter().map(|b| format!("{b:02x}")).collect();
    metadata["data_sha256"] = json!(digest);
    let bytes = container(tensors, Some(HashMap::from([(METADATA_KEY.to_string(), metadata.to_string())])));
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

fn temp_dir(test: &str) -> PathBuf {
    // Under the target directory, which cargo clean removes; not the system temp directory.
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("policy-{test}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn metadata(observations: usize, layers: Value) -> Value {
    json!({
        "format_version": 1,
        "name": "tiny",
        "algorithm": "sac",
        "env_id": "fvvha_gym/ValveLift-v1",
        "env_kwargs": {},
        "task_config": serde_json::to_value(TaskConfig::default()).unwrap(),
        "observation_names": (0..observations).map(|i| format!("o{i}")).collect::<Vec<_>>(),
        "layers": layers,
        "normalization": {"epsilon": 1e-8, "clip": 5.0},
        "pre_squash_clip": 2.0,
        "squash": "tanh",
        "bounds": "unscale",
    })
}

/// 2 observations -> 3 ReLU units -> 1, normalized, clipped at 2, tanh, bounds [-2, 3].
const W0: [f32; 6] = [1.0, -2.0, 0.5, 0.25, -1.0, 1.0];
const B0: [f32; 3] = [0.1, 0.0, -0.2];
const W1: [f32; 3] = [1.0, 1.0, -1.0];
const B1: [f32; 1] = [0.05];
const MEAN: [f64; 2] = [1.0, -1.0];
const VAR: [f64; 2] = [4.0, 0.25];
const LOW: f32 = -2.0;
const HIGH: f32 = 3.0;

fn tiny_tensors() -> Vec<Tensor> {
    vec![
        f32s("layers.0.weight", &[3, 2], &W0),
        f32s("layers.0.bias", &[3], &B0),
        f32s("layers.1.weight", &[1, 3], &W1),
        f32s("layers.1.bias", &[1], &B1),
        f64s("observation.mean", &[2], &MEAN),
        f64s("observation.var", &[2], &VAR),
        f32s("action.low", &[1], &[LOW]),
        f32s("action.high", &[1], &[HIGH]),
    ]
}

fn tiny_metadata() -> Value {
    metadata(2, json!([{"activation": "relu"}, {"activation": "identity"}]))
}

/// The tiny network in float64, written out.
fn tiny_expected(obs: [f64; 2]) -> f64 {
    let x: Vec<f64> = (0..2).map(|i| ((obs[i] - MEAN[i]) / (VAR[i] + 1e-8).sqrt()).clamp(-5.0, 5.0)).collect();
    let hidden: Vec<f64> = (0..3)
        .map(|r| (f64::from(W0[2 * r]) * x[0] + f64::from(W0[2 * r + 1]) * x[1] + f64::from(B0[r])).max(0.0))
        .collect();
    let out = (0..3).map(|r| f64::from(W1[r]) * hidden[r]).sum::<f64>() + f64::from(B1[0]);
    let squashed = out.clamp(-2.0, 2.0).tanh();
    f64::from(LOW) + 0.5 * (squashed + 1.0) * f64::from(HIGH - LOW)
}

#[test]
fn the_network_computes_normalization_layers_clip_squash_and_bounds() {
    let dir = temp_dir("arithmetic");
    let mut policy = Policy::load(write(&dir, "tiny.safetensors", &tiny_tensors(), tiny_metadata())).unwrap();
    assert_eq!((policy.obs_dim(), policy.action_dim(), policy.layer_sizes()), (2, 1, vec![3, 1]));
    // Points on both sides of every ReLU, in the clip of the normalization (30) and of the mean.
    for obs in [[0.0, 0.0], [1.0, -1.0], [3.0, 0.5], [-4.0, 2.0], [30.0, -30.0], [0.2f32 as f64, 7.5]] {
        let got = policy.act(&obs).unwrap()[0];
        let expected = tiny_expected(obs);
        assert!((got - expected).abs() < 1e-6, "{obs:?}: {got} vs {expected}");
        assert!((f64::from(LOW)..=f64::from(HIGH)).contains(&got));
    }
    // float32 observations give what their float64 values give.
    let single = [0.3f32, -0.7f32];
    let from_f32 = policy.act(&single).unwrap()[0];
    assert_eq!(from_f32, policy.act(&single.map(f64::from)).unwrap()[0]);
}

#[test]
fn an_unsquashed_policy_is_clipped_to_its_bounds() {
    let dir = temp_dir("clip");
    let mut meta = tiny_metadata();
    meta["squash"] = json!("none");
    meta["bounds"] = json!("clip");
    meta["pre_squash_clip"] = Value::Null;
    let mut policy = Policy::load(write(&dir, "clip.safetensors", &tiny_tensors(), meta)).unwrap();
    // Far out: the unclipped output is beyond the bounds on each side.
    assert_eq!(policy.act(&[30.0, -30.0]).unwrap()[0], f64::from(HIGH));
    let inside = policy.act(&[1.0, -1.0]).unwrap()[0];
    assert!((inside - (0.1 + 0.05)).abs() < 1e-6, "{inside}");
}

#[test]
fn observations_of_the_wrong_length_or_not_finite_are_errors_by_name() {
    let dir = temp_dir("obs");
    let mut policy = Policy::load(write(&dir, "tiny.safetensors", &tiny_tensors(), tiny_metadata())).unwrap();
    assert_eq!(policy.act(&[1.0]), Err(PolicyError::ObservationLength { expected: 2, found: 1 }));
    assert!(matches!(policy.act(&[1.0, 2.0, 3.0]), Err(PolicyError::ObservationLength { found: 3, .. })));
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        match policy.act(&[0.0, bad]) {
            Err(PolicyError::NonFiniteObservation { index: 1, name, .. }) => assert_eq!(name, "o1"),
            other => panic!("{bad}: {other:?}"),
        }
    }
}

#[test]
fn an_overflow_in_the_network_is_an_error_never_a_nan_action() {
    let dir = temp_dir("overflow");
    let tensors = vec![
        f32s("layers.0.weight", &[2, 1], &[1e30, 1e30]),
        f32s("layers.0.bias", &[2], &[0.0, 0.0]),
        f32s("layers.1.weight", &[1, 2], &[1e30, -1e30]),
        f32s("layers.1.bias", &[1], &[0.0]),
        f32s("action.low", &[1], &[-1.0]),
        f32s("action.high", &[1], &[1.0]),
    ];
    let mut meta = metadata(1, json!([{"activation": "relu"}, {"activation": "identity"}]));
    meta["normalization"] = Value::Null;
    let mut policy = Policy::load(write(&dir, "overflow.safetensors", &tensors, meta)).unwrap();
    // A finite observation beyond float32 (torch's input type) overflows it: inf - inf in the last layer.
    assert!(matches!(policy.act(&[1e300]), Err(PolicyError::NonFiniteAction { index: 0, .. })));
    assert!(policy.act(&[1.0]).unwrap()[0].is_finite());
}

/// Loads `tensors` and `meta` written as a policy file.
fn load(test: &str, tensors: &[Tensor], meta: Value) -> Result<Policy, PolicyError> {
    Policy::load(write(&temp_dir(test), "policy.safetensors", tensors, meta))
}

#[test]
fn wrong_shapes_dtypes_missing_tensors_and_bad_values_are_refused_by_tensor() {
    let replaced = |name: &str, tensor: Tensor| {
        let mut tensors = tiny_tensors();
        let slot = tensors.iter_mut().find(|t| t.0 == name).unwrap();
        *slot = tensor;
        tensors
    };
    let shape = |result: Result<Policy, PolicyError>, tensor: &str| match result {
        Err(PolicyError::TensorShape { tensor: got, .. }) => assert_eq!(got, tensor),
        other => panic!("{tensor}: {other:?}"),
    };
    shape(
        load("shape0", &replaced("layers.0.weight", f32s("layers.0.weight", &[2, 3], &W0)), tiny_metadata()),
        "layers.0.weight",
    );
    shape(
        load("shape1", &replaced("layers.1.bias", f32s("layers.1.bias", &[2], &[0.0, 0.0])), tiny_metadata()),
        "layers.1.bias",
    );
    shape(
        load("shape2", &replaced("action.high", f32s("action.high", &[1, 1], &[1.0])), tiny_metadata()),
        "action.high",
    );
    shape(
        load("shape3", &replaced("observation.var", f64s("observation.var", &[3], &[1.0; 3])), tiny_metadata()),
        "observation.var",
    );
    let as_f64: Vec<f64> = W0.iter().map(|&w| f64::from(w)).collect();
    shape(
        load("dtype", &replaced("layers.0.weight", f64s("layers.0.weight", &[3, 2], &as_f64)), tiny_metadata()),
        "layers.0.weight",
    );
    // A layer whose inputs are not the previous layer's outputs.
    shape(
        load("chain", &replaced("layers.1.weight", f32s("layers.1.weight", &[1, 4], &[1.0; 4])), tiny_metadata()),
        "layers.1.weight",
    );
    // A third layer in the metadata that the tensors do not have.
    let three = metadata(2, json!([{"activation": "relu"}, {"activation": "relu"}, {"activation": "identity"}]));
    assert!(matches!(
        load("third", &tiny_tensors(), three),
        Err(PolicyError::MissingTensor { tensor, .. }) if tensor == "layers.2.weight"
    ));
    let mut without_bias = tiny_tensors();
    without_bias.retain(|t| t.0 != "layers.1.bias");
    assert!(matches!(
        load("missing", &without_bias, tiny_metadata()),
        Err(PolicyError::MissingTensor { tensor, .. }) if tensor == "layers.1.bias"
    ));

    let value = |result: Result<Policy, PolicyError>, tensor: &str, index: usize| match result {
        Err(PolicyError::TensorValue { tensor: got, index: at, .. }) => assert_eq!((got.as_str(), at), (tensor, index)),
        other => panic!("{tensor}: {other:?}"),
    };
    let mut nan_weight = W0;
    nan_weight[4] = f32::NAN;
    value(
        load("nan", &replaced("layers.0.weight", f32s("layers.0.weight", &[3, 2], &nan_weight)), tiny_metadata()),
        "layers.0.weight",
        4,
    );
    value(
        load("inf", &replaced("layers.1.bias", f32s("layers.1.bias", &[1], &[f32::INFINITY])), tiny_metadata()),
        "layers.1.bias",
        0,
    );
    value(
        load("var", &replaced("observation.var", f64s("observation.var", &[2], &[1.0, -1.0])), tiny_metadata()),
        "observation.var",
        1,
    );
    value(
        load("bounds", &replaced("action.high", f32s("action.high", &[1], &[-3.0])), tiny_metadata()),
        "action.high",
        0,
    );
}

#[test]
fn bad_metadata_is_refused_with_what_is_wrong() {
    let refused = |test: &str, meta: Value, needle: &str| match load(test, &tiny_tensors(), meta) {
        Err(PolicyError::Metadata { message, .. }) => assert!(message.contains(needle), "{test}: {message}"),
        other => panic!("{test}: {other:?}"),
    };
    let with = |key: &str, value: Value| {
        let mut meta = tiny_metadata();
        meta[key] = value;
        meta
    };
    refused("version", with("format_version", json!(2)), "format_version 2");
    refused("activation", with("layers", json!([{"activation": "swish"}, {"activation": "identity"}])), "swish");
    refused("clip", with("pre_squash_clip", json!(-1.0)), "pre_squash_clip");
    refused("unknown", with("surprise", json!(1)), "surprise");
    refused("task", with("task_config", json!({"decimaton": 3})), "decimaton");
    let mut epsilon = tiny_metadata();
    epsilon["normalization"]["epsilon"] = json!(0.0);
    refused("epsilon", epsilon, "epsilon");
    // A plain safetensors file without the policy entry.
    let path = temp_dir("plain").join("plain.safetensors");
    std::fs::write(&path, container(&tiny_tensors(), None)).unwrap();
    assert!(
        matches!(Policy::load(&path), Err(PolicyError::Metadata { message, .. }) if message.contains(METADATA_KEY))
    );
}

#[test]
fn missing_truncated_and_altered_files_are_refused() {
    let missing = Policy::load("no/such/policy.safetensors");
    assert!(matches!(&missing, Err(PolicyError::Io { path, .. }) if path.contains("no/such")), "{missing:?}");
    let dir = temp_dir("files");
    let good = std::fs::read(shipped("residual")).unwrap();
    let container_error = |name: &str, bytes: &[u8]| {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        match Policy::load(&path) {
            Err(PolicyError::Container { path: shown, message }) => {
                assert!(shown.ends_with(name));
                message
            }
            other => panic!("{name}: {other:?}"),
        }
    };
    for cut in [0, 7, 100, good.len() / 2, good.len() - 1] {
        container_error(&format!("cut{cut}"), &good[..cut]);
    }
    // One weight's bits flipped: the checksum no longer matches.
    let mut altered = good.clone();
    let last = altered.len() - 3;
    altered[last] ^= 0x40;
    assert!(container_error("altered", &altered).contains("altered"));
    // The header's length field pointing elsewhere.
    let mut header = good.clone();
    header[0] ^= 0x01;
    container_error("header", &header);
}

#[test]
fn the_shipped_policies_load_with_the_tasks_observation() {
    for name in ["residual", "residual-scale5", "residual-seating1", "gains"] {
        let policy = Policy::load(shipped(name)).unwrap();
        assert_eq!(policy.name(), name);
        assert_eq!(policy.obs_dim(), policy.observation_names().len());
        assert_eq!(&policy.observation_names()[..OBSERVATION_NAMES.len()], &OBSERVATION_NAMES[..]);
        assert_eq!(policy.layer_sizes()[..2], [128, 128]);
        let config = policy.task_config().clone();
        let learned = Learned::new(policy, config).unwrap();
        assert!(learned.task().observation().iter().all(|v| v.abs() <= OBS_BOUND));
    }
}

#[test]
fn a_policy_that_does_not_fit_the_task_is_refused() {
    let tiny = Policy::load(write(&temp_dir("fit"), "tiny.safetensors", &tiny_tensors(), tiny_metadata())).unwrap();
    assert!(
        matches!(Learned::new(tiny, TaskConfig::default()), Err(PolicyError::TaskMismatch { message: m, .. }) if m.contains("observes"))
    );
    let gains = Policy::load(shipped("gains")).unwrap();
    let residual_task = TaskConfig::default();
    assert!(matches!(Learned::new(gains, residual_task), Err(PolicyError::TaskMismatch { .. })));
}

#[test]
fn a_zero_policy_reproduces_the_baseline_and_the_shipped_one_acts_every_step() {
    let zero = vec![
        f32s("layers.0.weight", &[1, 16], &[0.0; 16]),
        f32s("layers.0.bias", &[1], &[0.0]),
        f32s("action.low", &[1], &[-1.0]),
        f32s("action.high", &[1], &[1.0]),
    ];
    let mut meta = metadata(16, json!([{"activation": "identity"}]));
    meta["observation_names"] = json!(OBSERVATION_NAMES);
    meta["normalization"] = Value::Null;
    let config = TaskConfig { cycles: Some(2), ..TaskConfig::default() };
    let zero = Policy::load(write(&temp_dir("zero"), "zero.safetensors", &zero, meta)).unwrap();
    let episode = Learned::new(zero, config.clone()).unwrap().run_episode(3, None).unwrap();
    let mut task = fvvha_plant::Task::new(config.clone()).unwrap();
    task.reset(Some(3)).unwrap();
    let mut cycles = Vec::new();
    loop {
        let outcome = task.step(&[0.0]).unwrap();
        cycles.extend(outcome.completed_cycle);
        if outcome.truncated || outcome.terminated.is_some() {
            break;
        }
    }
    assert_eq!(episode.cycles, cycles);
    assert_eq!((episode.steps, &episode.termination), (1000, &None), "{:?}", episode.cycles.len());

    // The shipped residual policy's actions are those it gives the task's observations.
    let policy = Policy::load(shipped("residual")).unwrap();
    let config = TaskConfig { cycles: Some(1), ..policy.task_config().clone() };
    let mut learned = Learned::new(policy.clone(), config.clone()).unwrap();
    let mut replay = fvvha_plant::Task::new(config).unwrap();
    let mut by_hand = policy;
    learned.reset(Some(5)).unwrap();
    replay.reset(Some(5)).unwrap();
    let mut nonzero = 0;
    for _ in 0..200 {
        let action = by_hand.act(replay.observation()).unwrap().to_vec();
        nonzero += usize::from(action[0] != 0.0);
        assert_eq!(learned.step(None).unwrap(), replay.step(&action).unwrap());
        assert_eq!(learned.task().observation(), replay.observation());
    }
    assert!(nonzero > 100, "the policy acts: {nonzero} nonzero actions");
}
