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
    profile, bif = oracle.score("case1-12mm", stored["profile"], None)
    assert profile.rms_mm == pytest.approx(stored["ideal_sensors"]["oracle"]["rms_mm"], rel=1e-12)
    assert bif.rms_mm == pytest.approx(stored["ideal_sensors"]["bif"]["rms_mm"], rel=1e-12)


@pytest.mark.slow
def test_the_id_sensor_scores_are_what_the_stored_profile_gives_when_run_again() -> None:
    stored = STORED["case1-12mm"]
    profile, bif = oracle.score("case1-12mm", stored["profile"], fvvha_gym.VARIANTS[oracle.ENV_ID]["sensor_noise"])
    assert profile.rms_mm == pytest.approx(stored["id_sensors"]["oracle"]["rms_mm"], rel=1e-12)
    assert bif.rms_mm == pytest.approx(stored["id_sensors"]["bif"]["rms_mm"], rel=1e-12)


def spec_violations(oracle_score: dict, bif_score: dict) -> list[str]:
    """What of the search's spec (against BIF's own cycles) a score breaks."""
    broken = []
    if oracle_score["landing_speed"] > bif_score["landing_speed"] + oracle.LANDING_SLACK:
        broken.append("landing")
    if oracle_score["late_closing_ms"] > bif_score["late_closing_ms"]:
        broken.append("late closing")
    return broken


def test_the_oracle_tracks_better_than_bif_and_keeps_the_spec_where_the_docs_say() -> None:
    # Searched on cycles 3-4, scored on cycles 4-6: on ideal sensors two
    # profiles break the spec in the later cycles; with the id's sensors two
    # land harder than BIF allows (docs/environments.md lists them).
    ideal = {name: spec_violations(e["oracle_ideal_sensors"], e["bif_ideal_sensors"]) for name, e in SCORES.items()}
    noisy = {name: spec_violations(e["oracle"], e["bif"]) for name, e in SCORES.items()}
    assert {name: v for name, v in ideal.items() if v} == {"case1-5mm": ["landing"], "moving-mass+20%": ["late closing"]}
    assert {name: v for name, v in noisy.items() if v} == {"case1-5mm": ["landing"], "friction-x1.5": ["landing"]}
    for name, entry in SCORES.items():
        assert entry["oracle"]["rms_mm"] < entry["bif"]["rms_mm"] and entry["oracle_ideal_sensors"]["rms_mm"] < entry["bif_ideal_sensors"]["rms_mm"], name


def test_twice_the_knots_changes_the_polished_objective_by_less_than_10_percent() -> None:
    checked = {name: entry["resolution"] for name, entry in STORED.items() if "resolution" in entry}
    assert set(checked) == {"case1-12mm", "case1-10mm", "case1-8mm", "case1-5mm", "case2"}
    for name, check in checked.items():
        single, doubled = (check[key]["search"] for key in ("polished", "doubled_polished"))
        assert (single["knots"], doubled["knots"]) == (50, 101), name
        assert abs(doubled["best_objective"] - single["best_objective"]) < 0.1 * single["best_objective"], name
        # Both polishes start from the shipped profile's curve.
        assert single["convergence"][0][1] == pytest.approx(doubled["convergence"][0][1], rel=1e-9), name


def test_the_oracle_reaches_its_targets_at_1200_and_120_r_min() -> None:
    twelve, slow = SCORES["case1-12mm"], SCORES["case2"]
    assert twelve["oracle_ideal_sensors"]["rms_mm"] <= 0.25 * twelve["bif_ideal_sensors"]["rms_mm"]
    assert twelve["oracle"]["rms_mm"] <= 0.5 * twelve["bif"]["rms_mm"]
    assert slow["oracle"]["rms_mm"] <= 0.5 * slow["bif"]["rms_mm"]
    for entry in (twelve, slow):
        assert entry["oracle"]["late_closing_ms"] <= entry["bif"]["late_closing_ms"]


def test_the_whole_procedure_took_at_most_an_hour_on_two_cores() -> None:
    procedure = fvvha_gym.reference_procedure()
    assert procedure["workers"] == 2 and procedure["wall_time_s"] <= 3600.0


def test_a_short_staged_search_runs_and_improves_on_bif() -> None:
    settings = oracle.Settings(knots=6, coarse_knots=3, coarse_evaluations=24, max_evaluations=40, restarts=1, sigma0=0.1)
    stages = oracle.staged_search("case1-5mm", settings)
    coarse, fine = stages["coarse"], stages["fine"]
    _, bif = oracle.search("case1-5mm", settings, 6, 0)
    assert len(coarse.profile) == 3 and len(fine.profile) == 6 and fine.evaluations >= 20 and fine.restarts_at[0] == 1
    # The fine stage starts from the coarse stage's best profile, so it can only be as good or better.
    assert fine.best_objective <= coarse.best_objective <= oracle.objective(bif, bif)
    assert fine.convergence[-1][1] == pytest.approx(fine.best_objective, abs=1e-6)


def test_the_polish_never_ends_worse_than_it_starts() -> None:
    settings = oracle.Settings(polish_iterations=2)
    start = np.zeros(6)
    polished, bif = oracle.polish("case1-5mm", settings, start)
    assert polished.convergence[0][1] == pytest.approx(oracle.objective(bif, bif), abs=1e-6)
    assert polished.best_objective <= polished.convergence[0][1] and polished.evaluations >= 1 + 6 + 4
    assert all(-1.0 <= v <= 1.0 for v in polished.profile)


def test_a_resumed_run_keeps_the_earlier_stages_and_refuses_other_settings(tmp_path: Path) -> None:
    import json

    earlier = tmp_path / "earlier.json"
    earlier.write_text(json.dumps(fvvha_gym.scores._scores()))
    with pytest.raises(SystemExit, match="settings differ"):
        oracle.main(["--output", str(tmp_path / "out.json"), "--resume", str(earlier), "--knots", "20", "--scenarios", "case1-12mm"])
    out = tmp_path / "out.json"
    oracle.main(["--output", str(out), "--resume", str(earlier), "--scenarios", "case1-12mm", "--resolution-check", "--workers", "1"])
    resumed = json.loads(out.read_text())
    assert resumed["scenarios"]["case1-12mm"]["stages"] == STORED["case1-12mm"]["stages"]
    assert resumed["scenarios"]["case1-12mm"]["ideal_sensors"] == STORED["case1-12mm"]["ideal_sensors"]
    assert resumed["procedure"]["resumed"] and resumed["procedure"]["wall_time_s"] > fvvha_gym.reference_procedure()["wall_time_s"]


def test_resampling_keeps_the_piecewise_linear_curve() -> None:
    coarse = np.array([0.2, -0.4, 0.6])
    fine = oracle.resampled(coarse, 7)
    # Every other fine knot is a coarse one; those between lie on its segments.
    assert fine[1::2] == pytest.approx(coarse)
    assert fine[0::2] == pytest.approx([0.1, -0.1, 0.1, 0.3])
    assert oracle.resampled(fine, 3) == pytest.approx(coarse)


def test_the_environments_page_has_the_file_s_tables() -> None:
    page = (ROOT / "docs" / "environments.md").read_text()
    for table in oracle.markdown(fvvha_gym.scores._scores()).split("\n\n"):
        assert table in page
