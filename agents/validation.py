"""Checkpoint selection on a validation set, with the landing bound applied.

Every ``eval_freq`` steps of training, the current policy runs the same
validation episodes (the same seeds each round, so that rounds compare like
with like): the run's own training distribution of scenarios, true plants
and sensors (steady and random scenarios over :data:`STEADY_CYCLES` cycles,
the first not scored), from the run's validation seed stream, apart from
the training episodes and from every evaluation set. A round is *admissible*
when the mean of each episode's hardest landing is within the landing bound
and the mean of each episode's worst late closing is within BIF's on the
same episodes (measured once, before the first round) plus
:data:`LATE_CLOSING_SLACK_MS`: a policy that lands softly by hovering above
the seat is never selected. The selected model (``best/``) is the admissible
round with the fewest failed episodes, then the lowest mean RMS lift error.
While no round is admissible, the round closest to admissible is kept (the
least late closing beyond the bound, then the softest landings), and
``best/selection.json`` says it is not admissible.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from fvvha_gym.agents import MODEL_FILE, NORMALIZATION_FILE, SELECTED_FOLDER, SELECTION_FILE, shipped_model_file
from fvvha_gym.policy import EPISODE_KEYS, training_kwargs

from .config import model_path_of
from .evaluation import STEADY_CYCLES, Controller, Group, run_group

#: Bound on the mean hardest landing of an admissible checkpoint [m/s].
DEFAULT_LANDING_BOUND = 0.5
#: Every validation round of a run, beside its selection.
HISTORY_FILE = "validation.json"
#: How much later than BIF an admissible checkpoint may close, on the mean
#: of the episodes' worst late closing [ms].
LATE_CLOSING_SLACK_MS = 1.0


@dataclass(frozen=True)
class Round:
    """One validation round's scores."""

    num_timesteps: int
    rms_error_mm: float
    hardest_landing_m_s: float
    failures: int
    episodes: int
    admissible: bool
    #: The mean of the episodes' worst late closing, and its bound [ms]
    #: (NaN in rounds recorded before late closing was scored).
    late_closing_ms: float = math.nan
    late_closing_bound_ms: float = math.nan

    def late_closing_excess_ms(self) -> float:
        excess = self.late_closing_ms - self.late_closing_bound_ms
        return max(0.0, excess) if math.isfinite(excess) else 0.0

    def rank(self) -> tuple[Any, ...]:
        """Smaller is better: admissible first, then fewer failures and lower RMS;
        inadmissible rounds by their late closing beyond the bound, then their landings."""
        if self.admissible:
            return (0, self.failures, self.rms_error_mm)
        return (1, self.late_closing_excess_ms(), self.hardest_landing_m_s, self.failures, self.rms_error_mm)


def validation_group(env_id: str, env_kwargs: dict[str, Any], seeds: list[int]) -> tuple[dict[str, Any], Group]:
    """The controller arguments and the validation episodes of a run: its
    scenario, randomization and sensors, `seeds`."""
    kwargs = training_kwargs(env_id, env_kwargs)
    controller = {k: v for k, v in kwargs.items() if k not in EPISODE_KEYS}
    episode = {k: v for k, v in kwargs.items() if k in EPISODE_KEYS and k != "cycles"}
    if episode.get("scenario", "steady") in ("steady", "random"):
        episode["cycles"] = STEADY_CYCLES
    return controller, Group("validation", "validation", episode, tuple(seeds))


def _mean(values: Any) -> float:
    array = np.asarray(values, dtype=float)
    return float(np.nanmean(array)) if np.isfinite(array).any() else math.inf


def late_closing_bound(results: list[Any]) -> float:
    """The late-closing bound of a run from BIF's results on its validation
    episodes: their mean worst late closing plus the slack [ms]."""
    return _mean([r.late_closing_ms for r in results]) + LATE_CLOSING_SLACK_MS


