"""Reference scores and normalized scores: the shipped file's scores are what
its profiles give when run again, the oracle reaches its targets, and the
API refuses what it has no score for."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import fvvha_gym

from agents import oracle

ROOT = Path(__file__).resolve().parent.parent

SCORES = fvvha_gym.reference_scores()
STORED = fvvha_gym.scores._scores()["scenarios"]


def test_every_scenario_with_a_fixed_optimum_has_a_score_and_its_procedure() -> None:
    assert set(SCORES) == set(oracle.SCENARIOS)
    procedure = fvvha_gym.reference_procedure()
    assert procedure["command"] == "python -m agents.oracle" and procedure["wall_time_s"] > 0.0
    assert procedure["settings"]["knots"] >= 50 and procedure["score"]["seeds"] == list(oracle.SCORE_SEEDS)
    for name, entry in SCORES.items():
        assert entry["kwargs"] == json_kwargs(oracle.SCENARIOS[name])
        for score in (entry["bif"], entry["oracle"], entry["bif_ideal_sensors"], entry["oracle_ideal_sensors"]):
            assert all(math.isfinite(score[key]) for key in ("rms_mm", "max_error_mm", "landing_speed", "late_closing_ms", "bounce_mm"))


def json_kwargs(kwargs: dict) -> dict:
    """`kwargs` as JSON stores it (tuples as lists)."""
    import json

    return json.loads(json.dumps(kwargs))


def test_normalized_scores_are_0_at_bif_and_100_at_the_oracle() -> None:
    for name, entry in SCORES.items():
        assert fvvha_gym.normalized_score(name, entry["bif"]["rms_mm"]) == pytest.approx(0.0, abs=1e-9)
        assert fvvha_gym.normalized_score(name, entry["oracle"]["rms_mm"]) == pytest.approx(100.0)
    assert fvvha_gym.normalized_score("case1-12mm", np.float32(0.2)) == fvvha_gym.normalized_score("case1-12mm", float(np.float32(0.2)))
    assert fvvha_gym.reference_scores("fvvha_gym/ValveLiftRandomized-v2") == SCORES


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: fvvha_gym.normalized_score("case3", 0.5), "scenario"),
        (lambda: fvvha_gym.normalized_score("case1-12mm", -1.0), "rms_mm"),
        (lambda: fvvha_gym.normalized_score("case1-12mm", float("nan")), "rms_mm"),
        (lambda: fvvha_gym.normalized_score("case1-12mm", "0.3"), "rms_mm"),
        (lambda: fvvha_gym.reference_scores("fvvha_gym/ValveLift-v1"), "env_id"),
    ],
)
def test_what_has_no_score_is_refused_by_name(call, field: str) -> None:
    with pytest.raises(fvvha_gym.InvalidInputError) as raised:
        call()
    assert raised.value.field == field


def test_the_stored_profile_and_bif_give_the_stored_ideal_sensor_scores_when_run_again() -> None:
    # Ideal sensors are deterministic: the same profile gives the same cycles.
    stored = STORED["case1-12mm"]
    profile, bif = oracle.score("case1-12mm", stored["search"]["profile"], None)
    assert profile.rms_mm == pytest.approx(stored["ideal_sensors"]["oracle"]["rms_mm"], rel=1e-12)
    assert bif.rms_mm == pytest.approx(stored["ideal_sensors"]["bif"]["rms_mm"], rel=1e-12)


@pytest.mark.slow
def test_the_id_sensor_scores_are_what_the_stored_profile_gives_when_run_again() -> None:
    stored = STORED["case1-12mm"]
    profile, bif = oracle.score("case1-12mm", stored["search"]["profile"], fvvha_gym.VARIANTS[oracle.ENV_ID]["sensor_noise"])
    assert profile.rms_mm == pytest.approx(stored["id_sensors"]["oracle"]["rms_mm"], rel=1e-12)
    assert bif.rms_mm == pytest.approx(stored["id_sensors"]["bif"]["rms_mm"], rel=1e-12)


def test_the_oracle_meets_the_spec_against_bif_where_it_was_searched() -> None:
    for name, entry in SCORES.items():
        b, o = entry["bif_ideal_sensors"], entry["oracle_ideal_sensors"]
        assert o["rms_mm"] < b["rms_mm"], name
        assert o["landing_speed"] <= b["landing_speed"] + oracle.LANDING_SLACK + 1e-9, name
        assert o["late_closing_ms"] <= b["late_closing_ms"] + 1e-9, name


def test_doubling_the_knots_changes_the_rms_by_less_than_10_percent() -> None:
    checked = [name for name, entry in STORED.items() if "doubled_knots" in entry]
    assert "case1-12mm" in checked
    for name in checked:
        entry = STORED[name]
        single, doubled = entry["ideal_sensors"]["oracle"]["rms_mm"], entry["doubled_knots"]["ideal_sensors_rms_mm"]
        assert abs(doubled - single) < 0.1 * single, (name, single, doubled)


def test_a_short_search_runs_and_improves_on_bif() -> None:
    found, bif = oracle.search("case1-5mm", oracle.Settings(knots=6, max_evaluations=40, restarts=1, sigma0=0.1))
    assert found.evaluations >= 20 and len(found.profile) == 6 and found.restarts_at[0] == 0
    assert found.best_objective <= oracle.objective(bif, bif) and found.convergence[-1][1] == pytest.approx(found.best_objective, abs=1e-6)


def test_the_environments_page_has_the_file_s_tables() -> None:
    page = (ROOT / "docs" / "environments.md").read_text()
    assert oracle.markdown(fvvha_gym.scores._scores()) in page
