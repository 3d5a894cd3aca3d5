"""The ``-v2`` ids (realistic sensors, the model estimator, the seat logic,
gains matched under noise), the estimator and sensor arguments, and
determinism with no NaN in ``info`` on every registered id."""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import fvvha_gym


def test_every_variant_has_a_v2_id_on_the_realistic_sensors_with_the_model_estimator() -> None:
    names = {env_id.rsplit("-", 1)[0] for env_id in fvvha_gym.VARIANTS}
    for name in names:
        v2 = fvvha_gym.VARIANTS[f"{name}-v2"]
        assert (v2["valve"], v2["gains"], v2["sensor_noise"]) == ("default", "noise-matched", "default")
        assert (v2["estimator"], v2["seat_logic"]) == ("model", True)
    randomized = fvvha_gym.VARIANTS["fvvha_gym/ValveLiftRandomized-v2"]["randomize"]
    assert randomized == fvvha_gym.RANDOMIZATION_V2 and randomized["mu_d_pos"][1] == 1.5
    assert gym.spec("fvvha_gym/ValveLift-v2").kwargs["residual_scale"] == fvvha_gym.RESIDUAL_SCALE_V2


def test_v1_warns_that_v2_exists() -> None:
    with pytest.warns(DeprecationWarning, match="out of date"):
        gym.make("fvvha_gym/ValveLift-v1").close()


def _zero_residual_cycle(env: gym.Env, seed: int) -> dict[str, Any]:
    env.reset(seed=seed)
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
        if "cycle" in info:
            last = info["cycle"]
        if terminated or truncated:
            return last


def test_bif_opens_the_valve_on_v2_and_not_on_the_raw_readings() -> None:
    v2 = gym.make("fvvha_gym/ValveLift-v2")
    cycle = _zero_residual_cycle(v2, seed=1)
    # Measured: 1.61 mm, 0.43 m/s, 9.2 ms late closing; the bounds are about 1.2x those.
    assert cycle["max_abs_error"] < 1.95e-3 and cycle["seating_velocity"] < 0.52, cycle
    assert cycle["opening_delay_deg"] is not None and cycle["late_closing_ms"] < 11.0, cycle
    raw = gym.make("fvvha_gym/ValveLift-v2", estimator="measured", seat_logic=False, max_lift_error_mm=20.0)
    cycle = _zero_residual_cycle(raw, seed=1)
    assert cycle["opening_delay_deg"] is None and cycle["max_abs_error"] > 11.9e-3, cycle


#: BIF's max error [mm] in the settled cycle of a -v2 episode (seed 0) with each valve's
#: noise-matched gains, measured (ROS2 x2): default 1.587, ideal 0.008, slow 1.874, fast 0.908.
V2_VALVE_ERROR_MM = {"default": 1.587, "ideal": 0.008, "slow": 1.874, "fast": 0.908}


@pytest.mark.parametrize("valve", list(V2_VALVE_ERROR_MM))
def test_every_valve_file_has_noise_matched_gains_and_its_v2_bif_opens_the_valve(valve: str) -> None:
    assert fvvha_gym.gains("noise-matched", valve) != fvvha_gym.gains("matched", valve)
    cycle = _zero_residual_cycle(gym.make("fvvha_gym/ValveLift-v2", valve=valve), seed=0)
    # Within 1.2x of the measured error: a valve that stayed shut would miss by 12 mm.
    assert cycle["max_abs_error"] < 1.2e-3 * V2_VALVE_ERROR_MM[valve], cycle


def test_sensor_noise_is_seeded_and_none_gives_ideal_sensors() -> None:
    def run(**kwargs: Any) -> list[float]:
        return fvvha_gym.simulate("bif", cycles=1, record_every=50, **kwargs).trajectory["lift"].tolist()

    noisy = {"sensor_noise": "default", "estimator": "model", "seat_logic": True, "gains": "noise-matched"}
    assert run(**noisy, seed=3) == run(**noisy, seed=3)
    assert run(**noisy, seed=3) != run(**noisy, seed=4)
    assert run(sensor_noise=None) == run(sensor_noise="ideal")


@pytest.mark.parametrize(
    ("kwargs", "error", "words"),
    [
        ({"estimator": "kalman"}, ValueError, "estimator: unknown variant `kalman`, expected one of `measured`, `lowpass`, `model`"),
        ({"estimator": {"kind": "lowpass", "cutoff": 1.0}}, ValueError, "estimator.cutoff: unknown field `cutoff`"),
        ({"estimator": {"kind": "lowpass", "cutoff_hz": 0.0}}, fvvha_gym.InvalidInputError, "estimator.cutoff_hz"),
        ({"estimator": {"kind": "lowpass", "cutoff_hz": math.nan}}, ValueError, "cutoff_hz"),
        ({"estimator": {"kind": "model", "pressure_correction": 2e6}}, fvvha_gym.InvalidInputError, "estimator.pressure_correction"),
        ({"estimator": 3}, TypeError, "estimator"),
        ({"seat_logic": 1}, TypeError, "seat_logic: invalid type: integer `1`, expected a boolean"),
        ({"sensor_noise": "noisy"}, ValueError, 'invalid `sensor_noise` = "noisy": must be "ideal", "default" or a sensor file'),
    ],
)
def test_bad_estimator_and_sensor_arguments_are_named(kwargs: dict[str, Any], error: type, words: str) -> None:
    with pytest.raises(error, match=words):
        fvvha_gym.ValveLiftEnv(**kwargs)


