"""Every value the core returns has the type its stub (``_core.pyi``) says,
checked at run time, element by element (stubtest checks signatures only)."""

from __future__ import annotations

import copy
import types
import typing
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import fvvha_gym
from fvvha_gym import _config, _core

STUB = Path(fvvha_gym.__file__).with_name("_core.pyi")
RESULTS = Path(__file__).parents[1] / "agents" / "results"


def stub_module() -> types.ModuleType:
    module = types.ModuleType("_core_stub")
    # typing.type_check_only exists for type checkers only; at run time it marks nothing.
    source = STUB.read_text().replace(", type_check_only", "")
    module.__dict__["type_check_only"] = lambda cls: cls
    exec(compile(source, str(STUB), "exec"), module.__dict__)  # noqa: S102 - our own stub
    return module


STUBS = stub_module()


def returns(function: Any) -> Any:
    return typing.get_type_hints(function, STUBS.__dict__)["return"]


def conforms(value: Any, annotation: Any, where: str = "value") -> None:
    """Asserts that `value` has the type `annotation`, recursively."""
    if annotation is Any:
        return
    if annotation is None or annotation is type(None):
        assert value is None, f"{where}: {value!r} is not None"
        return
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        failures = []
        for option in args:
            try:
                return conforms(value, option, where)
            except AssertionError as failure:
                failures.append(str(failure))
        raise AssertionError(f"{where}: {value!r} is none of {annotation}: {failures}")
    if typing.is_typeddict(annotation):
        hints = typing.get_type_hints(annotation, STUBS.__dict__)
        assert isinstance(value, dict) and set(value) == set(hints), f"{where}: keys {sorted(value)} against {sorted(hints)}"
        for key, hint in hints.items():
            conforms(value[key], hint, f"{where}[{key!r}]")
        return
    if origin is np.ndarray:
        (dtype,) = typing.get_args(args[1])
        assert isinstance(value, np.ndarray) and value.dtype == np.dtype(dtype), f"{where}: {value!r} is not an array of {dtype}"
        return
    if origin is list:
        assert type(value) is list, f"{where}: {type(value).__name__}, not list"
        for i, item in enumerate(value):
            conforms(item, args[0], f"{where}[{i}]")
        return
    if origin is tuple:
        assert type(value) is tuple, f"{where}: {type(value).__name__}, not tuple"
        items = args[:1] * len(value) if len(args) == 2 and args[1] is Ellipsis else args
        assert len(items) == len(value), f"{where}: {len(value)} items, not {len(items)}"
        for i, (item, hint) in enumerate(zip(value, items)):
            conforms(item, hint, f"{where}[{i}]")
        return
    if origin is dict:
        assert type(value) is dict, f"{where}: {type(value).__name__}, not dict"
        for key, item in value.items():
            conforms(key, args[0], f"{where} key")
            conforms(item, args[1], f"{where}[{key!r}]")
        return
    if isinstance(annotation, type) and annotation.__module__ == "_core_stub":
        assert type(value).__name__ == annotation.__name__, f"{where}: {type(value).__name__}, not {annotation.__name__}"
        return
    if annotation is float:
        assert type(value) is float, f"{where}: {value!r} is not a float"
        return
    assert type(value) is annotation, f"{where}: {value!r} is a {type(value).__name__}, not {annotation.__name__}"


def batch(autoreset: Any = _core.Autoreset.Disabled, n: int = 1, **kwargs: Any) -> Any:
    config = _config.build_config(**{"cycles": 1, "decimation": 100, **kwargs})
    return _core.TaskBatch([config] * n, autoreset, 1)


