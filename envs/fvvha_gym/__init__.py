"""fvvha_gym: Gymnasium environments of the fully variable valve hydraulic
actuator (FVVHA), simulated at its 50 kHz control rate in Rust.

``import fvvha_gym`` registers the ids below; ``gymnasium.make(fvvha_gym.DEFAULT_ENV_ID)``
(``"fvvha_gym/ValveLift-v3"``, the newest version) gives the single environment and ``gymnasium.make_vec(..., num_envs=64)`` the
Rust-batched vector environment.
"""

from __future__ import annotations

import os
from typing import Any, NamedTuple, cast

import gymnasium
import numpy as np

from . import _config, _core
from ._errors import invalid_input
from ._config import DEFAULT_RANDOMIZATION, RANDOMIZATION_V0, RANDOMIZATION_V2, ParamsArg, episode_steps
from ._core import (
    DEFAULT_FAILURE_PENALTY,
    GainFileError,
    InternalError,
    InvalidInputError,
    InvalidParameterError,
    NumericalFailureError,
    ParameterFileError,
    PolicyFileError,
    SnapshotError,
)
from .env import CYCLE_METRIC_NAMES, TERMINATION_REASONS, TerminationReason, ValveLiftEnv
from .policy import NativePolicy
from .scores import normalized_score, reference_procedure, reference_scores
from .vector import ValveLiftVectorEnv

#: The package version: the workspace version of ``Cargo.toml``, compiled into the core.
__version__: str = _core.__version__

#: The variants by name: keyword arguments shared by their ``-v0`` to ``-v3`` ids.
_VARIANT_KWARGS: dict[str, dict[str, Any]] = {
    "ValveLift": {},
    "ValveLiftGains": {"action_mode": "gains"},
    "ValveLiftResidualGains": {"action_mode": "residual+gains"},
    "ValveLiftRandom": {"scenario": "random"},
    "ValveLiftRandomized": {"scenario": "random", "randomize": DEFAULT_RANDOMIZATION},
    "ValveLiftGainsRandomized": {"action_mode": "gains", "scenario": "random", "randomize": DEFAULT_RANDOMIZATION},
    "ValveLiftTransientLift": {"scenario": "transient-lift"},
    "ValveLiftTransientSpeed": {"scenario": "transient-speed"},
}
#: The readings and the integrator of the ids before ``-v2`` (ideal sensors
#: read as they are, no seat logic, RK4 at 8 substeps), written out so that
#: those ids keep reproducing whatever the core's defaults become.
_BEFORE_V2 = {"sensor_noise": None, "estimator": "measured", "seat_logic": False, "integrator": "rk4", "substeps": 8}
#: ``-v0``: the ideal valve with the paper's printed gains, randomization without the valve.
_V0 = {"valve": "ideal", "gains": "printed", **_BEFORE_V2}
#: ``-v1``: the default (real) valve with its matched gains; a residual of 1
#: is RESIDUAL_SCALE_V1 valve units: about BIF's largest commands on the
#: nominal 12 mm cycle (99th percentile of |u|: 4.9 units), so the agent can
#: cancel or double them while half the valve range stays BIF's.
RESIDUAL_SCALE_V1 = 5.0
_V1 = {"valve": "default", "gains": "matched", **_BEFORE_V2}
#: ``-v2``: the default valve on the realistic sensors, the controllers with
#: the model-based estimator, the seat logic and gains matched under that
#: noise. A residual of 1 is RESIDUAL_SCALE_V2 valve units: a fifth of BIF's
#: largest commands, enough to correct its lag, too little to override the
#: seat logic's drain for long.
RESIDUAL_SCALE_V2 = 1.0
_V2 = {
    "valve": "default",
    "gains": "noise-matched",
    "sensor_noise": "default",
    "estimator": "model",
    "seat_logic": True,
    "integrator": "ros2",
    "substeps": 2,
}


#: ``-v3``: ``-v2``'s plant, sensors, estimator and integrator, judged by the
#: valve-event spec. A cycle's tracking counts alike at every engine speed;
#: a landing costs LANDING_WEIGHT_V3 per (m/s)^2 in the reward, every ms off
#: the seat after the reference closed CLOSING_WEIGHT_V3, and the cost adds
#: LATE_CLOSING_COST_WEIGHT_V3 per deg CA of late closing beyond the limit to
#: the landing speed's excess; the observation is the extended set.
LANDING_WEIGHT_V3 = 100.0
#: Reward per ms off the seat after the reference closed (``-v3``): 1 per
#: agent step (0.2 ms), so that hovering for good costs more than landing
#: even as a discounted agent sees it. A landing at BIF's hardest speed (0.45
#: m/s) costs 20 at once at LANDING_WEIGHT_V3; at SAC's discount (0.98 a
#: step, a 10 ms horizon) an endless hover costs 1 / (1 - 0.98) = 50. (At 1
#: per ms, 10, a trained agent still hovered.) BIF's own 9 ms at 12 mm cost
#: 46 a cycle, beside its about 100 of tracking.
CLOSING_WEIGHT_V3 = 5.0
#: Cost per deg CA of late closing beyond the limit (``-v3``): 10 deg CA
#: (1.4 ms at 1200 r/min) over it cost as much as 0.1 m/s over the landing
#: limit, so that neither part of the cost hides the other.
LATE_CLOSING_COST_WEIGHT_V3 = 0.01
_V3 = {
    **_V2,
    "observation": "extended",
    "tracking_normalization": "cycle",
    "reward_weights": {"landing": LANDING_WEIGHT_V3, "closing": CLOSING_WEIGHT_V3},
    "late_closing_cost_weight": LATE_CLOSING_COST_WEIGHT_V3,
}


