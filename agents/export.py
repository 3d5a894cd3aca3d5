"""Exports a saved agent's deterministic policy to one self-contained file
that runs without Python: ``fvvha_plant::policy::Policy`` in Rust,
``fvvha_gym.NativePolicy`` in Python, and (``--onnx``) any ONNX runtime.

    python -m agents.export agents/results/residual --out agents/results/residual/policy.safetensors \\
        --onnx agents/results/residual/policy.onnx

The file is a ``safetensors`` container: the dense layers' weights and biases
(float32), VecNormalize's observation mean and variance (float64) and the
action bounds (float32) as tensors; activations, normalization epsilon and
clip, the squashing, the environment id and keyword arguments, the resolved
task configuration and the observation names as JSON metadata. The exported
function is SB3's ``model.predict(vec_normalize.normalize_obs(obs),
deterministic=True)``: SAC's and TD3's deterministic actor, PPO's mean action.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.distributions import DiagGaussianDistribution, StateDependentNoiseDistribution
from stable_baselines3.common.torch_layers import FlattenExtractor

import fvvha_gym
from fvvha_gym import _config
from fvvha_gym.agents import Agent, load
from fvvha_gym.policy import training_kwargs

from .validation import shipped_model
from .errors import AgentError, run_command

#: Keep equal to ``fvvha_plant::policy::{FORMAT_VERSION, METADATA_KEY}``.
FORMAT_VERSION = 1
METADATA_KEY = "fvvha_policy"
#: The algorithms whose policies export, and what is exported of each.
EXPORTED = {"sac": "deterministic actor", "td3": "deterministic actor", "ppo": "mean action"}
#: ONNX operator set of the exported graph.
ONNX_OPSET = 17


@dataclass
class Dense:
    weight: np.ndarray  # float32, outputs x inputs
    bias: np.ndarray  # float32, outputs
    activation: str | dict[str, float]  # "identity", "relu", "tanh", "elu" or {"leaky_relu": slope}


@dataclass
class ExportedPolicy:
    """The policy as the function the file describes."""

    layers: list[Dense]
    #: VecNormalize's statistics (float64), or None without observation normalization.
    mean: np.ndarray | None
    var: np.ndarray | None
    epsilon: float
    clip: float
    pre_squash_clip: float | None
    squash: str  # "tanh" or "none"
    bounds: str  # "unscale" or "clip"
    low: np.ndarray  # float32
    high: np.ndarray  # float32


def _activation(module: torch.nn.Module, where: str) -> str | dict[str, float]:
    if isinstance(module, torch.nn.ReLU):
        return "relu"
    if isinstance(module, torch.nn.Tanh):
        return "tanh"
    if isinstance(module, torch.nn.ELU):
        if module.alpha != 1.0:
            raise AgentError(f"{where}: unsupported ELU alpha {module.alpha} (only 1.0 exports)")
        return "elu"
    if isinstance(module, torch.nn.LeakyReLU):
        return {"leaky_relu": float(module.negative_slope)}
    raise AgentError(f"{where}: unsupported module {type(module).__name__}; exported networks have Linear layers with ReLU, Tanh, ELU or LeakyReLU")


def _dense_layers(modules: Sequence[torch.nn.Module], where: str) -> list[Dense]:
    """Linear layers, each with the activation that follows it (identity if none)."""
    layers: list[Dense] = []
    for module in modules:
        if isinstance(module, torch.nn.Identity):
            continue
        if isinstance(module, torch.nn.Linear):
            weight = module.weight.detach().cpu().numpy().astype(np.float32)
            bias = (module.bias.detach().cpu().numpy() if module.bias is not None else np.zeros(weight.shape[0])).astype(np.float32)
            layers.append(Dense(weight, bias, "identity"))
        elif layers and layers[-1].activation == "identity":
            layers[-1].activation = _activation(module, where)
        else:
            raise AgentError(f"{where}: unsupported module {type(module).__name__} here; expected a Linear layer")
    if not layers:
        raise AgentError(f"{where}: no Linear layers")
    return layers


def _modules(module: torch.nn.Module) -> list[torch.nn.Module]:
    return list(module) if isinstance(module, torch.nn.Sequential) else [module]


def _check_vector_features(extractor: torch.nn.Module, algo: str) -> None:
    if not isinstance(extractor, FlattenExtractor):
        raise AgentError(f"{algo}: unsupported features extractor {type(extractor).__name__} (image or custom inputs); only vector observations (FlattenExtractor) export")


def network_of(agent: Agent) -> ExportedPolicy:
    """The exported function of `agent`, or an AgentError naming what is unsupported."""
    algo, model = agent.algo, agent.model
    if algo not in EXPORTED:
        raise AgentError(f"unsupported algorithm {algo!r}; exported are {', '.join(EXPORTED)}")
    obs_space, action_space = model.observation_space, model.action_space
    if not isinstance(obs_space, gym.spaces.Box) or len(obs_space.shape) != 1:
        raise AgentError(f"unsupported observation space {obs_space}: only a one-dimensional Box exports")
    if not isinstance(action_space, gym.spaces.Box) or len(action_space.shape) != 1:
        raise AgentError(f"unsupported action space {action_space}: only a one-dimensional Box exports")
    # SB3's policies type their submodules loosely; the checks below are the real ones.
    policy: Any = model.policy
    pre_squash_clip = None
    if algo == "sac":
        actor = policy.actor
        _check_vector_features(actor.features_extractor, algo)
        head = _modules(actor.mu)
        if isinstance(head[-1], torch.nn.Hardtanh):
            clip: Any = head.pop()
            if clip.min_val != -clip.max_val:
                raise AgentError(f"sac: unsupported asymmetric Hardtanh [{clip.min_val}, {clip.max_val}] on the mean")
            pre_squash_clip = float(clip.max_val)
        layers = _dense_layers(_modules(actor.latent_pi) + head, "sac actor")
        squash = "tanh"
    elif algo == "td3":
        actor = policy.actor
        _check_vector_features(actor.features_extractor, algo)
        modules = _modules(actor.mu)
        if not isinstance(modules[-1], torch.nn.Tanh):
            raise AgentError(f"td3: the actor ends with {type(modules[-1]).__name__}, expected Tanh")
        layers = _dense_layers(modules[:-1], "td3 actor")
        squash = "tanh"
    else:
        _check_vector_features(policy.pi_features_extractor, algo)
        if not isinstance(policy.action_dist, (DiagGaussianDistribution, StateDependentNoiseDistribution)):
            raise AgentError(f"ppo: unsupported action distribution {type(policy.action_dist).__name__}")
        layers = _dense_layers(_modules(policy.mlp_extractor.policy_net) + _modules(policy.action_net), "ppo policy")
        squash = "tanh" if policy.squash_output else "none"
    if layers[-1].activation != "identity":
        raise AgentError(f"{algo}: unsupported activation after the output layer")
    if layers[0].weight.shape[1] != obs_space.shape[0] or layers[-1].weight.shape[0] != action_space.shape[0]:
        raise AgentError(f"{algo}: the network maps {layers[0].weight.shape[1]} to {layers[-1].weight.shape[0]} entries, the spaces are {obs_space.shape} and {action_space.shape}")
    norm: Any = agent.normalization if agent.normalization is not None and agent.normalization.norm_obs else None
    return ExportedPolicy(
        layers=layers,
        mean=None if norm is None else np.asarray(norm.obs_rms.mean, dtype=np.float64),
        var=None if norm is None else np.asarray(norm.obs_rms.var, dtype=np.float64),
        epsilon=0.0 if norm is None else float(norm.epsilon),
        clip=0.0 if norm is None else float(norm.clip_obs),
        pre_squash_clip=pre_squash_clip,
        squash=squash,
        bounds="unscale" if policy.squash_output else "clip",
        low=action_space.low.astype(np.float32),
        high=action_space.high.astype(np.float32),
    )


def tensors_of(network: ExportedPolicy) -> dict[str, np.ndarray]:
    tensors: dict[str, np.ndarray] = {}
    for i, layer in enumerate(network.layers):
        tensors[f"layers.{i}.weight"] = np.ascontiguousarray(layer.weight)
        tensors[f"layers.{i}.bias"] = np.ascontiguousarray(layer.bias)
    if network.mean is not None and network.var is not None:
        tensors["observation.mean"] = network.mean
        tensors["observation.var"] = network.var
    tensors["action.low"] = network.low
    tensors["action.high"] = network.high
    return tensors


def metadata_of(agent: Agent, network: ExportedPolicy, name: str) -> dict[str, Any]:
    kwargs = training_kwargs(agent.env_id, agent.env_kwargs)
    env = fvvha_gym.ValveLiftEnv(**kwargs)
    names = list(env.observation_names)
    env.close()
    return {
        "format_version": FORMAT_VERSION,
        "name": name,
        "algorithm": agent.algo,
        "env_id": agent.env_id,
        "env_kwargs": dict(agent.env_kwargs),
        "task_config": _config.build_config(**kwargs),
        "observation_names": names,
        "layers": [{"activation": layer.activation} for layer in network.layers],
        "normalization": None if network.mean is None else {"epsilon": network.epsilon, "clip": network.clip},
        "pre_squash_clip": network.pre_squash_clip,
        "squash": network.squash,
        "bounds": network.bounds,
    }


def write_policy(agent: Agent, path: Path, name: str) -> ExportedPolicy:
    """Writes the policy file of `agent` to `path` and returns what it holds."""
    from safetensors.numpy import save

    network = network_of(agent)
    metadata = metadata_of(agent, network, name)
    tensors = tensors_of(network)
    # The data section is the same whatever the metadata: hash it from a file without any.
    unsigned = save(tensors)
    header_len = int.from_bytes(unsigned[:8], "little")
    metadata["data_sha256"] = hashlib.sha256(unsigned[8 + header_len :]).hexdigest()
    data = save(tensors, metadata={METADATA_KEY: json.dumps(metadata)})
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return network


def write_onnx(network: ExportedPolicy, path: Path) -> None:
    """The same function as an ONNX graph: float32 observations [batch, n] in,
    float32 actions [batch, m] out, the normalization in float64 as VecNormalize's."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    nodes: list[onnx.NodeProto] = []
    initializers: list[onnx.TensorProto] = []

    def constant(name: str, value: np.ndarray) -> str:
        initializers.append(numpy_helper.from_array(value, name))
        return name

    def node(op: str, inputs: list[str], output: str, **attributes: Any) -> str:
        nodes.append(helper.make_node(op, inputs, [output], **attributes))
        return output

    x = "observation"
    if network.mean is not None and network.var is not None:
        x = node("Cast", [x], "observation_f64", to=TensorProto.DOUBLE)
        x = node("Sub", [x, constant("mean", network.mean)], "centered")
        x = node("Div", [x, constant("std", np.sqrt(network.var + network.epsilon))], "scaled")
        clip = (constant("clip_low", np.array(-network.clip)), constant("clip_high", np.array(network.clip)))
        x = node("Clip", [x, *clip], "normalized_f64")
        x = node("Cast", [x], "normalized", to=TensorProto.FLOAT)
    for i, layer in enumerate(network.layers):
        x = node("Gemm", [x, constant(f"weight_{i}", layer.weight), constant(f"bias_{i}", layer.bias)], f"dense_{i}", transB=1)
        activation = layer.activation
        if activation == "relu":
            x = node("Relu", [x], f"relu_{i}")
        elif activation == "tanh":
            x = node("Tanh", [x], f"tanh_{i}")
        elif activation == "elu":
            x = node("Elu", [x], f"elu_{i}", alpha=1.0)
        elif isinstance(activation, dict):
            x = node("LeakyRelu", [x], f"leaky_relu_{i}", alpha=activation["leaky_relu"])
    if network.pre_squash_clip is not None:
        c = np.float32(network.pre_squash_clip)
        x = node("Clip", [x, constant("mean_low", np.array(-c)), constant("mean_high", np.array(c))], "clipped_mean")
    if network.squash == "tanh":
        x = node("Tanh", [x], "squashed")
    if network.bounds == "unscale":
        half = constant("half", np.array(0.5, dtype=np.float32))
        x = node("Add", [x, constant("one", np.array(1.0, dtype=np.float32))], "shifted")
        x = node("Mul", [half, x], "halved")
        x = node("Mul", [x, constant("span", network.high - network.low)], "spanned")
        node("Add", [constant("low", network.low), x], "action")
    else:
        node("Clip", [x, constant("low", network.low), constant("high", network.high)], "action")
    n, m = network.layers[0].weight.shape[1], network.layers[-1].weight.shape[0]
    graph = helper.make_graph(
        nodes,
        "policy",
        [helper.make_tensor_value_info("observation", TensorProto.FLOAT, ["batch", n])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", m])],
        initializers,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", ONNX_OPSET)], producer_name="agents.export")
    onnx.checker.check_model(model)
    path.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(model, str(path))


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m agents.export", description=__doc__.split("\n\n")[0])
    p.add_argument("run", type=Path, help="training output folder (its model selected on validation, best/, where it has one) or a model .zip")
    p.add_argument("--out", type=Path, required=True, help="policy file to write (.safetensors)")
    p.add_argument("--onnx", type=Path, default=None, help="also write the ONNX graph of the same function here")
    p.add_argument("--name", default=None, help="the policy's name (default: the run folder's)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    agent = load(shipped_model(args.run))
    name = args.name or (args.run.name if args.run.is_dir() else args.run.parent.name)
    network = write_policy(agent, args.out, name)
    if args.onnx is not None:
        write_onnx(network, args.onnx)
    sizes = " -> ".join(str(n) for n in [network.layers[0].weight.shape[1], *(layer.weight.shape[0] for layer in network.layers)])
    print(f"exported {agent.algo} policy {name!r} ({sizes}) to {args.out}" + (f" and {args.onnx}" if args.onnx else ""))
    return 0


if __name__ == "__main__":
    sys.exit(run_command(main))
