"""Environment versions, valve files and gain sets: ``-v0`` and ``-v1``
reproduce their recorded rollouts, ``-v1`` runs the real valve with matched
gains, and bad valve or gain arguments raise errors naming them."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fvvha_gym

#: Recorded with the ideal valve as the only plant and Tables 3-4 as the only
#: gains: (id, summed reward of 300 steps from seed 123, final observation).
V0_ROLLOUTS = {
    "fvvha_gym/ValveLiftRandomized-v0": (
        -116.63505121341623,
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.05001095309853554, 0.20938420295715332, 0.05001095309853554,
         0.11700012534856796, 0.07537457346916199, -0.18296442925930023, -0.983119547367096, 0.8824352622032166,
         0.5112572312355042],
    ),
    "fvvha_gym/ValveLiftGains-v0": (
        -0.10888523850288927,
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.05001085624098778, 0.20799805223941803, 0.05001085624098778,
         0.22697588801383972, 0.23044119775295258, -0.5867681503295898, -0.8097549676895142, 1.0,
         1.2000000476837158, 0.4999862611293793, 0.21900571882724762, -0.305219441652298, -0.4904443919658661],
    ),
}


#: Recorded before the sensor sets, the estimator and the seat logic existed
#: (their defaults keep -v1 as it was): as V0_ROLLOUTS.
V1_ROLLOUTS = {
    "fvvha_gym/ValveLiftRandomized-v1": (
        -4489.004796429882,
        [6.399295330047607, 1.596480131149292, 0.9565505981445312, 0.9539306163787842, 0.9491337537765503,
         0.9386455416679382, -0.059984996914863586, 0.0501873679459095, 0.6103891730308533, 0.0497969426214695,
         -0.40661266446113586, -0.24862444400787354, 0.8479573726654053, -0.5300644636154175, 0.5650485754013062,
         0.964891254901886],
    ),
    "fvvha_gym/ValveLiftGains-v1": (
        -345.1785449961623,
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.05001070350408554, 0.20577657222747803, 0.05001070350408554,
         -0.028317144140601158, -0.01420503854751587, -0.5867681503295898, -0.8097549676895142, 1.0,
         1.2000000476837158, 0.4999862611293793, 0.21900571882724762, -0.305219441652298, -0.4904443919658661],
    ),
}


def make_v0(env_id: str, **kwargs: object) -> gym.Env:
    """Gymnasium warns that a -v0 or -v1 id has a newer version; that warning is expected."""
    with pytest.warns(DeprecationWarning, match="out of date"):
        return gym.make(env_id, **kwargs)


def _rollout(env_id: str) -> tuple[float, list[float]]:
    env = make_v0(env_id)
    obs, _ = env.reset(seed=123)
    total = 0.0
    n = env.action_space.shape[0]
    for i in range(300):
        action = np.array([np.sin(0.37 * (7 * i + 3 * j)) * 0.5 for j in range(n)], dtype=np.float32)
        obs, reward, _, _, _ = env.step(action)
        total += float(reward)
    return total, obs.tolist()


@pytest.mark.parametrize("env_id", list(V0_ROLLOUTS) + list(V1_ROLLOUTS))
def test_a_v0_or_v1_rollout_is_unchanged(env_id: str) -> None:
    reward, obs = _rollout(env_id)
    assert (reward, obs) == {**V0_ROLLOUTS, **V1_ROLLOUTS}[env_id]


def test_every_variant_has_a_v0_and_a_v1_id_and_they_differ_in_valve_and_gains() -> None:
    names = {env_id.rsplit("-", 1)[0] for env_id in fvvha_gym.VARIANTS}
    for name in names:
        v0, v1 = fvvha_gym.VARIANTS[f"{name}-v0"], fvvha_gym.VARIANTS[f"{name}-v1"]
        assert (v0["valve"], v0["gains"]) == ("ideal", "printed")
        assert (v1["valve"], v1["gains"]) == ("default", "matched")
    assert "valve_dead_time" in fvvha_gym.VARIANTS["fvvha_gym/ValveLiftRandomized-v1"]["randomize"]
    assert "valve_dead_time" not in fvvha_gym.VARIANTS["fvvha_gym/ValveLiftRandomized-v0"]["randomize"]


def test_v1_runs_the_real_valve_and_the_gain_actions_centre_on_the_matched_gains() -> None:
    env = gym.make("fvvha_gym/ValveLiftGains-v1")
    env.reset(seed=0)
    params = env.unwrapped.true_params
    assert params["valve_dead_time"] == 3e-4 and params["valve_natural_frequency"] == 200.0
    matched = fvvha_gym.gains("matched")
    printed = fvvha_gym.gains("printed")
    assert matched["bif"]["k1"] != printed["bif"]["k1"]
    assert printed["bif"]["k1"] == 100.0 and printed["nobif"]["k1"] == 300.0
    ideal = make_v0("fvvha_gym/ValveLift-v0")
    ideal.reset(seed=0)
    assert ideal.unwrapped.true_params["valve_dead_time"] == 0.0


def test_valve_files_and_params_compose() -> None:
    slow = fvvha_gym.valve_params("slow")
    assert (slow["valve_dead_time"], slow["valve_natural_frequency"]) == (5e-4, 150.0)
    env = fvvha_gym.ValveLiftEnv(valve="fast", params={"m": 0.2})
    env.reset(seed=0)
    assert env.true_params["valve_natural_frequency"] == 300.0 and env.true_params["m"] == 0.2


def test_a_gain_file_is_used_and_bad_gain_arguments_are_named(tmp_path: Path) -> None:
    printed = fvvha_gym.gains("printed")
    lines = []
    for section, values in printed.items():
        lines.append(f"[{section}]")
        lines += [f"{k} = {str(v).lower() if isinstance(v, bool) else v}" for k, v in values.items()]
    path = tmp_path / "gains.toml"
    path.write_text("\n".join(lines) + "\n")
    assert fvvha_gym.gains(path) == printed
    with pytest.raises(ValueError, match="gains"):
        fvvha_gym.ValveLiftEnv(gains="tuned")
    with pytest.raises(FileNotFoundError, match="no file"):
        fvvha_gym.ValveLiftEnv(gains=tmp_path / "missing.toml")
    with pytest.raises(TypeError, match="gains"):
        fvvha_gym.ValveLiftEnv(gains=3)
    with pytest.raises(ValueError, match="valve"):
        fvvha_gym.ValveLiftEnv(valve="wet")
    path.write_text("\n".join(lines).replace("k1 = 100.0", "k1 = -1.0") + "\n")
    with pytest.raises(fvvha_gym.InvalidInputError, match="bif.k1"):
        fvvha_gym.ValveLiftEnv(gains=path)
    path.write_text("\n".join(line for line in lines if not line.startswith("kvs2")) + "\n")
    with pytest.raises(fvvha_gym.GainFileError, match="kvs2"):
        fvvha_gym.ValveLiftEnv(gains=path)


def test_bif_plus_ilc_is_a_baseline_that_learns_within_an_episode() -> None:
    # At 120 r/min, where the matched learning law lands the valve softly (docs, controllers).
    result = fvvha_gym.simulate("bif+ilc", cycles=8, engine_speed_rpm=120.0)
    errors = [cycle["rms_error"] for cycle in result.cycles]
    plain = fvvha_gym.simulate("bif", cycles=8, engine_speed_rpm=120.0).cycles
    assert errors[0] == pytest.approx(plain[0]["rms_error"]), "nothing learned before the first cycle ends"
    assert errors[-1] < 0.8 * plain[-1]["rms_error"], (errors, plain[-1]["rms_error"])
    again = fvvha_gym.simulate("bif+ilc", cycles=1, engine_speed_rpm=120.0).cycles
    assert again[0]["rms_error"] == errors[0], "a new run starts from nothing learned"


def test_v1_residual_scale_is_about_bifs_largest_commands_on_the_nominal_cycle() -> None:
    command = np.asarray(fvvha_gym.simulate("bif", cycles=3, lift_mm=12.0).trajectory["command"])
    settled = command[len(command) // 3 :]
    largest = float(np.percentile(np.abs(settled), 99))
    assert 0.8 * largest <= fvvha_gym.RESIDUAL_SCALE_V1 <= 1.25 * largest, largest
    assert gym.spec("fvvha_gym/ValveLift-v1").kwargs["residual_scale"] == fvvha_gym.RESIDUAL_SCALE_V1