def _v0(kwargs: dict[str, Any]) -> dict[str, Any]:
    randomize = {"randomize": RANDOMIZATION_V0} if "randomize" in kwargs else {}
    return {**kwargs, **randomize, **_V0}


def _v1(kwargs: dict[str, Any]) -> dict[str, Any]:
    residual = {"residual_scale": RESIDUAL_SCALE_V1} if kwargs.get("action_mode", "residual") != "gains" else {}
    return {**kwargs, **residual, **_V1}


def _v2(kwargs: dict[str, Any]) -> dict[str, Any]:
    residual = {"residual_scale": RESIDUAL_SCALE_V2} if kwargs.get("action_mode", "residual") != "gains" else {}
    randomize = {"randomize": RANDOMIZATION_V2} if "randomize" in kwargs else {}
    return {**kwargs, **residual, **randomize, **_V2}


def _v3(kwargs: dict[str, Any]) -> dict[str, Any]:
    return {**_v2(kwargs), **_V3}


#: The default id of every tool of the package and of ``agents/``: the newest version's.
DEFAULT_ENV_ID = "fvvha_gym/ValveLift-v3"

#: Registered ids and their keyword arguments.
VARIANTS: dict[str, dict[str, Any]] = {
    **{f"fvvha_gym/{name}-v0": _v0(kwargs) for name, kwargs in _VARIANT_KWARGS.items()},
    **{f"fvvha_gym/{name}-v1": _v1(kwargs) for name, kwargs in _VARIANT_KWARGS.items()},
    **{f"fvvha_gym/{name}-v2": _v2(kwargs) for name, kwargs in _VARIANT_KWARGS.items()},
    **{f"fvvha_gym/{name}-v3": _v3(kwargs) for name, kwargs in _VARIANT_KWARGS.items()},
}

for _id, _kwargs in VARIANTS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id,
            entry_point="fvvha_gym.env:ValveLiftEnv",
            vector_entry_point="fvvha_gym.vector:ValveLiftVectorEnv",
            # The natural episode length (``cycles`` engine cycles); our own truncation ends it at the same step.
            max_episode_steps=_config.episode_steps(**_kwargs),
            kwargs=_kwargs,
        )


def valve_params(valve: str = "default") -> dict[str, float]:
    """The default parameters with the shipped valve file `valve` (``"default"``,
    ``"ideal"``, ``"slow"``, ``"fast"``) applied, in SI units."""
    return _config.resolve_params(None, valve)


def gains(gains: Any = "matched", valve: str = "default") -> dict[str, Any]:
    """The gains of every analytic controller (``bif``, ``nobif``, ``pid``,
    ``ilc``): ``"matched"`` to the valve file `valve` on ideal sensors,
    ``"noise-matched"`` to it under the realistic sensors (``-v2``),
    ``"printed"`` (paper Tables 3-4), or a gain file path."""
    return _config.resolve_gains(gains, valve)


def default_params() -> dict[str, float]:
    """The default (nominal) plant parameters by name, in SI units; see :func:`parameter_info`."""
    return dict(_core.default_params())


def parameter_info() -> dict[str, dict[str, Any]]:
    """Per parameter: ``symbol``, ``unit``, ``default``, ``allowed`` range (as
    text, and as ``min`` and ``max``, both inclusive) and ``source``."""
    return {name: dict(entry) for name, entry in _core.parameter_info().items()}


class Simulation(NamedTuple):
    """Recorded trajectories (SI; ``command`` in valve units), per-cycle
    metrics and, for a run with a policy, why its episode ended early
    (``"lift_error"`` or ``"numerical_failure"`` with the ``failure`` message;
    None when it ran all its cycles)."""

    trajectory: dict[str, np.ndarray]
    cycles: list[dict[str, float | None]]
    termination: str | None = None
    failure: str | None = None


