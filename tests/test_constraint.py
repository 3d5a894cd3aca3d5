"""The landing constraint of the agents (Lagrange multiplier on ``info["cost"]``),
the seed streams of a run, checkpoint selection on validation, and the
``mismatch`` evaluation set."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import fvvha_gym
import pytest
from stable_baselines3.common.logger import configure

from agents import evaluation
from agents.config import load_configs, make_env
from agents.constraint import COST_PARTS, AdaptMultiplier, Constraint, CostPenalty, constraints_from
from agents.errors import AgentError
from agents.evaluation import EpisodeResult
from agents.train import RESUME_STREAM, TRAIN_STREAM, VALIDATION_STREAM, stream_seed, train
from agents.validation import Round, SelectOnValidation, score_round, shipped_model

ROOT = Path(__file__).resolve().parent.parent
ID = "fvvha_gym/ValveLift-v2"


@pytest.mark.parametrize(
    ("table", "named"),
    [
        ({"budget": -0.1}, "constraint.budget"),
        ({"learning_rate": float("inf")}, "constraint.learning_rate"),
        ({"multiplier": "10"}, "constraint.multiplier"),
        ({"update_every": 0}, "constraint.update_every"),
        ({"budgte": 0.1}, "budgte"),
        ({"part": "cost_bounce"}, "constraint.part"),
    ],
)
def test_a_bad_constraint_is_refused_by_name(table: dict[str, object], named: str) -> None:
    with pytest.raises(AgentError, match=named.replace(".", r"\.")):
        Constraint.from_mapping(table, "test")


def test_several_constraints_must_bound_different_parts() -> None:
    landing, closing = {"part": "cost_landing"}, {"part": "cost_late_closing"}
    assert [c["part"] for c in constraints_from([landing, closing], "test")] == ["cost_landing", "cost_late_closing"]
    assert constraints_from(landing, "test") == [Constraint(part="cost_landing").to_dict()]
    for tables in ([landing, landing], [{"part": "cost"}, closing], []):
        with pytest.raises(AgentError, match="constraint"):
            constraints_from(tables, "test")
    with pytest.raises(AgentError, match=r"constraint 1: constraint\.budget"):
        constraints_from([landing, {**closing, "budget": -1.0}], "test")


def test_a_configuration_with_several_constraints_takes_no_constraint_override(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "agents.train", "--config", "residual-v3-parts", "--timesteps", "100", "--no-progress", "--output", str(tmp_path / "run"), "--constraint", "budget=1"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2 and "--constraint overrides one constraint" in done.stderr, done.stderr


def test_each_constraint_adapts_its_own_multiplier_on_its_part() -> None:
    recorded = [Constraint(part=part, budget=0.0, learning_rate=10.0, update_every=2).to_dict() for part in ("cost_landing", "cost_late_closing")]
    penalties = [SimpleNamespace(multiplier=0.0) for _ in recorded]
    callbacks = [AdaptMultiplier(p, c) for p, c in zip(penalties, recorded)]  # type: ignore[arg-type]
    for callback in callbacks:
        callback.model = SimpleNamespace(logger=configure(None, []), num_timesteps=0)  # type: ignore[assignment]
        callback.locals = {"infos": [{"cost": 5.05, "cost_landing": 0.05, "cost_late_closing": 5.0, "cycle": {}}] * 2}
        callback._on_step()
    # Each multiplier ascends on its own part's cost per cycle, not the other's.
    assert [p.multiplier for p in penalties] == [c["multiplier"] for c in recorded] == [pytest.approx(0.5), pytest.approx(50.0)]


def penalized_rollout(env_id: str, part: str) -> dict[str, float]:
    """700 steps of BIF on two copies, with and without a penalty of 40 on
    ``info[part]``: each shaped reward is the plain one minus that, the
    infos are the same. Returns each cost key summed over the run."""
    kwargs = {"landing_speed_limit": 0.0, "cycles": 3}
    plain, penalized = (make_env(env_id, kwargs, 2, seed=5) for _ in range(2))
    penalized = CostPenalty(penalized, multiplier=40.0, part=part)
    plain.reset(), penalized.reset()
    sums = dict.fromkeys(COST_PARTS, 0.0)
    for _ in range(700):
        actions = np.zeros((2, 1), np.float32)
        _, reward, _, infos = plain.step(actions)
        _, shaped, _, shaped_infos = penalized.step(actions)
        cost = np.array([info[part] for info in infos], dtype=np.float32)
        np.testing.assert_allclose(shaped, reward - 40.0 * cost, rtol=1e-6)
        assert [i[part] for i in shaped_infos] == list(cost)
        for key in sums:
            sums[key] += sum(info.get(key, 0.0) for info in infos)
    return sums


def test_the_penalty_subtracts_the_multiplier_times_the_cost() -> None:
    assert penalized_rollout(ID, "cost")["cost"] > 0, "a limit of 0 makes every landing cost"


def test_the_multiplier_ascends_on_the_violation_and_stays_non_negative() -> None:
    recorded = Constraint(budget=0.1, learning_rate=100.0, update_every=4, multiplier=5.0).to_dict()
    penalty = SimpleNamespace(multiplier=5.0)
    callback = AdaptMultiplier(penalty, recorded)  # type: ignore[arg-type]
    callback.model = SimpleNamespace(logger=configure(None, []), num_timesteps=0)  # type: ignore[assignment]

    def vector_step(costs: list[float], cycles: int) -> None:
        callback.locals = {"infos": [{"cost": c, **({"cycle": {}} if i < cycles else {})} for i, c in enumerate(costs)]}
        callback._on_step()

    vector_step([0.3, 0.1], cycles=1)
    assert penalty.multiplier == 5.0, "no update before update_every steps"
    vector_step([0.0, 0.0], cycles=1)
    # 0.4 m/s of cost over 2 cycles: 0.2 per cycle, 0.1 over the budget.
    assert penalty.multiplier == pytest.approx(5.0 + 100.0 * 0.1) and recorded["multiplier"] == penalty.multiplier
    vector_step([0.0, 0.0], cycles=2)
    vector_step([0.0, 0.0], cycles=2)
    assert penalty.multiplier == pytest.approx(15.0 - 100.0 * 0.1)
    for _ in range(10):
        vector_step([0.0, 0.0], cycles=2)
    assert penalty.multiplier == 0.0 == recorded["multiplier"]


def test_the_shipped_configurations_constrain_landings_on_v2() -> None:
    configs = load_configs()
    for name in ("residual", "gains", "residual-ilc"):
        config = configs[name]
        assert config.env.endswith("-v2") and config.constraint is not None
        assert config.env_kwargs["tracking_normalization"] == "cycle"
        assert config.override["initial_action_scale"] == 0.01
    assert configs["residual-ilc"].env_kwargs["baseline"] == "bif+ilc"
    assert all(configs[f"{name}-v1"].env.endswith("-v1") for name in ("residual", "gains", "residual-ilc"))


def test_seed_streams_are_separate_reproducible_and_those_of_seedsequence() -> None:
    seeds = {stream_seed(s, key) for s in range(3) for key in (TRAIN_STREAM, VALIDATION_STREAM, *((*RESUME_STREAM, k) for k in range(4)))}
    assert len(seeds) == 3 * 6
    assert stream_seed(7, TRAIN_STREAM) == stream_seed(7, TRAIN_STREAM)
    words = np.random.SeedSequence(7).spawn(2)[1].generate_state(2, np.uint32)
    assert stream_seed(7, VALIDATION_STREAM) == (int(words[0]) << 30) ^ int(words[1])
    # Far from every evaluation seed (2 000 000 + i), and valid environment seeds.
    assert all(s > 10**7 and s < 2**62 for s in seeds)


def episode_result(rms: float, landing: float, failed: bool = False) -> EpisodeResult:
    return EpisodeResult(2 * rms, rms, landing, 10.0, 3.0, failed, "lift_error" if failed else None)


def test_selection_prefers_admissible_rounds_then_fewer_failures_then_lower_rms() -> None:
    soft_poor = score_round([episode_result(0.8, 0.3), episode_result(0.6, 0.4)], 100, 0.5)
    soft_good = score_round([episode_result(0.5, 0.45), episode_result(0.3, 0.5)], 200, 0.5)
    hard_best = score_round([episode_result(0.1, 0.9), episode_result(0.1, 0.9)], 300, 0.5)
    failing = score_round([episode_result(0.2, 0.3, failed=True), episode_result(0.2, 0.3)], 400, 0.5)
    assert soft_poor.admissible and soft_good.admissible and failing.admissible and not hard_best.admissible
    assert soft_good.hardest_landing_m_s == pytest.approx(0.475)
    assert min([soft_poor, soft_good, hard_best, failing], key=Round.rank) is soft_good
    assert min([hard_best, score_round([episode_result(0.9, 0.7)], 500, 0.5)], key=Round.rank).num_timesteps == 500


def test_the_mismatch_set_changes_one_true_parameter_each() -> None:
    groups = evaluation.groups("mismatch", 4, 1, ID)
    assert [g.name for g in groups] == list(evaluation.MISMATCHES)
    for group, factors in zip(groups, evaluation.MISMATCHES.values()):
        assert group.kwargs["randomize"] == {k: (f, f) for k, f in factors.items()}
        assert group.kwargs["sensor_noise"] == "default" and group.kwargs["scenario"] == "random"
        env = gym.make(ID, **{k: v for k, v in group.kwargs.items()})
        env.reset(seed=group.seeds[0])
        truth, nominal = env.unwrapped.true_params, fvvha_gym.default_params()
        for name, value in truth.items():
            expected = nominal[name] * factors.get(name, 1.0)
            assert value == pytest.approx(expected, rel=1e-12), name


def test_v2_evaluates_on_its_own_sensors_and_v1_on_the_mismatch_noise() -> None:
    assert evaluation.sensors_of(ID) == "default"
    assert evaluation.sensors_of("fvvha_gym/ValveLift-v1") == evaluation.SENSOR_NOISE
    training = gym.spec("fvvha_gym/ValveLiftRandomized-v2").kwargs["randomize"]
    held_out = evaluation.held_out_randomization(ID)
    assert held_out["mu_d_pos"] == pytest.approx((1 - 1.5 * 0.3, 1 + 1.5 * 0.5)) and set(held_out) == set(training)


def test_bad_constraint_and_cost_limit_options_fail_the_command_by_name(tmp_path: Path) -> None:
    base = [sys.executable, "-m", "agents.train", "--config", "residual", "--timesteps", "100", "--no-progress"]
    for extra, named in (
        (["--constraint", "budget=-1"], "constraint.budget"),
        (["--env-kwargs", "landing_speed_limit=-0.3"], "landing_speed_limit"),
    ):
        done = subprocess.run([*base, "--output", str(tmp_path / named), *extra], cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and named in done.stderr, done.stderr
        assert not (tmp_path / named / "run.json").exists() or json.loads((tmp_path / named / "run.json").read_text())["status"] != "finished"


@pytest.mark.slow
def test_a_constrained_run_records_its_multiplier_and_selects_on_reseeded_validation(tmp_path: Path) -> None:
    run = tmp_path / "run"
    args = [
        "--algo", "sac", "--env", ID, "--env-kwargs", "cycles=1", "decimation=25", "landing_speed_limit=0.0",
        "--timesteps", "400", "--n-envs", "2", "--output", str(run), "--eval-freq", "200", "--eval-episodes", "2",
        "--checkpoint-freq", "200", "--no-progress", "--override", "learning_starts=50", "batch_size=32", "buffer_size=2000",
        "--constraint", "budget=0.0", "learning_rate=10.0", "update_every=100",
    ]  # fmt: skip
    outcome = train(args)
    record = json.loads((run / "run.json").read_text())
    assert record["seed_streams"] and record["constraint"]["multiplier"] > 0
    history = json.loads((run / "best" / "validation.json").read_text())
    assert [r["num_timesteps"] for r in history["rounds"]] == [200, 400]
    selection = json.loads((run / "best" / "selection.json").read_text())
    assert selection["num_timesteps"] in (200, 400) and len(selection["validation_seeds"]) == 2
    assert shipped_model(run) == run / "best" / "model.zip"
    # The validation set is reseeded every round: the same model scores the same.
    validator = SelectOnValidation(tmp_path / "again", ID, outcome.record.env_kwargs, selection["validation_seeds"], 1, 0.5)
    validator.init_callback(outcome.model)
    first, second = validator.validate(), validator.validate()
    assert (first.rms_error_mm, first.hardest_landing_m_s) == (second.rms_error_mm, second.hardest_landing_m_s)
    # A resume trains on a stream of its own.
    resumed = train(["--resume", str(run), "--timesteps", "600", "--no-progress", "--eval-freq", "0", "--checkpoint-freq", "0"])
    assert resumed.model.num_timesteps == 600
    assert json.loads((run / "run.json").read_text())["constraint"]["multiplier"] >= 0


def test_a_round_that_closes_later_than_bif_allows_is_not_admissible() -> None:
    from agents.validation import LATE_CLOSING_SLACK_MS, late_closing_bound

    def closing(rms: float, late_ms: float) -> EpisodeResult:
        result = episode_result(rms, 0.2)
        result.late_closing_ms = late_ms
        return result

    bound = late_closing_bound([closing(0.5, 9.0), closing(0.5, 11.0)])
    assert bound == pytest.approx(10.0 + LATE_CLOSING_SLACK_MS)
    hover = score_round([closing(0.1, 54.0), closing(0.1, 54.0)], 100, 0.5, bound)
    on_time = score_round([closing(0.6, 10.0), closing(0.6, 11.0)], 200, 0.5, bound)
    later = score_round([closing(0.6, 30.0)], 300, 0.5, bound)
    assert not hover.admissible and on_time.admissible and hover.late_closing_ms == 54.0
    # The hover's better RMS does not win; among inadmissible rounds, the least late one does.
    assert min([hover, on_time], key=Round.rank) is on_time
    assert min([hover, later], key=Round.rank) is later
    # Rounds recorded before late closing was scored read as they were.
    assert Round(1, 0.5, 0.2, 0, 8, True).late_closing_excess_ms() == 0.0


def test_the_multiplier_stops_at_its_bound() -> None:
    recorded = Constraint.from_mapping({"budget": 1.0, "learning_rate": 500.0, "update_every": 2, "max_multiplier": 100.0}, "test").to_dict()
    penalty = SimpleNamespace(multiplier=0.0)
    callback = AdaptMultiplier(penalty, recorded)  # type: ignore[arg-type]
    callback.model = SimpleNamespace(logger=configure(None, []), num_timesteps=0)  # type: ignore[assignment]
    for _ in range(5):
        # A hover: 3.8 per cycle, far over the budget, every update.
        callback.locals = {"infos": [{"cost": 3.8, "cycle": {}}, {"cost": 3.8, "cycle": {}}]}
        callback._on_step()
    assert penalty.multiplier == 100.0 == recorded["multiplier"]
    with pytest.raises(AgentError, match="max_multiplier"):
        Constraint.from_mapping({"max_multiplier": -1.0}, "test")


def test_a_constraint_on_one_part_penalizes_and_ascends_on_that_part_alone() -> None:
    sums = penalized_rollout("fvvha_gym/ValveLift-v3", "cost_landing")
    assert sums["cost_landing"] > 0.0 and sums["cost_late_closing"] > 0.0, "both parts cost here: the penalty took one"
    recorded = Constraint.from_mapping({"part": "cost_landing", "budget": 0.1, "learning_rate": 100.0, "update_every": 2}, "test").to_dict()
    penalty = SimpleNamespace(multiplier=0.0)
    callback = AdaptMultiplier(penalty, recorded)  # type: ignore[arg-type]
    callback.model = SimpleNamespace(logger=configure(None, []), num_timesteps=0)  # type: ignore[assignment]
    # A late closing far over the budget, a landing within it: no ascent.
    callback.locals = {"infos": [{"cost": 5.05, "cost_landing": 0.05, "cost_late_closing": 5.0, "cycle": {}}] * 2}
    callback._on_step()
    assert penalty.multiplier == 0.0
