"""Keyword arguments of the environments -> the task configuration of the Rust core.

Types and names are checked here, so a wrong argument raises a ``TypeError`` or
``ValueError`` naming it; ranges and physics are checked by the Rust core,
whose errors name the field too.

Names follow one convention across the arguments, ``info``, the trajectories
and the core's configuration: a value that is not in SI units carries its
unit as a suffix (``lift_mm``, ``engine_speed_rpm``, ``max_lift_error_mm``).
"""

from __future__ import annotations

import json
import math
import numbers
import os
import sys
import warnings
from collections.abc import Mapping, Sequence
from typing import Any, Union

import numpy as np

from . import _core
from ._errors import invalid_input

ACTION_MODES = ("residual", "gains", "residual+gains")
BASELINES = ("bif", "nobif", "pid", "bif+ilc", "none")
#: The shipped valve parameter files (``crates/plant/params/<name>-valve.toml``).
VALVES = ("default", "ideal", "slow", "fast")
#: The shipped gain sets; a gain file path is accepted too.
GAIN_SETS = ("matched", "printed", "noise-matched")
#: The shipped sensor sets: ``"ideal"`` (no noise) and ``"default"`` (the
#: realistic sensors of ``-v2``); a mapping per channel or a sensor file is accepted too.
SENSOR_SETS = ("ideal", "default")
#: The estimators the analytic controllers read through.
ESTIMATORS = ("measured", "lowpass", "model")
ESTIMATOR_KEYS = ("kind", "cutoff_hz", "pressure_correction")
SCENARIOS = ("steady", "random", "transient-lift", "transient-speed")
INTEGRATORS = ("rk4", "etdrk4", "ros2", "heun", "euler")
SENSOR_CHANNELS = ("lift", "p_b", "p_c", "p_d", "spool")
REWARD_TERMS = ("tracking", "effort", "seating", "failure")
#: How the tracking term counts a step: ``"step"`` (every step alike, the
#: default) or ``"cycle"`` (every engine cycle alike, whatever its speed).
TRACKING_NORMALIZATIONS = ("step", "cycle")
#: The default landing-speed limit of ``info["cost"]`` [m/s].
DEFAULT_LANDING_SPEED_LIMIT = 0.3
#: The paper's ranges of the random scenario (section 2).
RANDOM_RPM = (120.0, 1200.0)
RANDOM_LIFT_MM = (5.0, 12.0)
RANDOM_DURATION_DEG = (220.0, 300.0)
#: Paper's cycle shape: opening at 90 deg CA, 240 deg CA open, 80 deg CA ramps.
PAPER_CYCLE = {"open_angle_deg": 90.0, "duration_deg": 240.0, "ramp_deg": 80.0}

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


def current_names(kwargs: Mapping[str, Any], renamed: Mapping[str, str] = RENAMED, *, warn: bool = True) -> dict[str, Any]:
    """`kwargs` with every old name of `renamed` replaced by its new one.

    With `warn`, each old name emits a ``DeprecationWarning`` pointing at the
    caller (stored run records and policy files are translated with `warn`
    False: their names are not the reader's to change). An old name given
    beside its new one raises ``InvalidInputError``."""
    out = dict(kwargs)
    for old, new in renamed.items():
        if old not in out:
            continue
        if new in out:
            raise invalid_input(f"{old} is the old name of {new}: pass {new} only, not both", field=old, value=kwargs[old], allowed=f"{new} alone")
        if warn:
            warnings.warn(
                f"{old} is renamed {new}; the old name will be removed in the next release (fvvha-gym {RENAMED_UNTIL})",
                DeprecationWarning,
                stacklevel=_caller_stacklevel(),
            )
        out[new] = out.pop(old)
    return out


