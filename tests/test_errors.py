"""Structured errors: every exception of the core carries ``field``,
``fields``, ``value``, ``allowed`` and ``path`` (None where they do not apply)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import pytest

import fvvha_gym
from fvvha_gym import _core

EXCEPTIONS = ("InvalidParameterError", "InvalidInputError", "ParameterFileError", "GainFileError",
              "NumericalFailureError", "PolicyFileError", "SnapshotError", "InternalError")


@pytest.mark.parametrize("name", EXCEPTIONS)
def test_every_exception_answers_every_attribute(name: str) -> None:
    error = getattr(_core, name)("message")
    assert str(error) == "message"
    assert (error.field, error.fields, error.value, error.allowed, error.path) == (None,) * 5


@pytest.mark.parametrize(
    ("kwargs", "kind", "field", "value"),
    [
        ({"params": {"m": -1.0}}, _core.InvalidParameterError, "m", -1.0),
        ({"params": {"mass": 1.0}}, _core.InvalidParameterError, "mass", None),
        ({"decimation": 0}, _core.InvalidInputError, "decimation", 0),
        ({"residual_scale": 5e3}, _core.InvalidInputError, "residual_scale", 5e3),
        ({"reward_weights": {"failure_penalty": -1.0}}, _core.InvalidInputError, "reward_weights.failure_penalty", -1.0),
        ({"randomize": {"m": (1.2, 0.8)}}, _core.InvalidInputError, "randomize.m", (1.2, 0.8)),
        ({"randomize": {"nonsense": (0.9, 1.1)}}, _core.InvalidParameterError, "nonsense", None),
        ({"action_mode": "gains", "baseline": "pid"}, _core.InvalidInputError, "action_mode", None),
    ],
)
def test_a_refused_argument_names_its_field_value_and_what_is_allowed(kwargs, kind, field, value) -> None:
    with pytest.raises(kind) as error:
        fvvha_gym.ValveLiftEnv(**kwargs)
    assert error.value.field == field
    assert error.value.value == value
    if value is not None:
        assert error.value.allowed, "what is allowed is named"


def test_an_inconsistent_parameter_set_names_every_field_of_its_constraint() -> None:
    with pytest.raises(_core.InvalidParameterError) as error:
        fvvha_gym.ValveLiftEnv(params={"p_l": 3e7})
    assert error.value.fields == ("p_l", "p_h")
    assert "P_l" in error.value.allowed
    with pytest.raises(_core.InvalidInputError) as incompatible:
        gym.make("fvvha_gym/ValveLift-v2", action_mode="gains", baseline="pid")
    assert incompatible.value.fields == ("action_mode", "baseline")


def test_a_file_error_names_its_path(tmp_path: Path) -> None:
    broken = tmp_path / "broken.toml"
    broken.write_text("m = [\n")
    with pytest.raises(_core.ParameterFileError) as params:
        fvvha_gym.ValveLiftEnv(params=str(broken))
    assert params.value.path == str(broken)
    with pytest.raises(_core.GainFileError) as gains:
        fvvha_gym.ValveLiftEnv(gains=str(broken))
    assert gains.value.path == str(broken)
    with pytest.raises(_core.PolicyFileError) as policy:
        fvvha_gym.NativePolicy(str(broken))
    assert policy.value.path == str(broken)