def test_every_module_function_returns_its_stub_type(tmp_path: Path) -> None:
    params = tmp_path / "plant.toml"
    params.write_text("m = 0.2\n")
    gains = Path(__file__).parents[1] / "crates/plant/gains/default-valve.toml"
    config = _config.build_config(cycles=1)
    policy = _core.NativePolicy(RESULTS / "residual" / "policy.safetensors")
    calls = {
        "default_params": (),
        "parameter_info": (),
        "task_config": ({"sensor_noise": "default", "params": str(params)},),
        "default_task_args": (),
        "resolve_params": ({"params": str(params), "valve": "slow"},),
        "resolve_gains": ({"gains": str(gains)},),
        "plant_rhs": ([0.0, 0.0, 1e6, 1e6, 1e6, 0.0], 1.0),
        "simulate": (config,),
    }
    for name, arguments in calls.items():
        conforms(getattr(_core, name)(*arguments), returns(getattr(STUBS, name)), name)
    conforms(_core.simulate(config, policy=policy), returns(STUBS.simulate), "simulate(policy=)")


def test_every_native_policy_member_returns_its_stub_type() -> None:
    policy = _core.NativePolicy(RESULTS / "residual" / "policy.safetensors")
    for name in ("name", "algorithm", "env_id", "env_kwargs", "task_config", "observation_names", "obs_dim", "action_dim", "layer_sizes"):
        conforms(getattr(policy, name), returns(getattr(STUBS.NativePolicy, name).fget), f"NativePolicy.{name}")
    for dtype in (np.float32, np.float64):
        conforms(policy.predict(np.zeros((3, policy.obs_dim), dtype=dtype)), returns(STUBS.NativePolicy.predict), "predict")


@pytest.mark.parametrize("autoreset", ["Disabled", "NextStep", "SameStep"])
def test_every_task_batch_member_returns_its_stub_type(autoreset: str) -> None:
    stub = STUBS.TaskBatch
    b = batch(getattr(_core.Autoreset, autoreset), n=2, scenario="random")
    for name in ("num_envs", "num_threads", "obs_dim", "action_dim", "observation_names", "cycles", "longest_episode_steps", "ended", "outputs"):
        conforms(getattr(b, name), returns(getattr(stub, name).fget), f"TaskBatch.{name}")
    conforms(b.true_params(), returns(stub.true_params), "true_params")
    conforms(b.reset([0, 1]), returns(stub.reset), "reset")
    summary_stub = STUBS.StepSummary
    for step in range(200):  # through cycle ends, episode ends and resets
        summary = b.step_into(np.full((2, 1), 0.1, dtype=np.float32))
        conforms(summary, returns(stub.step_into), f"step_into {step}")
        for name in ("any_cycle", "any_final", "all_stepped", "terminations", "failures"):
            conforms(getattr(summary, name), returns(getattr(summary_stub, name).fget), f"step_into {step}: {name}")
    conforms(b.__reduce__(), returns(stub.__reduce__), "__reduce__")
    conforms(copy.deepcopy(b), returns(stub.__deepcopy__), "__deepcopy__")
    restore, state = b.__reduce__()
    conforms(restore(*state), returns(STUBS._restore_batch), "_restore_batch")


def test_the_single_step_returns_its_stub_type_through_cycles_and_failures() -> None:
    for kwargs in ({}, {"params": {"v_c": 1e-9}, "baseline": "none", "max_lift_error_mm": 1e6, "residual_scale": 10.0}):
        b = batch(**kwargs)
        b.reset([0])
        for step in range(60):
            conforms(b.step_one([1.0]), returns(STUBS.TaskBatch.step_one), f"step_one {step} {kwargs}")


def test_the_checker_refuses_what_the_stub_does_not_say() -> None:
    for value, annotation in [
        ((1.0, 2.0), list[float]),
        ([1.0, 2], list[float]),
        (np.zeros(2, dtype=np.float64), STUBS.npt.NDArray[np.float32]),
        ({"obs": np.zeros(1, dtype=np.float32)}, STUBS.BatchOutputs),
        ((True, 1), tuple[bool, bool]),
        (None, str),
    ]:
        with pytest.raises(AssertionError):
            conforms(value, annotation)
