"""Property tests (hypothesis) of the Python entry points with arbitrary
parameters: mappings of any keys and values (numbers of every NumPy real
dtype, at, inside and beyond each field's range, non-finite, of wrong types)
and parameter files of any content, through ``gym.make``, ``gym.make_vec``
and ``simulate``.

The property: each ends in an environment whose observations and rewards
stay finite over random actions (or a finite recorded trajectory), or in a
typed error (``TypeError``, ``FileNotFoundError`` or one of the package's
errors, naming the field and its range where one value is out of it). Never
a ``PanicException``, an ``InternalError`` or an abort.

``make test`` runs a few dozen examples per test; ``make fuzz`` sets
``FVVHA_FUZZ_EXAMPLES`` for a longer run.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fvvha_gym

ID = "fvvha_gym/ValveLift-v1"
FIELDS = fvvha_gym.parameter_info()
EXAMPLES = int(os.environ.get("FVVHA_FUZZ_EXAMPLES", "40"))
FUZZ = settings(
    max_examples=EXAMPLES, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow]
)

#: Every Python and NumPy real type a value may come as.
REAL_TYPES: list[Callable[[Any], Any]] = [
    float, np.float16, np.float32, np.float64, np.longdouble,
    int, np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16, np.uint32, np.uint64,
]  # fmt: skip
#: Values that are not real numbers; bool is one of them.
NOT_NUMBERS = [
    True, np.bool_(False), "0.2", b"0.2", None, [0.2], {"m": 0.2}, 1 + 2j, np.complex64(1), np.timedelta64(1, "s"),
]  # fmt: skip
#: The package's typed errors (TypeError and FileNotFoundError come from Python's own checks).
TYPED_ERRORS = (
    TypeError,
    FileNotFoundError,
    fvvha_gym.InvalidParameterError,
    fvvha_gym.InvalidInputError,
    fvvha_gym.ParameterFileError,
    fvvha_gym.NumericalFailureError,
)


def as_type(value: float, kind: Callable[[Any], Any]) -> Any:
    """`value` as `kind` where it can be one (integers: whole values in range), else the float."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        if kind in (float, np.float16, np.float32, np.float64, np.longdouble):
            return kind(value)
        if not math.isfinite(value):
            return value
        whole = round(value)
        if kind is int:
            return whole
        info = np.iinfo(kind)  # type: ignore[arg-type]
        return kind(whole) if info.min <= whole <= info.max else value


@st.composite
def field_value(draw: st.DrawFn, name: str) -> Any:
    info = FIELDS[name]
    low, high = info["min"], info["max"]
    value = draw(
        st.one_of(
            st.sampled_from([low, high, info["default"], math.nextafter(low, -math.inf)]),
            st.just(math.nextafter(high, math.inf)),
            st.floats(low, high),
            st.floats(allow_nan=True, allow_infinity=True),
            st.integers(-(10**30), 10**30).map(float),
        )
    )
    if draw(st.integers(0, 15)) == 0:
        return draw(st.sampled_from(NOT_NUMBERS))
    return as_type(value, draw(st.sampled_from(REAL_TYPES)))


@st.composite
def parameter_mappings(draw: st.DrawFn) -> dict[Any, Any]:
    names = draw(st.lists(st.sampled_from(sorted(FIELDS)), max_size=6, unique=True))
    params: dict[Any, Any] = {name: draw(field_value(name)) for name in names}
    if draw(st.integers(0, 9)) == 0:
        params[draw(st.one_of(st.text(max_size=12), st.integers(), st.none()))] = 1.0
    return params


def as_float(value: Any) -> float:
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.timedelta64))


def expected_outcome(params: Mapping[Any, Any]) -> tuple[str, set[str]]:
    """What the entry points must do with `params`: "type" (a TypeError: a
    name not a string or a value not a number), "unknown" (an unknown name),
    "range" (an error naming one of the returned fields and its range) or
    "valid" (run, or be rejected as inconsistent)."""
    if not all(isinstance(name, str) and is_number(value) for name, value in params.items()):
        return "type", set()
    if not set(params) <= set(FIELDS):
        return "unknown", set()
    out_of_range = {
        name for name, value in params.items() if not FIELDS[name]["min"] <= as_float(value) <= FIELDS[name]["max"]
    }
    return ("range", out_of_range) if out_of_range else ("valid", set())