def _choice(name: str, value: Any, allowed: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in allowed:
        choices = ", ".join(map(repr, allowed))
        raise invalid_input(f"{name} must be one of {choices}, got {value!r}", field=name, value=value, allowed=choices)
    return value


def _is_real(value: Any) -> bool:
    """Python and NumPy real numbers of any dtype; not bool (a flag, not a
    quantity) and not NumPy's timedelta64 (a duration with a unit)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.timedelta64))


def _real(name: str, value: Any) -> float:
    """A real number as a float (+-inf where it is beyond float's range)."""
    if not _is_real(value):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def _number(name: str, value: Any, *, positive: bool = False, minimum: float | None = None) -> float:
    """A real number (Python or NumPy, any real dtype; not bool) as a finite float."""
    number = _real(name, value)
    if not math.isfinite(number) or (positive and number <= 0) or (minimum is not None and number < minimum):
        bound = " and > 0" if positive else f" and >= {minimum}" if minimum is not None else ""
        raise invalid_input(f"{name} must be finite{bound}, got {value!r}", field=name, value=value, allowed=f"finite{bound}")
    return number


def _flag(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a bool, got {value!r}")
    return bool(value)


#: Integers above this cannot reach the core (it reads them as 64-bit).
MAX_INTEGER = 2**63 - 1


def _integer(name: str, value: Any, minimum: int = 1) -> int:
    """An integer (Python or NumPy; not bool) >= `minimum`; the core checks the upper bounds."""
    allowed = f"an integer >= {minimum} and below 2**63"
    if not (_is_real(value) and isinstance(value, numbers.Integral)) or int(value) < minimum:
        raise invalid_input(f"{name} must be an integer >= {minimum}, got {value!r}", field=name, value=value, allowed=allowed)
    if int(value) > MAX_INTEGER:
        raise invalid_input(f"{name} must be {allowed}, got {value!r}", field=name, value=value, allowed=allowed)
    return int(value)


def _range(name: str, value: Any) -> list[float]:
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 2:
        raise TypeError(f"{name} must be a (low, high) pair, got {value!r}")
    low, high = (_number(f"{name}[{i}]", v) for i, v in enumerate(value))
    return [low, high]


def resolve_params(params: ParamsArg, valve: str = "default") -> dict[str, float]:
    """A parameter file path or mapping over the shipped valve file `valve` ->
    a validated mapping of all parameters (the file's or mapping's keys replace
    the valve file's)."""
    base = dict(_core.valve_params(f"{_choice('valve', valve, VALVES)}-valve"))
    if params is None:
        return base
    if isinstance(params, (str, os.PathLike)):
        path = os.fspath(params)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"params: no parameter file {path!r}")
        return dict(_core.load_params(path, base))
    if not isinstance(params, Mapping):
        raise TypeError(f"params must be a file path or a mapping of name -> value, got {type(params).__name__}")
    names = [k for k in params if not isinstance(k, str)]
    if names:
        raise TypeError(f"params: parameter names must be strings, got {names[0]!r}")
    # Non-finite values go on to the core, whose error names the field's range.
    values = {k: _real(f"params[{k!r}]", v) for k, v in params.items()}
    return dict(_core.validate_params({**base, **values}))


def resolve_gains(gains: Any, valve: str = "default") -> dict[str, Any]:
    """``"matched"`` (the gains tuned for the shipped valve file `valve`),
    ``"printed"`` (the paper's) or a gain file path -> the validated gains of
    every analytic controller."""
    if isinstance(gains, str) and gains in GAIN_SETS:
        text = _core.shipped_gains(gains, f"{_choice('valve', valve, VALVES)}-valve")
    elif isinstance(gains, (str, os.PathLike)):
        path = os.fspath(gains)
        if not os.path.isfile(path):
            message = f"gains must be one of {', '.join(map(repr, GAIN_SETS))} or a gain file; no file {path!r}"
            looks_like_a_path = isinstance(gains, os.PathLike) or os.sep in path or path.endswith(".toml")
            raise FileNotFoundError(message) if looks_like_a_path else invalid_input(message, field="gains", value=path, allowed=f"{', '.join(map(repr, GAIN_SETS))} or a gain file")
        text = _core.load_gains(path)
    else:
        raise TypeError(f"gains must be one of {', '.join(map(repr, GAIN_SETS))} or a gain file path, got {type(gains).__name__}")
    return dict(json.loads(text))


def _cycle(i: int, spec: Any) -> dict[str, float]:
    if not isinstance(spec, Mapping):
        raise TypeError(f"scenario[{i}] must be a mapping with rpm and lift_mm, got {type(spec).__name__}")
    known = {"rpm", "lift_mm", *PAPER_CYCLE}
    unknown = set(spec) - known
    if unknown or not {"rpm", "lift_mm"} <= set(spec):
        raise invalid_input(f"scenario[{i}] needs rpm and lift_mm and may have {sorted(PAPER_CYCLE)}; got {sorted(spec)}", field=f"scenario[{i}]", value=sorted(spec), allowed=f"rpm, lift_mm and any of {sorted(PAPER_CYCLE)}")
    full = {**PAPER_CYCLE, **spec}
    return {
        "rpm": _number(f"scenario[{i}].rpm", full["rpm"]),
        "max_lift": _number(f"scenario[{i}].lift_mm", full["lift_mm"]) * 1e-3,
        "open_angle": _number(f"scenario[{i}].open_angle_deg", full["open_angle_deg"]),
        "duration": _number(f"scenario[{i}].duration_deg", full["duration_deg"]),
        "ramp": _number(f"scenario[{i}].ramp_deg", full["ramp_deg"]),
    }


def _scenario(scenario: Any, engine_speed_rpm: Any, lift_mm: Any) -> dict[str, Any]:
    if isinstance(scenario, str):
        kind = _choice("scenario", scenario, SCENARIOS)
        if kind == "steady":
            return {"kind": "steady", "rpm": _number("engine_speed_rpm", engine_speed_rpm), "lift_mm": _number("lift_mm", lift_mm)}
        if kind == "random":
            return {
                "kind": "random",
                "rpm": list(RANDOM_RPM),
                "lift_mm": list(RANDOM_LIFT_MM),
                "duration_deg": list(RANDOM_DURATION_DEG),
            }
        return {"kind": kind}
    if isinstance(scenario, Sequence) and len(scenario) > 0:
        return {"kind": "schedule", "cycles": [_cycle(i, c) for i, c in enumerate(scenario)]}
    raise invalid_input(f"scenario must be one of {', '.join(map(repr, SCENARIOS))} or a non-empty list of cycles, got {scenario!r}", field="scenario", value=scenario, allowed=f"{', '.join(map(repr, SCENARIOS))} or a non-empty list of cycles")


def _sensors(sensor_noise: str | os.PathLike[str] | Mapping[str, Any] | None) -> dict[str, dict[str, float]]:
    if sensor_noise is None:
        return {}
    if isinstance(sensor_noise, (str, os.PathLike)):
        spec = os.fspath(sensor_noise)
        if spec not in SENSOR_SETS and not os.path.isfile(spec):
            raise invalid_input(f"sensor_noise must be one of {', '.join(map(repr, SENSOR_SETS))}, a sensor file or a mapping; no file {spec!r}", field="sensor_noise", value=spec, allowed=f"{', '.join(map(repr, SENSOR_SETS))}, a sensor file or a mapping")
        return dict(json.loads(_core.sensors(spec)))
    if not isinstance(sensor_noise, Mapping):
        raise TypeError("sensor_noise must be \"ideal\", \"default\", a sensor file or a mapping of channel -> noise std or {noise_std, quantum}")
    out = {}
    for channel, spec in sensor_noise.items():
        _choice("sensor_noise channel", channel, SENSOR_CHANNELS)
        if isinstance(spec, Mapping):
            unknown = set(spec) - {"noise_std", "quantum"}
            if unknown:
                raise invalid_input(f"sensor_noise[{channel!r}]: unknown keys {sorted(unknown)}", field=f"sensor_noise[{channel!r}]", value=sorted(unknown), allowed="noise_std, quantum")
            out[channel] = {k: _number(f"sensor_noise[{channel!r}].{k}", v, minimum=0.0) for k, v in spec.items()}
        else:
            out[channel] = {"noise_std": _number(f"sensor_noise[{channel!r}]", spec, minimum=0.0)}
    return out


def _estimator(estimator: str | Mapping[str, Any]) -> dict[str, Any]:
    if isinstance(estimator, str):
        return {"kind": _choice("estimator", estimator, ESTIMATORS)}
    if not isinstance(estimator, Mapping):
        raise TypeError(f"estimator must be one of {', '.join(map(repr, ESTIMATORS))} or a mapping with keys {list(ESTIMATOR_KEYS)}")
    unknown = set(estimator) - set(ESTIMATOR_KEYS)
    if unknown:
        raise invalid_input(f"estimator: unknown keys {sorted(unknown)}; known: {list(ESTIMATOR_KEYS)}", field="estimator", value=sorted(unknown), allowed=", ".join(ESTIMATOR_KEYS))
    out: dict[str, Any] = {"kind": _choice("estimator['kind']", estimator.get("kind", "measured"), ESTIMATORS)}
    for key in ESTIMATOR_KEYS[1:]:
        if key in estimator:
            out[key] = _number(f"estimator[{key!r}]", estimator[key])
    return out


def _controller_options(estimator: str | Mapping[str, Any], seat_logic: Any) -> dict[str, Any]:
    """The estimator and seat logic, left out when they are the defaults (the
    core's default then applies), so that a configuration of an earlier
    release, as a policy file records it, stays the same."""
    options = {"estimator": _estimator(estimator), "seat_logic": _flag("seat_logic", seat_logic)}
    default = {"estimator": {"kind": "measured"}, "seat_logic": False}
    return {} if options == default else {"controller_options": options}


def build_config(**kwargs: Any) -> dict[str, Any]:
    """The task configuration (a JSON-able dict) of the environment arguments
    (the old names of :data:`RENAMED` too, with a ``DeprecationWarning``)."""
    return _task_config(**current_names(kwargs))


def _task_config(
    *,
    action_mode: str = "residual",
    baseline: str = "bif",
    decimation: int = 10,
    residual_scale: float = 1.0,
    gain_range: float = 2.0,
    scenario: str | Sequence[Mapping[str, float]] = "steady",
    engine_speed_rpm: float = 1200.0,
    lift_mm: float = 12.0,
    cycles: int | None = None,
    randomize: Mapping[str, Sequence[float]] | None = None,
    nominal_share: float = 0.0,
    sensor_noise: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    estimator: str | Mapping[str, Any] = "measured",
    seat_logic: bool = False,
    reward_weights: Mapping[str, float] | None = None,
    params: ParamsArg = None,
    valve: str = "default",
    gains: str | os.PathLike[str] = "matched",
    max_lift_error_mm: float = 10.0,
    integrator: str = "rk4",
    substeps: int = 8,
    max_episode_steps: int | None = None,
    tracking_normalization: str = "step",
    landing_speed_limit: float = DEFAULT_LANDING_SPEED_LIMIT,
) -> dict[str, Any]:
    weights = dict(reward_weights or {})
    unknown = set(weights) - set(REWARD_TERMS)
    if unknown:
        raise invalid_input(f"reward_weights: unknown terms {sorted(unknown)}; known: {list(REWARD_TERMS)}", field="reward_weights", value=sorted(unknown), allowed=", ".join(REWARD_TERMS))
    if randomize is not None and not isinstance(randomize, Mapping):
        raise TypeError("randomize must be a mapping of parameter name -> (low, high) factor range")
    return {
        "action_mode": _choice("action_mode", action_mode, ACTION_MODES),
        "baseline": _choice("baseline", baseline, BASELINES),
        "gains": resolve_gains(gains, valve),
        "decimation": _integer("decimation", decimation),
        "residual_scale": _number("residual_scale", residual_scale, minimum=0.0),
        "gain_range": _number("gain_range", gain_range, minimum=1.0),
        "scenario": _scenario(scenario, engine_speed_rpm, lift_mm),
        "cycles": None if cycles is None else _integer("cycles", cycles),
        "max_episode_steps": None if max_episode_steps is None else _integer("max_episode_steps", max_episode_steps),
        "randomize": {str(k): _range(f"randomize[{k!r}]", v) for k, v in (randomize or {}).items()},
        "nominal_share": _number("nominal_share", nominal_share, minimum=0.0),
        "sensors": _sensors(sensor_noise),
        **_controller_options(estimator, seat_logic),
        "reward": {k: _number(f"reward_weights[{k!r}]", v, minimum=0.0) for k, v in weights.items()},
        "params": resolve_params(params, valve),
        "max_lift_error_mm": _number("max_lift_error_mm", max_lift_error_mm, positive=True),
        "method": _choice("integrator", integrator, INTEGRATORS),
        "substeps": _integer("substeps", substeps),
        **_cost_and_normalization(tracking_normalization, landing_speed_limit),
    }


def _cost_and_normalization(tracking_normalization: str, landing_speed_limit: Any) -> dict[str, Any]:
    """The tracking normalization and the landing-speed limit, left out when
    they are the defaults (as the controller options)."""
    out: dict[str, Any] = {}
    if _choice("tracking_normalization", tracking_normalization, TRACKING_NORMALIZATIONS) != "step":
        out["tracking_normalization"] = tracking_normalization
    limit = _number("landing_speed_limit", landing_speed_limit, minimum=0.0)
    if limit != DEFAULT_LANDING_SPEED_LIMIT:
        out["landing_speed_limit"] = limit
    return out


def to_json(config: Mapping[str, Any]) -> str:
    return json.dumps(config)


def episode_steps(**kwargs: Any) -> int:
    """Agent steps of the longest episode these arguments give (for
    ``max_episode_steps``); the old names of :data:`RENAMED` warn as in
    :func:`build_config`."""
    config = build_config(**kwargs)
    batch = _core.TaskBatch([to_json(config)], "disabled", 1)
    control_period = 1.0 / config["params"]["sample_rate"]
    cycles = batch.cycles[0]
    if config["scenario"]["kind"] == "random":
        periods = [120.0 / config["scenario"]["rpm"][0]] * cycles
    else:
        listed = [120.0 / spec[0] for spec in batch.schedules()[0]]
        periods = (listed + [listed[-1]] * cycles)[:cycles]
    ticks = round(sum(periods) / control_period)
    return -(-ticks // config["decimation"])
