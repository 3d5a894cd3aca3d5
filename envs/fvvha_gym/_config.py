"""Keyword arguments of the environments -> the task configuration of the Rust core.

The arguments' names, types, defaults and allowed values are the core's
(``TaskArgs``, read straight from the Python objects): an unknown name, a
wrong type or a value out of range raises ``InvalidInputError`` (or
``InvalidParameterError``) naming the entry, its value and what is allowed.
This module keeps only what is Python's: the old argument names, paths
(``os.PathLike``, a missing file) and the variants' randomization ranges.

Names follow one convention across the arguments, ``info``, the trajectories
and the core's configuration: a value that is not in SI units carries its
unit as a suffix (``lift_mm``, ``engine_speed_rpm``, ``max_lift_error_mm``).
"""

from __future__ import annotations

import numbers
import os
import sys
import warnings
from collections.abc import Mapping
from typing import Any, Union

import numpy as np

from . import _core
from ._errors import invalid_input

#: The default of every keyword argument of the environments, from the core.
DEFAULTS: dict[str, Any] = dict(_core.default_task_args())

#: Domain randomization of the true plant around the nominal one that the
#: registered "Randomized" ``-v1`` ids use: factor ranges on parameters a real
#: rig does not know to better than this (assumed: mass of the moving parts
#: incl. oil +-20 %, bulk modulus with entrained air -30/+30 %, valve flow
#: gain +-15 %, seal friction +-30 %, spring rate +-10 %, chamber C volume
#: +-20 %, supply pressure +-10 %, valve dead time +-30 %, spool natural
#: frequency +-25 %). The controller keeps the nominal valve.
DEFAULT_RANDOMIZATION: dict[str, tuple[float, float]] = {
    "m": (0.8, 1.2),
    "beta_e": (0.7, 1.3),
    "c_dc": (0.85, 1.15),
    "mu_d_pos": (0.7, 1.3),
    "mu_d_neg": (0.7, 1.3),
    "spring_beta2": (0.9, 1.1),
    "v_c": (0.8, 1.2),
    "p_h": (0.9, 1.1),
    "valve_dead_time": (0.7, 1.3),
    "valve_natural_frequency": (0.75, 1.25),
}

#: The randomization of the ``-v0`` "Randomized" ids: the same without the
#: valve (on the ideal valve a slower spool makes the printed gains chatter).
RANDOMIZATION_V0: dict[str, tuple[float, float]] = {
    name: bounds for name, bounds in DEFAULT_RANDOMIZATION.items() if not name.startswith("valve_")
}

#: The randomization of the ``-v2`` "Randomized" ids: ``DEFAULT_RANDOMIZATION``
#: with the seal friction up to 1.5 times the nominal, the mismatch where the
#: backstepping controllers lose most (docs/controllers.md, "Model mismatch").
RANDOMIZATION_V2: dict[str, tuple[float, float]] = {
    **DEFAULT_RANDOMIZATION,
    "mu_d_pos": (0.7, 1.5),
    "mu_d_neg": (0.7, 1.5),
}

ParamsArg = Union[None, str, "os.PathLike[str]", Mapping[str, float]]

#: Arguments renamed in fvvha-gym 0.2, old name -> new name. The old names
#: still work in 0.2, with a ``DeprecationWarning``, and go in 0.3.
RENAMED: dict[str, str] = {
    "lift": "lift_mm",
    "engine_speed": "engine_speed_rpm",
    "max_lift_error": "max_lift_error_mm",
}
#: The same for :func:`fvvha_gym.simulate`, whose analytic controller is the
#: environment's ``baseline``.
RENAMED_IN_SIMULATE: dict[str, str] = {"controller": "baseline", **RENAMED}
#: The release that drops the old names.
RENAMED_UNTIL = "0.3"


def _caller_stacklevel() -> int:
    """The ``stacklevel`` of the first frame outside this package and the
    libraries that pass environment arguments on (gymnasium, stable-baselines3):
    the line of the caller that used an old name."""
    files = [__file__, *(getattr(sys.modules.get(name), "__file__", None) for name in ("gymnasium", "stable_baselines3"))]
    prefixes = tuple(os.path.dirname(os.path.abspath(f)) + os.sep for f in files if f)
    level, frame = 1, sys._getframe(1)
    while frame.f_back is not None and os.path.abspath(frame.f_code.co_filename).startswith(prefixes):
        level, frame = level + 1, frame.f_back
    return level


#: Reward terms renamed in fvvha-gym 0.3 (``reward_weights`` keys), old -> new:
#: one name for the landing in the reward, the cost and the docs, and the
#: failure weight named as its term.
RENAMED_REWARD_TERMS: dict[str, str] = {"seating": "landing", "failure": "failure_penalty"}
#: The release that drops the old reward-term names.
RENAMED_REWARD_TERMS_UNTIL = "0.4"


