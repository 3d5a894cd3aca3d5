"""No Rust panic reaches Python: a panic injected into each entry point of the
extension module (and into its work with the GIL released) arrives as
``fvvha_gym.InternalError``, a ``RuntimeError`` naming the operation, never as
pyo3's ``PanicException`` (a ``BaseException`` that ``except Exception``
misses)."""

from __future__ import annotations

import copy

import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import fvvha_gym
from fvvha_gym import _config, _core


@pytest.fixture
def inject() -> Iterator[Callable[[str], None]]:
    yield _core._inject_panic
    _core._inject_panic(None)


def batch(n: int = 1, autoreset: Any = _core.Autoreset.Disabled) -> Any:
    return _core.TaskBatch([_config.build_config(cycles=1)] * n, autoreset, 1)


def entry_points(tmp_path: Path) -> dict[str, Callable[[], Any]]:
    """A call of every entry point, by the name its InternalError gives."""
    one, two = batch(), batch(2, _core.Autoreset.NextStep)
    one.reset([0])
    two.reset([0, 1])
    at_rest = [0.0, 0.0, 5e5, 5e5, 5e5, 0.0]
    config = _config.build_config(cycles=1)
    return {
        "default_params": _core.default_params,
        "parameter_info": _core.parameter_info,
        "task_config": lambda: _core.task_config({"sensor_noise": "default"}),
        "default_task_args": _core.default_task_args,
        "resolve_params": lambda: _core.resolve_params({"params": {"m": 0.2}}),
        "resolve_gains": lambda: _core.resolve_gains({"gains": "matched"}),
        "plant_rhs": lambda: _core.plant_rhs(at_rest, 0.0),
        "simulate": lambda: _core.simulate(config, 1, record_every=100),
        "TaskBatch()": batch,
        "TaskBatch.num_envs": lambda: two.num_envs,
        "TaskBatch.num_threads": lambda: two.num_threads,
        "TaskBatch.obs_dim": lambda: two.obs_dim,
        "TaskBatch.action_dim": lambda: two.action_dim,
        "TaskBatch.observation_names": lambda: two.observation_names,
        "TaskBatch.cycles": lambda: two.cycles,
        "TaskBatch.true_params": two.true_params,
        "TaskBatch.longest_episode_steps": lambda: two.longest_episode_steps,
        "TaskBatch.reset": lambda: two.reset([None, None]),
        "TaskBatch.step_one": lambda: one.step_one([0.0]),
        "TaskBatch.step_into": lambda: two.step_into(np.zeros((2, 1))),
        "TaskBatch.copied_outputs": two.copied_outputs,
        "TaskBatch.ended": lambda: two.ended,
        "TaskBatch.outputs": lambda: two.outputs,
        "TaskBatch.__reduce__": two.__reduce__,
        "TaskBatch.__deepcopy__": lambda: copy.deepcopy(two),
        "_restore_batch": lambda: _core._restore_batch(*two.__reduce__()[1]),
    }


#: The entry points that do their work with the GIL released.
DETACHED = ("simulate", "TaskBatch.reset", "TaskBatch.step_one", "TaskBatch.step_into")


def test_the_table_lists_every_entry_point_of_the_module(tmp_path: Path) -> None:
    functions = {name for name, f in vars(_core).items() if callable(f) and not isinstance(f, type)}
    methods = {f"TaskBatch.{name}" for name in dir(_core.TaskBatch) if not name.startswith("_")}
    methods |= {"TaskBatch.__reduce__", "TaskBatch.__deepcopy__"}
    assert functions - {"_inject_panic"} | methods | {"TaskBatch()"} == set(entry_points(tmp_path))


def test_a_panic_in_any_entry_point_is_an_internal_error_naming_it(
    tmp_path: Path, inject: Callable[[str | None], None]
) -> None:
    calls = entry_points(tmp_path)
    for operation, call in calls.items():
        inject(operation)
        with pytest.raises(fvvha_gym.InternalError, match=f"internal error in {re.escape(operation)} ") as raised:
            call()
        assert isinstance(raised.value, RuntimeError) and "panic injected" in str(raised.value)
        inject(None)
        call()  # the entry point works again: the panic left nothing behind


def test_a_panic_with_the_gil_released_is_an_internal_error_naming_the_entry_point(
    tmp_path: Path, inject: Callable[[str | None], None]
) -> None:
    calls = entry_points(tmp_path)
    inject("detached")
    for operation in DETACHED:
        with pytest.raises(fvvha_gym.InternalError, match=f"internal error in {re.escape(operation)} ") as raised:
            calls[operation]()
        assert "panic injected into detached" in str(raised.value)
    inject(None)
    for operation in DETACHED:
        calls[operation]()


def test_internal_errors_are_caught_by_except_exception(inject: Callable[[str | None], None]) -> None:
    inject("default_params")
    try:
        fvvha_gym.default_params()
    except Exception as error:  # noqa: BLE001 (the point: an ordinary handler catches it)
        caught: BaseException = error
    assert isinstance(caught, fvvha_gym.InternalError)