def simulate(
    baseline: str | None = None,
    scenario: Any = None,
    cycles: int | None = 2,
    params: ParamsArg = None,
    *,
    seed: int = 0,
    record_every: int = 1,
    policy: str | os.PathLike[str] | NativePolicy | None = None,
    **kwargs: Any,
) -> Simulation:
    """Runs an analytic controller, the environment's `baseline` (``"bif"``,
    ``"nobif"``, ``"pid"``, ``"bif+ilc"``, ``"none"``; default ``"bif"``),
    with no agent for `cycles` engine cycles (None: the
    scenario's episode length). `scenario`, `params` and the other
    keyword arguments (``engine_speed_rpm``, ``lift_mm``, ``randomize``, ``valve``,
    ``gains``, ``sensor_noise``, ``estimator``, ``seat_logic``, ``ilc_law``,
    ``integrator``, ``substeps``) are those of the environment, and default
    to those of :data:`DEFAULT_ENV_ID` (``-v3``, whose plant and controller
    are ``-v2``'s: realistic sensors, the model estimator, the seat logic,
    gains matched under that noise);
    ``simulate("bif", **fvvha_gym.VARIANTS["fvvha_gym/ValveLift-v1"])`` runs
    ``-v1``'s. A metric a cycle could not measure is None. The trajectory holds ``time``, ``lift``, ``velocity``,
    ``p_b``, ``p_c``, ``p_d``, ``spool``, ``reference``, ``command`` and
    ``baseline_command``, one sample every `record_every` ticks.

    With `policy` (a policy file or :class:`NativePolicy`), the policy acts on
    top of its baseline every ``decimation`` ticks, all in Rust with the GIL
    released, for one episode of seed `seed`, as the environment would run it:
    the task arguments are the policy's training ones
    (:meth:`NativePolicy.task_kwargs`), under those given here; the episode
    ends early if the lift error exceeds ``max_lift_error_mm``.

    ``controller=`` is the old name of `baseline` (and ``engine_speed``,
    ``lift``, ``max_lift_error`` those of the environment's arguments): it
    still works in fvvha-gym 0.2, with a ``DeprecationWarning``, and goes in 0.3."""
    given = {**({} if baseline is None else {"baseline": baseline}), **kwargs}
    kwargs = _config.current_names(given, _config.RENAMED_IN_SIMULATE)
    baseline = kwargs.pop("baseline", None)
    cycles = None if cycles is None else _config.integer("cycles", cycles)
    if policy is None:
        setup = {key: value for key, value in VARIANTS[DEFAULT_ENV_ID].items() if key != "residual_scale"}
        given = {"baseline": baseline, "scenario": scenario, "params": params}
        config = _config.build_config(**{**setup, **{k: v for k, v in given.items() if v is not None}, **kwargs})
        native = None
    else:
        native = policy if isinstance(policy, NativePolicy) else NativePolicy(policy)
        task = {**native.task_kwargs(), **kwargs}
        trained_on = task.pop("baseline", "bif")
        if baseline is not None and baseline != trained_on:
            raise invalid_input(f"policy {native.name!r} acts on top of baseline {trained_on!r}, not baseline={baseline!r}", field="baseline", value=baseline, allowed=repr(trained_on))
        if params is not None:
            task["params"] = params
        config = _config.build_config(baseline=trained_on, **({} if scenario is None else {"scenario": scenario}), **task)
    out = _core.simulate(
        config,
        cycles,
        seed=_config.seed(seed),
        record_every=_config.integer("record_every", record_every),
        policy=None if native is None else native._core,
    )
    trajectory = cast("dict[str, np.ndarray]", dict(out["trajectory"]))
    return Simulation(trajectory=trajectory, cycles=out["cycles"], termination=out["termination"], failure=out["failure"])


#: The recorded signals of a simulation, in SI units.
TRAJECTORY_KEYS: tuple[str, ...] = tuple(_core.TRAJECTORY_KEYS)


def plant_rhs(state: Any, valve_opening: float, params: ParamsArg = None) -> np.ndarray:
    """The plant's right-hand side d(state)/dt (paper eqs. 1-11, 14-17, 22) at the
    valve opening `valve_opening` [normalized units, after the dead band].
    State: lift [m], velocity [m/s], P_B, P_C, P_D [Pa], LuGre bristle deflection [m]."""
    array = np.asarray(state, dtype=np.float64)
    if array.shape != (6,):
        raise invalid_input(f"state must have shape (6,), got {array.shape}", field="state", value=array.shape, allowed="shape (6,)")
    opening = _config.number("valve_opening", valve_opening)
    return _core.plant_rhs(array.tolist(), opening, _config.resolve_params(params))


__all__ = [
    "CYCLE_METRIC_NAMES",
    "DEFAULT_ENV_ID",
    "DEFAULT_FAILURE_PENALTY",
    "DEFAULT_RANDOMIZATION",
    "GainFileError",
    "InternalError",
    "RANDOMIZATION_V0",
    "RANDOMIZATION_V2",
    "RESIDUAL_SCALE_V2",
    "LANDING_WEIGHT_V3",
    "CLOSING_WEIGHT_V3",
    "LATE_CLOSING_COST_WEIGHT_V3",
    "VARIANTS",
    "RESIDUAL_SCALE_V1",
    "InvalidInputError",
    "InvalidParameterError",
    "NativePolicy",
    "NumericalFailureError",
    "ParameterFileError",
    "PolicyFileError",
    "Simulation",
    "SnapshotError",
    "TERMINATION_REASONS",
    "TerminationReason",
    "ValveLiftEnv",
    "ValveLiftVectorEnv",
    "default_params",
    "episode_steps",
    "gains",
    "parameter_info",
    "plant_rhs",
    "normalized_score",
    "reference_procedure",
    "reference_scores",
    "simulate",
    "valve_params",
]
