"""The task options are defined once, in the Rust core: the package restates
no default or enumeration of them, a default of the core is what
``gymnasium.make`` gets, and every bad option raises an error naming its
path, its value and what is allowed."""

from __future__ import annotations

import ast
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import fvvha_gym
from fvvha_gym import _config, _core

PACKAGE = Path(fvvha_gym.__file__).parent
#: Every keyword argument of the environments, with the core's default.
DEFAULTS = _core.default_task_args()


def restated_defaults(source: str) -> list[str]:
    """Function parameters named as a task option and given a default value
    in `source` (None is no value: it means "not given")."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            arguments = node.args
            positional = arguments.posonlyargs + arguments.args
            pairs = list(zip(positional[len(positional) - len(arguments.defaults) :], arguments.defaults))
            pairs += [(a, d) for a, d in zip(arguments.kwonlyargs, arguments.kw_defaults) if d is not None]
            for argument, default in pairs:
                if argument.arg in DEFAULTS and not (isinstance(default, ast.Constant) and default.value is None):
                    found.append(f"{node.name}({argument.arg}={ast.unparse(default)})")
    return found


def test_the_check_finds_a_restated_default() -> None:
    assert restated_defaults("def make(decimation=10, lift_mm=None, *, substeps=8): pass") == [
        "make(decimation=10)",
        "make(substeps=8)",
    ]


def test_the_package_restates_no_default_of_a_task_option() -> None:
    # The shipped valve of the helpers (valve_params, gains) is an argument
    # of theirs, not of the task; it names the core's own default.
    # simulate's cycles is its own run length (the environment's cycles: None, the scenario's).
    allowed = {"valve_params(valve='default')", "gains(valve='default')", "resolve_params(valve='default')", "resolve_gains(valve='default')", "gains(gains='matched')", "simulate(cycles=2)"}
    found = [f for path in sorted(PACKAGE.glob("*.py")) for f in restated_defaults(path.read_text())]
    assert set(found) <= allowed, sorted(set(found) - allowed)
    assert DEFAULTS["valve"] == "default" and DEFAULTS["gains"] == "matched"


def test_a_core_default_is_what_gymnasium_make_gets() -> None:
    """An option the id leaves alone has the core's default, through
    ``gymnasium.make`` and the vector env alike."""
    registered = fvvha_gym.VARIANTS[fvvha_gym.DEFAULT_ENV_ID]
    config = gym.make(fvvha_gym.DEFAULT_ENV_ID).unwrapped._config
    assert config == _core.task_config(registered)
    untouched = [name for name in DEFAULTS if name not in registered]
    assert {"decimation", "gain_range", "landing_speed_limit", "late_closing_limit_deg", "max_lift_error_mm"} <= set(untouched)
    resolved = {"reward_weights": "reward", "integrator": "method"}
    for name in untouched:
        # params and scenario resolve to their full forms (every parameter, the steady cycle).
        if (name in config or name in resolved) and name not in ("params", "scenario"):
            assert config[resolved.get(name, name)] == DEFAULTS[name], name
    vector = gym.make_vec(fvvha_gym.DEFAULT_ENV_ID, num_envs=2)
    assert vector.unwrapped._batch.longest_episode_steps == [fvvha_gym.episode_steps(**registered)] * 2


@pytest.mark.parametrize(
    "kwargs, field, allowed",
    [
        ({"decimation": "ten"}, "decimation", "expected u64"),
        ({"decimation": 2.5}, "decimation", "expected u64"),
        ({"decimation": True}, "decimation", "expected u64"),
        ({"seat_logic": "yes"}, "seat_logic", "expected a boolean"),
        ({"reward_weights": {"trackin": 1.0}}, "reward_weights.trackin", "expected one of `tracking`"),
        ({"scenario": [{"rpm": 1200.0, "lift_mm": 12.0}, {"rpm": 1200.0}]}, "scenario[1]", "missing field `lift_mm`"),
        ({"randomize": {"m": [0.9]}}, "randomize.m", "array of length 2"),
        ({"sensor_noise": {"lift": "loud"}}, "sensor_noise", "noise std"),
        ({"params": {"m": "heavy"}}, "params.m", "expected f64"),
        ({"integrator": "rk45"}, "integrator", "`rk4`"),
        ({"ilc_law": "gradient"}, "ilc_law", "`norm-optimal`"),
        ({"ilc_law": {"kind": "norm-optimal", "knot": 50}}, "ilc_law.knot", "expected one of `kind`"),
        ({"colour": "red"}, "colour", "expected one of `action_mode`"),
    ],
)
def test_a_bad_option_names_its_path_value_and_what_is_allowed(kwargs: dict[str, Any], field: str, allowed: str) -> None:
    # (gymnasium.make re-raises an environment's error as a new one without its attributes.)
    with pytest.raises(fvvha_gym.InvalidInputError) as raised:
        fvvha_gym.ValveLiftEnv(**{**fvvha_gym.VARIANTS[fvvha_gym.DEFAULT_ENV_ID], **kwargs})
    error = raised.value
    assert error.field == field and error.fields == (field,)
    assert allowed in error.allowed and field in str(error)
    value: Any = kwargs
    for key in field.replace("[", ".").replace("]", "").split("."):
        value = value[int(key) if key.isdigit() else key]
    assert error.value == value


def test_numpy_scalars_and_arrays_are_read_as_their_python_values() -> None:
    plain = _core.task_config({"decimation": 5, "lift_mm": 8.0, "seat_logic": True, "randomize": {"m": [0.9, 1.1]}})
    numpy = _core.task_config(
        {"decimation": np.int64(5), "lift_mm": np.float32(8.0), "seat_logic": np.bool_(True), "randomize": {"m": np.array([0.9, 1.1])}}
    )
    assert numpy == plain


def test_the_configuration_crosses_back_as_the_core_reads_it() -> None:
    config = _core.task_config({"sensor_noise": "default", "estimator": "model", "seat_logic": True})
    assert _core.TaskBatch([config], _core.Autoreset.Disabled, 1).num_envs == 1
    with pytest.raises(fvvha_gym.InvalidInputError) as raised:
        _core.TaskBatch([{**config, "substeps": -1}], _core.Autoreset.Disabled, 1)
    assert raised.value.field == "substeps"
    assert math.isclose(config["params"]["m"], fvvha_gym.valve_params()["m"])


def test_nesting_without_bound_is_refused() -> None:
    deep: Any = 1.0
    for _ in range(100):
        deep = [deep]
    with pytest.raises(fvvha_gym.InvalidInputError, match="nested deeper"):
        _core.task_config({"randomize": {"m": deep}})


def test_the_old_reward_term_names_warn_and_mean_the_new_ones() -> None:
    with pytest.warns(DeprecationWarning) as warned:
        old = _config.build_config(reward_weights={"seating": 2.0, "failure": 5.0})
    assert ["renamed 'landing'" in str(w.message) for w in warned] == [True, False]
    assert "renamed 'failure_penalty'" in str(warned[1].message)
    assert old == _config.build_config(reward_weights={"landing": 2.0, "failure_penalty": 5.0})
    with pytest.raises(fvvha_gym.InvalidInputError, match="old name"):
        _config.build_config(reward_weights={"seating": 2.0, "landing": 2.0})