def test_a_sensor_file_is_read_and_unknown_keys_are_named(tmp_path: Path) -> None:
    path = tmp_path / "sensors.toml"
    path.write_text("[lift]\nnoise_std = 2e-6\nquantum = 1e-7\n[p_c]\nnoise_std = 1e3\n")
    env = fvvha_gym.ValveLiftEnv(sensor_noise=path)
    assert env._config["sensors"]["lift"] == {"noise_std": 2e-6, "quantum": 1e-7}
    path.write_text("[lift]\nnoise = 2e-6\n")
    with pytest.raises(fvvha_gym.ParameterFileError, match="noise"):
        fvvha_gym.ValveLiftEnv(sensor_noise=path)


def _steps_of(env_id: str) -> int:
    # Whole episodes, up to a bound that reaches several cycles of every id
    # (a random episode's cycles last 500 to 5 000 steps).
    return min(gym.spec(env_id).max_episode_steps or 0, 6_000)


def _no_nan(value: Any, where: str) -> None:
    if isinstance(value, dict):
        for key, item in value.items():
            _no_nan(item, f"{where}[{key!r}]")
    elif isinstance(value, float):
        assert not math.isnan(value), where


@pytest.mark.parametrize("env_id", sorted(fvvha_gym.VARIANTS))
def test_two_copies_with_one_seed_step_identically_with_no_nan_in_info(env_id: str) -> None:
    """Gymnasium's determinism rollout check, on every step of an episode."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # -v0 and -v1 warn that -v2 exists
        first, second = gym.make(env_id), gym.make(env_id)
    first.action_space.seed(0)
    assert data_equivalence(first.reset(seed=0), second.reset(seed=0), exact=True)
    cycles = 0
    for step in range(_steps_of(env_id)):
        action = first.action_space.sample()
        out, again = first.step(action), second.step(action)
        assert data_equivalence(out, again, exact=True), f"{env_id}: step {step} differs"
        _no_nan(out[4], f"{env_id} step {step} info")
        cycles += "cycle" in out[4]
        if out[2] or out[3]:
            assert data_equivalence(first.reset(), second.reset(), exact=True)
    assert cycles >= 2, f"{env_id}: {cycles} cycles"


def test_a_metric_a_cycle_cannot_measure_is_none_single_and_masked_in_the_vector_env() -> None:
    """With no controller the valve never opens: no delay, and no NaN."""
    cycle = fvvha_gym.simulate("none", cycles=1).cycles[0]
    assert cycle["delay_deg"] is None and cycle["opening_delay_deg"] is None, cycle
    assert cycle["late_closing_ms"] == 0.0, "a valve that stayed seated is not late"
    env = gym.make("fvvha_gym/ValveLift-v2", baseline="none", max_lift_error_mm=20.0)
    assert _zero_residual_cycle(env, seed=0)["delay_deg"] is None
    vec = gym.make_vec("fvvha_gym/ValveLift-v2", num_envs=2, baseline="none", max_lift_error_mm=20.0)
    vec.reset(seed=0)
    while True:
        _, _, _, _, info = vec.step(np.zeros((2, 1), np.float32))
        if "cycle" in info:
            break
    assert info["_cycle"].all() and not info["cycle"]["_delay_deg"].any(), info["cycle"]
    assert (info["cycle"]["delay_deg"] == 0.0).all() and info["cycle"]["_max_abs_error"].all()
    vec.close()


def test_v2_integrates_with_ros2_at_two_substeps_and_rk4_x8_gives_its_first_release() -> None:
    assert {k: fvvha_gym.VARIANTS["fvvha_gym/ValveLift-v2"][k] for k in ("integrator", "substeps")} == {"integrator": "ros2", "substeps": 2}
    ros2 = _zero_residual_cycle(gym.make("fvvha_gym/ValveLift-v2"), seed=0)
    rk4 = _zero_residual_cycle(gym.make("fvvha_gym/ValveLift-v2", integrator="rk4", substeps=8), seed=0)
    # Measured: 1.587 and 1.588 mm; the two integrators agree to 2 %.
    assert abs(ros2["max_abs_error"] - rk4["max_abs_error"]) < 0.02 * rk4["max_abs_error"]
    assert ros2["max_abs_error"] != rk4["max_abs_error"], "the integrator is not the same"
