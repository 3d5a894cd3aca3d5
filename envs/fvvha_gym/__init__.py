"""fvvha_gym: Gymnasium environments of the fully variable valve hydraulic
actuator (FVVHA), simulated at its 50 kHz control rate in Rust.

``import fvvha_gym`` registers the ids below; ``gymnasium.make("fvvha_gym/ValveLift-v0")``
gives the single environment and ``gymnasium.make_vec(..., num_envs=64)`` the
Rust-batched vector environment.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import gymnasium
import numpy as np

from . import _config, _core
from ._config import DEFAULT_RANDOMIZATION, ParamsArg, episode_steps
from ._core import InvalidInputError, InvalidParameterError, NumericalFailureError, ParameterFileError
from .env import CYCLE_METRIC_NAMES, ValveLiftEnv
from .vector import ValveLiftVectorEnv

__version__ = "0.1.0"

#: Registered ids and their keyword arguments.
VARIANTS: dict[str, dict[str, Any]] = {
    "fvvha_gym/ValveLift-v0": {},
    "fvvha_gym/ValveLiftGains-v0": {"action_mode": "gains"},
    "fvvha_gym/ValveLiftResidualGains-v0": {"action_mode": "residual+gains"},
    "fvvha_gym/ValveLiftRandom-v0": {"scenario": "random"},
    "fvvha_gym/ValveLiftRandomized-v0": {"scenario": "random", "randomize": DEFAULT_RANDOMIZATION},
    "fvvha_gym/ValveLiftGainsRandomized-v0": {
        "action_mode": "gains",
        "scenario": "random",
        "randomize": DEFAULT_RANDOMIZATION,
    },
    "fvvha_gym/ValveLiftTransientLift-v0": {"scenario": "transient-lift"},
    "fvvha_gym/ValveLiftTransientSpeed-v0": {"scenario": "transient-speed"},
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


def default_params() -> dict[str, float]:
    """The default (nominal) plant parameters by name, in SI units; see :func:`parameter_info`."""
    return dict(_core.default_params())


def parameter_info() -> dict[str, dict[str, Any]]:
    """Per parameter: ``symbol``, ``unit``, ``default``, ``allowed`` range and ``source``."""
    return dict(_core.parameter_info())


class Simulation(NamedTuple):
    """Recorded trajectories (SI; ``command`` in valve units) and per-cycle metrics."""

    trajectory: dict[str, np.ndarray]
    cycles: list[dict[str, float]]


def simulate(
    controller: str = "bif",
    scenario: Any = "steady",
    cycles: int = 2,
    params: ParamsArg = None,
    *,
    seed: int = 0,
    record_every: int = 1,
    **kwargs: Any,
) -> Simulation:
    """Runs an analytic controller (``"bif"``, ``"nobif"``, ``"pid"``, ``"none"``)
    with no agent for `cycles` engine cycles. `scenario`, `params` and the other
    keyword arguments (``engine_speed``, ``lift``, ``randomize``,
    ``sensor_noise``, ``integrator``, ``substeps``) are those of the
    environment. The trajectory holds ``time``, ``lift``, ``velocity``,
    ``p_b``, ``p_c``, ``p_d``, ``spool``, ``reference``, ``command`` and
    ``baseline_command``, one sample every `record_every` ticks."""
    config = _config.build_config(baseline=controller, scenario=scenario, params=params, **kwargs)
    out = _core.simulate(
        _config.to_json(config),
        _config._integer("cycles", cycles),
        seed=_config._integer("seed", seed, minimum=0),
        record_every=_config._integer("record_every", record_every),
    )
    cycle_rows = out.pop("cycles")
    return Simulation(trajectory=dict(out), cycles=[dict(row) for row in cycle_rows])


def plant_rhs(state: Any, valve_opening: float, params: ParamsArg = None) -> np.ndarray:
    """The plant's right-hand side d(state)/dt (paper eqs. 1-11, 14-17, 22) at the
    valve opening `valve_opening` [normalized units, after the dead band].
    State: lift [m], velocity [m/s], P_B, P_C, P_D [Pa], LuGre bristle deflection [m]."""
    array = np.asarray(state, dtype=np.float64)
    if array.shape != (6,):
        raise ValueError(f"state must have shape (6,), got {array.shape}")
    opening = _config._number("valve_opening", valve_opening)
    return _core.plant_rhs(array.tolist(), opening, _config.resolve_params(params))


__all__ = [
    "CYCLE_METRIC_NAMES",
    "DEFAULT_RANDOMIZATION",
    "VARIANTS",
    "InvalidInputError",
    "InvalidParameterError",
    "NumericalFailureError",
    "ParameterFileError",
    "Simulation",
    "ValveLiftEnv",
    "ValveLiftVectorEnv",
    "default_params",
    "episode_steps",
    "parameter_info",
    "plant_rhs",
    "simulate",
]
