"""Renamed arguments: the old names (``lift``, ``engine_speed``,
``max_lift_error``, ``simulate(controller=)``) still work for one release,
each with a DeprecationWarning pointing at the caller; an old name beside its
new one is refused; nothing the package itself runs uses an old name."""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import fvvha_gym
from fvvha_gym import _config
from fvvha_gym.policy import training_kwargs

RESULTS = Path(__file__).resolve().parent.parent / "agents" / "results"
#: Per old name: a value other than the default, so that a dropped argument shows.
OLD = {"lift": 8.0, "engine_speed": 600.0, "max_lift_error": 3.0}
#: Gymnasium's notice that a newer version of an id exists: not about our names.
NEWER_VERSION = "is out of date"


def deprecations(caught: list[warnings.WarningMessage]) -> list[str]:
    return [str(w.message) for w in caught if issubclass(w.category, DeprecationWarning) and NEWER_VERSION not in str(w.message)]


def test_the_renamed_arguments_carry_their_units() -> None:
    assert _config.RENAMED == {"lift": "lift_mm", "engine_speed": "engine_speed_rpm", "max_lift_error": "max_lift_error_mm"}
    assert _config.RENAMED_IN_SIMULATE == {"controller": "baseline", **_config.RENAMED}


@pytest.mark.parametrize("old", sorted(OLD))
def test_an_old_name_warns_at_the_caller_and_gives_the_new_names_configuration(old: str) -> None:
    new = _config.RENAMED[old]
    with pytest.warns(DeprecationWarning, match=rf"^{old} is renamed {new}; the old name will be removed in fvvha-gym 0.3") as caught:
        config = _config.build_config(**{old: OLD[old]})
    assert config == _config.build_config(**{new: OLD[old]}) != _config.build_config()
    assert [w.filename for w in caught] == [__file__]
    with pytest.warns(DeprecationWarning, match=new) as caught:
        env = fvvha_gym.ValveLiftEnv(**{old: OLD[old]})
    assert env._config == fvvha_gym.ValveLiftEnv(**{new: OLD[old]})._config
    assert [w.filename for w in caught] == [__file__]


def test_gymnasium_make_and_episode_steps_warn_at_the_caller_too() -> None:
    with pytest.warns(DeprecationWarning, match="engine_speed_rpm") as caught:
        env = gym.make("fvvha_gym/ValveLift-v3", engine_speed=600.0)
    assert [w.filename for w in caught] == [__file__]
    assert env.unwrapped._config == gym.make("fvvha_gym/ValveLift-v3", engine_speed_rpm=600.0).unwrapped._config
    with pytest.warns(DeprecationWarning, match="lift_mm") as caught:
        vec = gym.make_vec("fvvha_gym/ValveLift-v3", num_envs=2, lift=8.0)
    assert {w.filename for w in caught} == {__file__}
    vec.close()
    with pytest.warns(DeprecationWarning, match="engine_speed_rpm") as caught:
        steps = fvvha_gym.episode_steps(engine_speed=600.0)
    assert [w.filename for w in caught] == [__file__]
    assert steps == fvvha_gym.episode_steps(engine_speed_rpm=600.0) == 2 * fvvha_gym.episode_steps()


def test_simulate_controller_is_baseline_with_a_warning() -> None:
    run: dict[str, Any] = {"cycles": 1, "record_every": 100}
    with pytest.warns(DeprecationWarning, match="is renamed") as caught:
        old = fvvha_gym.simulate(controller="pid", lift=8.0, **run)
    assert [str(w.message).partition(";")[0] for w in caught] == ["controller is renamed baseline", "lift is renamed lift_mm"]
    assert [w.filename for w in caught] == [__file__, __file__]
    new = fvvha_gym.simulate("pid", lift_mm=8.0, **run)
    assert old.cycles == new.cycles != fvvha_gym.simulate("bif", lift_mm=8.0, **run).cycles
    for key, values in new.trajectory.items():
        np.testing.assert_array_equal(old.trajectory[key], values)


@pytest.mark.parametrize(
    "call",
    [
        lambda: _config.build_config(lift=10.0, lift_mm=10.0),
        lambda: fvvha_gym.ValveLiftEnv(max_lift_error=3.0, max_lift_error_mm=3.0),
        lambda: gym.make("fvvha_gym/ValveLift-v3", engine_speed=600.0, engine_speed_rpm=600.0),
        lambda: fvvha_gym.episode_steps(engine_speed=600.0, engine_speed_rpm=600.0),
        lambda: fvvha_gym.simulate("pid", controller="pid"),
        lambda: fvvha_gym.simulate(baseline="bif", controller="pid"),
        lambda: fvvha_gym.simulate(lift=8.0, lift_mm=8.0),
    ],
)
def test_an_old_name_beside_its_new_one_is_refused(call: Any) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        with pytest.raises(fvvha_gym.InvalidInputError, match=r"is the old name of \w+: pass \w+ only, not both"):
            call()


def test_every_registered_id_makes_without_a_deprecation_of_ours() -> None:
    ids = sorted(fvvha_gym.VARIANTS)
    assert len(ids) == 32 and all(set(kwargs).isdisjoint(_config.RENAMED_IN_SIMULATE) for kwargs in fvvha_gym.VARIANTS.values())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for env_id in ids:
            gym.make(env_id).close()
        gym.make_vec("fvvha_gym/ValveLiftRandomized-v3", num_envs=2).close()
        fvvha_gym.simulate(cycles=1, record_every=1000, **fvvha_gym.VARIANTS["fvvha_gym/ValveLift-v3"])
    assert deprecations(caught) == []


def test_stored_records_with_old_names_load_under_the_new_ones_silently(tmp_path: Path) -> None:
    from fvvha_gym.agents import load

    folder = tmp_path / "run"
    shutil.copytree(RESULTS / "gains", folder)
    record = json.loads((folder / "run.json").read_text())
    record["env_kwargs"] = {**record["env_kwargs"], "lift": 10.0, "max_lift_error": 5.0}
    (folder / "run.json").write_text(json.dumps(record))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        agent = load(folder)
        assert training_kwargs(agent.env_id, {"engine_speed": 600.0})["engine_speed_rpm"] == 600.0
        env = agent.make_env()
    assert deprecations(caught) == []
    assert agent.env_kwargs == agent.record["env_kwargs"] == {"gain_range": 4.0, "lift_mm": 10.0, "max_lift_error_mm": 5.0}
    assert env.unwrapped._config["max_lift_error_mm"] == 5.0
    # A caller's own old name over the record's new one is the caller's to change: it warns, and wins.
    with pytest.warns(DeprecationWarning, match="max_lift_error_mm") as caught:
        env = agent.make_env(max_lift_error=8.0)
    assert [w.filename for w in caught] == [__file__]
    assert env.unwrapped._config["max_lift_error_mm"] == 8.0


def test_the_training_commands_read_old_names_of_their_run_records(tmp_path: Path) -> None:
    from agents.config import RunRecord

    record = RunRecord(algo="sac", env_id="fvvha_gym/ValveLift-v2", env_kwargs={"engine_speed": 600.0}, hyperparams={}, seed=0, n_envs=1, timesteps=1)
    (tmp_path / "run.json").write_text(json.dumps(record.__dict__))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loaded = RunRecord.load(tmp_path)
    assert deprecations(caught) == [] and loaded.env_kwargs == {"engine_speed_rpm": 600.0}
