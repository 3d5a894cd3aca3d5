"""Reference scores and normalized scores, as D4RL's ``get_normalized_score``:
per steady scenario, BIF's RMS lift error is 0 and the oracle's is 100.

The oracle is the best *fixed* residual profile over the engine cycle on top
of BIF, found by CMA-ES on the true plant with ideal sensors under the
valve-event spec (landing no harder than BIF's + 0.05 m/s, closing no later
than BIF's), then scored on the id's own sensors over three noise seeds; the
procedure (``python -m agents.oracle``), its settings and its wall time are
in the file. Transient cases and random plants have no fixed optimum and no
reference score.
"""

from __future__ import annotations

import json
import math
import numbers
from functools import cache
from importlib import resources
from typing import Any

from ._errors import invalid_input

#: The package's reference scores, written by ``python -m agents.oracle``.
SCORES_FILE = "reference_scores.json"


@cache
def _scores() -> dict[str, Any]:
    return json.loads(resources.files(__package__).joinpath(SCORES_FILE).read_text())


def _version(env_id: str) -> str:
    return env_id.rsplit("-", 1)[-1]


def reference_scores(env_id: str | None = None) -> dict[str, dict[str, Any]]:
    """Per scenario name: its environment arguments (``kwargs``) and BIF's and
    the oracle's scores (``bif``, ``oracle``) with the id's sensors, and with
    ideal ones (``bif_ideal_sensors``, ``oracle_ideal_sensors``). A score
    holds the mean RMS lift error over the scored cycles (``rms_mm``) and the
    worst of the spec's measures over them (``max_error_mm``,
    ``landing_speed`` [m/s], ``late_closing_ms``, ``late_closing_deg``,
    ``bounce_mm``) with the share of cycles meeting the spec
    (``spec_met_share``). `env_id` (default :data:`fvvha_gym.DEFAULT_ENV_ID`)
    must be of a version with these plant and sensors (``-v2``, ``-v3``)."""
    from . import DEFAULT_ENV_ID

    env_id = DEFAULT_ENV_ID if env_id is None else env_id
    data = _scores()
    if _version(env_id) not in data["versions"]:
        allowed = ", ".join(f"-{v}" for v in data["versions"])
        raise invalid_input(f"no reference scores for {env_id!r}: they hold for the ids of {allowed}", field="env_id", value=env_id, allowed=f"an id of {allowed}")
    return {
        name: {
            "kwargs": entry["kwargs"],
            "bif": entry["id_sensors"]["bif"],
            "oracle": entry["id_sensors"]["oracle"],
            "bif_ideal_sensors": entry["ideal_sensors"]["bif"],
            "oracle_ideal_sensors": entry["ideal_sensors"]["oracle"],
        }
        for name, entry in data["scenarios"].items()
    }


def reference_procedure() -> dict[str, Any]:
    """How the reference scores were computed: the command, the search's
    settings, the cycles scored, the wall time and the package version."""
    return dict(_scores()["procedure"])


def normalized_score(scenario: str, rms_mm: float, env_id: str | None = None) -> float:
    """``100 * (BIF's RMS - rms_mm) / (BIF's RMS - the oracle's RMS)`` on
    `scenario` (a name of :func:`reference_scores`) with the sensors of
    `env_id`: 0 is BIF, 100 the oracle, negative worse than BIF. RMS in mm,
    over settled cycles (the oracle's are those after three warm-up cycles).
    The RMS alone: a controller must also meet the spec (see ``spec_met``)."""
    scores = reference_scores(env_id)
    if scenario not in scores:
        raise invalid_input(f"no reference score for scenario {scenario!r}", field="scenario", value=scenario, allowed=", ".join(scores))
    if isinstance(rms_mm, bool) or not isinstance(rms_mm, numbers.Real) or not math.isfinite(rms_mm) or rms_mm < 0.0:
        raise invalid_input(f"rms_mm must be a finite number >= 0, got {rms_mm!r}", field="rms_mm", value=rms_mm, allowed="finite, >= 0 mm")
    bif, oracle = scores[scenario]["bif"]["rms_mm"], scores[scenario]["oracle"]["rms_mm"]
    return 100.0 * (bif - float(rms_mm)) / (bif - oracle)