def check_rejection(error: BaseException, outcome: str, out_of_range: set[str]) -> None:
    assert isinstance(error, TYPED_ERRORS) and not isinstance(error, fvvha_gym.InternalError), repr(error)
    message = str(error)
    if outcome == "type":
        assert isinstance(error, TypeError), repr(error)
    elif outcome == "unknown":
        assert isinstance(error, fvvha_gym.InvalidParameterError), repr(error)
        assert message.startswith("unknown parameter"), repr(error)
    elif outcome == "range":
        assert isinstance(error, fvvha_gym.InvalidParameterError), repr(error)
        field = message.split("`")[1]
        assert field in out_of_range and f"must be {FIELDS[field]['allowed']}" in message, repr(error)
    else:
        inconsistent = isinstance(error, fvvha_gym.InvalidParameterError) and message.startswith("inconsistent")
        assert inconsistent or isinstance(error, fvvha_gym.NumericalFailureError), f"valid values rejected: {error!r}"


def run(entry: str, params: Any, actions: np.ndarray) -> None:
    """Builds `entry` with `params` and runs it: observations, rewards and trajectories stay finite."""
    if entry == "simulate":
        trajectory = fvvha_gym.simulate(params=params, cycles=1, record_every=97).trajectory
        assert all(np.isfinite(values).all() for values in trajectory.values())
        return
    if entry == "make":
        env = gym.make(ID, params=params, cycles=1)
    else:
        env = gym.make_vec(ID, num_envs=2, params=params, cycles=1)
    obs, _ = env.reset(seed=0)
    assert np.isfinite(obs).all()
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action if entry == "make" else np.stack([action, -action]))
        assert np.isfinite(obs).all() and np.isfinite(reward).all()
        if entry == "make" and (terminated or truncated):
            break
    env.close()


ENTRIES = st.sampled_from(["make", "make_vec", "simulate"])
ACTIONS = st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=30).map(lambda a: np.array(a).reshape(-1, 1))


@FUZZ
@given(params=parameter_mappings(), entry=ENTRIES, actions=ACTIONS)
def test_parameter_mappings_run_finite_or_raise_a_typed_error(
    params: dict[Any, Any], entry: str, actions: np.ndarray
) -> None:
    outcome, out_of_range = expected_outcome(params)
    try:
        run(entry, params, actions)
    except BaseException as error:  # noqa: BLE001 (PanicException derives from BaseException)
        check_rejection(error, outcome, out_of_range)
    else:
        assert outcome == "valid", f"{params!r} accepted although {outcome}"


@st.composite
def parameter_files(draw: st.DrawFn) -> tuple[str, str | bytes]:
    """A file name and content: TOML or JSON of a mapping (values and keys as above), or any text or bytes."""
    suffix = draw(st.sampled_from([".toml", ".json", ".txt"]))
    kind = draw(st.integers(0, 3))
    if kind == 0:
        return suffix, draw(st.binary(max_size=200))
    if kind == 1:
        return suffix, draw(st.text(max_size=200))
    names = draw(st.lists(st.sampled_from(sorted(FIELDS) + ["mass"]), max_size=5, unique=True))
    value = st.one_of(st.floats(), st.integers(-(10**20), 10**20), st.booleans(), st.text(max_size=4))
    values = {name: draw(value) for name in names}
    if suffix == ".json":
        return suffix, json.dumps(values)
    # TOML writes non-finite floats as Python does (inf, nan); the rest as JSON.
    return suffix, "".join(f"{k} = {repr(v) if isinstance(v, float) else json.dumps(v)}\n" for k, v in values.items())


@FUZZ
@given(file=parameter_files(), entry=ENTRIES, actions=ACTIONS, missing=st.integers(0, 9))
def test_parameter_files_run_finite_or_raise_a_typed_error(
    file: tuple[str, str | bytes], entry: str, actions: np.ndarray, missing: int
) -> None:
    suffix, content = file
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / f"params{suffix}"
        if missing == 0:
            path = Path(directory)  # a directory, not a parameter file
        elif missing == 1:
            path = path.with_name("absent.toml")
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")
        try:
            run(entry, path, actions)
        except BaseException as error:  # noqa: BLE001 (PanicException derives from BaseException)
            assert isinstance(error, TYPED_ERRORS) and not isinstance(error, fvvha_gym.InternalError), repr(error)
            if missing <= 1:
                assert isinstance(error, FileNotFoundError), repr(error)
            else:
                assert isinstance(error, (fvvha_gym.ParameterFileError, fvvha_gym.InvalidParameterError)), repr(error)
        else:
            assert missing > 1


@pytest.mark.parametrize("params", [3, 0.2, [("m", 0.2)], b"params.toml", object()])
def test_parameters_of_a_wrong_type_raise_type_error(params: Any) -> None:
    for entry in ("make", "make_vec", "simulate"):
        with pytest.raises(TypeError, match="^params: "):
            run(entry, params, np.zeros((1, 1)))
