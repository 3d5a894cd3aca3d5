"""The valve-event spec as a constraint: a Lagrange multiplier on the
environments' cost, adapted during training on top of stable-baselines3.

The environments put a per-step constraint cost in ``info["cost"]``
(Safety-Gymnasium's convention): the landing speed's excess over
``landing_speed_limit`` (0.3 m/s by default), in m/s, plus on ``-v3`` the
late closing's excess over ``late_closing_limit_deg`` times
``late_closing_cost_weight``. The constrained problem is

    maximize E[return]  subject to  E[cost per engine cycle] <= budget,

and its Lagrangian relaxation trains on ``reward - multiplier * cost`` while
the multiplier follows the constraint's violation by gradient ascent:

    multiplier <- min(max_multiplier, max(0, multiplier + learning_rate * (cost per cycle - budget)))

every ``update_every`` environment steps, with the cost per cycle measured
over those steps. :class:`CostPenalty` applies the multiplier to the rewards
the algorithm sees (inside ``VecNormalize``, outside ``VecMonitor``, so the
recorded episode returns stay the environment's own); :class:`AdaptMultiplier`
updates it. Off-policy transitions keep the penalty they were collected with:
the multiplier acts with the lag of the replay buffer.

The budget must be one the baseline can meet, and the multiplier bounded: a
landing-only cost with a budget below BIF's own (0.1 m/s per cycle against
BIF's 0.15 at 12 mm) drove the multiplier without bound, until never landing
(hovering above the seat for the rest of the cycle) was the cheapest policy.
With late closing in the cost a hover costs more, not less, and
``max_multiplier`` caps the cost's weight.

A constraint on the whole cost lets one part pay for another: with a
multiplier of 90 on ``-v3``'s cost, a ms of late closing cost the agent 6.5
on top of the reward's closing term, and it closed early by slamming the
valve onto its seat (0.56-1.11 m/s). ``part`` bounds one part alone: the
landing, with late closing left to the reward's closing term. Capped, the
multiplier cannot make a hover pay: at ``max_multiplier`` = 100 a landing
with BIF's excess (0.15 m/s) costs 15, a hover through the rest of a 1200
r/min cycle 270 in closing term.

A configuration may bound several parts, each with its own budget and
multiplier (a list of constraints, as Safety-Gymnasium's multi-constraint
tasks): bounded apart, neither part can pay for the other.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from .errors import AgentError


#: What a constraint can bound: the environments' cost, or one of its parts.
COST_PARTS = ("cost", "cost_landing", "cost_late_closing")


@dataclass
class Constraint:
    """The constraint of a configuration (``constraint`` in
    ``agents/configs.yml``) and the multiplier's state."""

    #: Allowed mean cost per engine cycle (the landing part in m/s of excess over the limit).
    budget: float = 0.05
    #: Step size of the multiplier's ascent [reward per (m/s) per (m/s over budget)].
    learning_rate: float = 500.0
    #: Environment steps between updates of the multiplier.
    update_every: int = 10_000
    #: The multiplier's value [reward per m/s of landing cost]: the initial
    #: one, then the last one saved (what a resumed run continues from).
    multiplier: float = 0.0
    #: The largest multiplier (None: unbounded, as the ``-v2`` agents trained).
    max_multiplier: float | None = None
    #: The cost the constraint bounds: ``info[part]``, the whole cost
    #: (``"cost"``) or one of its parts (``"cost_landing"``, ``"cost_late_closing"``).
    part: str = "cost"

    @classmethod
    def from_mapping(cls, table: Any, source: str) -> Constraint:
        if not isinstance(table, Mapping):
            raise AgentError(f"{source}: constraint must be a mapping with keys {', '.join(cls.__dataclass_fields__)}")
        unknown = sorted(set(table) - set(cls.__dataclass_fields__))
        if unknown:
            raise AgentError(f"{source}: constraint has unknown key(s) {', '.join(unknown)}; allowed: {', '.join(cls.__dataclass_fields__)}")
        constraint = cls(**table)
        constraint.check(source)
        return constraint

    def check(self, source: str) -> None:
        for name in ("budget", "learning_rate", "multiplier"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise AgentError(f"{source}: constraint.{name} must be a finite number >= 0, got {value!r}")
        bound = self.max_multiplier
        if bound is not None and (isinstance(bound, bool) or not isinstance(bound, (int, float)) or not math.isfinite(bound) or bound < 0):
            raise AgentError(f"{source}: constraint.max_multiplier must be None or a finite number >= 0, got {bound!r}")
        if self.part not in COST_PARTS:
            raise AgentError(f"{source}: constraint.part must be one of {', '.join(COST_PARTS)}, got {self.part!r}")
        if isinstance(self.update_every, bool) or not isinstance(self.update_every, int) or self.update_every < 1:
            raise AgentError(f"{source}: constraint.update_every must be a positive integer, got {self.update_every!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def constraints_from(value: Any, source: str) -> list[dict[str, Any]]:
    """The validated constraints of a configuration's ``constraint`` entry:
    one mapping, or a list of mappings that bound different parts."""
    tables = list(value) if isinstance(value, (list, tuple)) else [value]
    if not tables:
        raise AgentError(f"{source}: constraint must be a mapping or a non-empty list of mappings")
    constraints = [Constraint.from_mapping(table, f"{source}: constraint {i}" if len(tables) > 1 else source).to_dict() for i, table in enumerate(tables)]
    parts = [c["part"] for c in constraints]
    if len(set(parts)) < len(parts) or ("cost" in parts and len(parts) > 1):
        raise AgentError(f"{source}: constraint parts must differ and the whole cost cannot be bounded beside a part of it, got {', '.join(parts)}")
    return constraints


def recorded_constraints(recorded: dict[str, Any] | list[dict[str, Any]] | None) -> list[dict[str, Any]]:
    """A run record's constraints (the record keeps one as a mapping), as the
    dicts themselves: multipliers written into them are saved with the record."""
    if recorded is None:
        return []
    return [recorded] if isinstance(recorded, dict) else list(recorded)


class CostPenalty(VecEnvWrapper):
    """Rewards minus ``multiplier * info[part]`` per copy."""

    def __init__(self, venv: VecEnv, multiplier: float, part: str = "cost") -> None:
        super().__init__(venv)
        self.multiplier, self.part = float(multiplier), part

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        if self.multiplier:
            costs = np.array([info.get(self.part, 0.0) for info in infos], dtype=rewards.dtype)
            rewards = rewards - self.multiplier * costs
        return obs, rewards, dones, infos


class AdaptMultiplier(BaseCallback):
    """Updates `penalty`'s multiplier from the cost per cycle measured in
    training, and logs both (``constraint/*`` in TensorBoard). `recorded` is
    the run record's constraint: its ``multiplier`` follows, so that the
    record saved with a model holds the multiplier to resume with."""

    def __init__(self, penalty: CostPenalty, recorded: dict[str, Any]) -> None:
        super().__init__()
        self.penalty, self.recorded = penalty, recorded
        self.constraint = Constraint(**recorded)
        self.cost = 0.0
        self.cycles = 0
        self.since_update = 0

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        self.cost += sum(float(info.get(self.constraint.part, 0.0)) for info in infos)
        self.cycles += sum("cycle" in info for info in infos)
        self.since_update += len(infos)
        if self.since_update >= self.constraint.update_every and self.cycles > 0:
            per_cycle = self.cost / self.cycles
            c = self.constraint
            c.multiplier = max(0.0, c.multiplier + c.learning_rate * (per_cycle - c.budget))
            if c.max_multiplier is not None:
                c.multiplier = min(c.multiplier, c.max_multiplier)
            self.penalty.multiplier = self.recorded["multiplier"] = c.multiplier
            # One constraint logs as before; several, each under its part.
            prefix = "constraint" if c.part == "cost" else f"constraint/{c.part}"
            self.logger.record(f"{prefix}/cost_per_cycle", per_cycle)
            self.logger.record(f"{prefix}/multiplier", c.multiplier)
            self.cost, self.cycles, self.since_update = 0.0, 0, 0
        return True