def current_names(kwargs: Mapping[str, Any], renamed: Mapping[str, str] = RENAMED, *, warn: bool = True) -> dict[str, Any]:
    """`kwargs` with every old name of `renamed` replaced by its new one, and
    the old term names of :data:`RENAMED_REWARD_TERMS` in ``reward_weights``.

    With `warn`, each old name emits a ``DeprecationWarning`` pointing at the
    caller (stored run records and policy files are translated with `warn`
    False: their names are not the reader's to change). An old name given
    beside its new one raises ``InvalidInputError``."""
    out = _renamed(kwargs, renamed, "{old} is renamed {new}", RENAMED_UNTIL, warn=warn)
    weights = out.get("reward_weights")
    if isinstance(weights, Mapping):
        out["reward_weights"] = _renamed(weights, RENAMED_REWARD_TERMS, "reward_weights[{old!r}] is renamed {new!r}", RENAMED_REWARD_TERMS_UNTIL, warn=warn, field="reward_weights.")
    return out


def _renamed(entries: Mapping[str, Any], renamed: Mapping[str, str], what: str, until: str, *, warn: bool, field: str = "") -> dict[str, Any]:
    """`entries` with the old names of `renamed` as the new ones; `what`
    says a renaming in the warning, `field` prefixes the names in errors."""
    out = dict(entries)
    for old, new in renamed.items():
        if old not in out:
            continue
        if new in out:
            raise invalid_input(f"{field}{old} is the old name of {new}: pass {new} only, not both", field=field + old, value=entries[old], allowed=f"{new} alone")
        if warn:
            warnings.warn(
                what.format(old=old, new=new) + f"; the old name will be removed in fvvha-gym {until}",
                DeprecationWarning,
                stacklevel=_caller_stacklevel(),
            )
        out[new] = out.pop(old)
    return out


#: The arguments that may name a file.
PATH_ARGUMENTS = ("params", "gains", "sensor_noise")


def _paths(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """`kwargs` with the path arguments as ``str``; a path that names no file
    raises ``FileNotFoundError`` (a ``PathLike``, or a string that looks like
    a path: with a separator or a file suffix; other strings are names for
    the core to check)."""
    out = dict(kwargs)
    for name in PATH_ARGUMENTS:
        value = out.get(name)
        if isinstance(value, os.PathLike) or (isinstance(value, str) and (os.sep in value or value.endswith((".toml", ".json")))):
            path = os.fspath(value)
            if not os.path.isfile(path):
                raise FileNotFoundError(f"{name}: no file {path!r}")
            out[name] = path
    return out


def build_config(**kwargs: Any) -> dict[str, Any]:
    """The task configuration (a dict) of the environment arguments (the old
    names of :data:`RENAMED` and :data:`RENAMED_REWARD_TERMS` too, with a
    ``DeprecationWarning``)."""
    return dict(_core.task_config(_paths(current_names(kwargs))))


def resolve_params(params: ParamsArg, valve: str = "default") -> dict[str, float]:
    """A parameter file path or mapping over the shipped valve file `valve` ->
    a validated mapping of all parameters (the file's or mapping's keys replace
    the valve file's)."""
    return dict(_core.resolve_params(_paths({"params": params, "valve": valve})))


def resolve_gains(gains: Any, valve: str = "default") -> dict[str, Any]:
    """``"matched"`` (the gains tuned for the shipped valve file `valve`),
    ``"noise-matched"``, ``"printed"`` (the paper's) or a gain file path ->
    the validated gains of every analytic controller."""
    return dict(_core.resolve_gains(_paths({"gains": gains, "valve": valve})))


def episode_steps(**kwargs: Any) -> int:
    """Agent steps of the longest episode these arguments give (for
    ``max_episode_steps``); the old names of :data:`RENAMED` warn as in
    :func:`build_config`."""
    batch = _core.TaskBatch([build_config(**kwargs)], _core.Autoreset.Disabled, 1)
    return int(batch.longest_episode_steps[0])


#: Integers above this cannot reach the core (it reads them as 64-bit).
MAX_INTEGER = 2**63 - 1


def integer(name: str, value: Any, minimum: int = 1) -> int:
    """A call argument that is not a task option (a seed, a count) as an int:
    Python or NumPy integers (not bool) in [`minimum`, 2**63)."""
    allowed = f"an integer >= {minimum} and below 2**63"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or not minimum <= int(value) <= MAX_INTEGER:
        raise invalid_input(f"{name} must be {allowed}, got {value!r}", field=name, value=repr(value), allowed=allowed)
    return int(value)


def seed(value: Any) -> int:
    """A reset seed: a non-negative integer."""
    return integer("seed", value, minimum=0)


def number(name: str, value: Any) -> float:
    """A finite real call argument (not bool) as a float."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) or not np.isfinite(float(value)):
        raise invalid_input(f"{name} must be a finite number, got {value!r}", field=name, value=repr(value), allowed="a finite number")
    return float(value)