def score_round(results: list[Any], num_timesteps: int, landing_bound: float, late_closing_bound_ms: float = math.inf) -> Round:
    hardest = _mean([r.seating_velocity_m_s for r in results])
    late = _mean([r.late_closing_ms for r in results])
    admissible = hardest <= landing_bound and late <= late_closing_bound_ms
    failures = int(sum(r.failed for r in results))
    return Round(num_timesteps, _mean([r.rms_error_mm for r in results]), hardest, failures, len(results), bool(admissible), late, late_closing_bound_ms)


class SelectOnValidation(BaseCallback):
    """Runs a validation round every `every` calls and keeps the best round's
    model and normalization statistics in ``<run>/best``."""

    def __init__(self, folder: Path, env_id: str, env_kwargs: dict[str, Any], seeds: list[int], every: int, landing_bound: float) -> None:
        super().__init__()
        self.folder = folder / SELECTED_FOLDER
        self.controller_kwargs, self.group = validation_group(env_id, env_kwargs, seeds)
        self.every, self.landing_bound = every, landing_bound
        self.history: list[Round] = self._read_history()
        self.late_closing_bound_ms: float | None = None
        self.best: Round | None = min(self.history, key=Round.rank, default=None) if self._selected_exists() else None

    def _read_history(self) -> list[Round]:
        path = self.folder / HISTORY_FILE
        if not path.is_file():
            return []
        return [Round(**r) for r in json.loads(path.read_text())["rounds"]]

    def _selected_exists(self) -> bool:
        return (self.folder / MODEL_FILE).is_file()

    def act(self, obs: np.ndarray) -> np.ndarray:
        normalization = self.model.get_vec_normalize_env()
        normalized = obs if normalization is None else normalization.normalize_obs(obs)
        action, _ = self.model.predict(normalized, deterministic=True)
        return action

    def _on_step(self) -> bool:
        if self.n_calls % self.every == 0:
            self.validate()
        return True

    def validate(self) -> Round:
        if self.late_closing_bound_ms is None:
            # BIF: the baseline under a zero action (no residual, the gains as they are).
            action_shape = self.model.action_space.shape or ()
            baseline = Controller("baseline", self.controller_kwargs, lambda obs: np.zeros((len(obs), *action_shape), np.float32))
            self.late_closing_bound_ms = late_closing_bound(run_group(baseline, self.group)[0])
        controller = Controller("validation", self.controller_kwargs, self.act)
        results, _ = run_group(controller, self.group)
        scored = score_round(results, int(self.model.num_timesteps), self.landing_bound, self.late_closing_bound_ms)
        self.history.append(scored)
        self.logger.record("validation/rms_error_mm", scored.rms_error_mm)
        self.logger.record("validation/hardest_landing_m_s", scored.hardest_landing_m_s)
        self.logger.record("validation/late_closing_ms", scored.late_closing_ms)
        self.logger.record("validation/failures", scored.failures)
        self.folder.mkdir(parents=True, exist_ok=True)
        if self.best is None or scored.rank() < self.best.rank():
            self.best = scored
            self.model.save(self.folder / MODEL_FILE)
            normalization = self.model.get_vec_normalize_env()
            if normalization is not None:
                normalization.save(str(self.folder / NORMALIZATION_FILE))
            selection = {**asdict(scored), "landing_bound_m_s": self.landing_bound, "validation_seeds": list(self.group.seeds)}
            (self.folder / SELECTION_FILE).write_text(json.dumps(selection, indent=2) + "\n")
        history = {"landing_bound_m_s": self.landing_bound, "rounds": [asdict(r) for r in self.history]}
        (self.folder / HISTORY_FILE).write_text(json.dumps(history, indent=2) + "\n")
        return scored


def shipped_model(path: Path) -> Path:
    """The model file a run folder ships (:func:`fvvha_gym.agents.shipped_model_file`);
    a model file is itself; either must exist."""
    path = Path(path)
    return model_path_of(shipped_model_file(path) if path.is_dir() else path)
