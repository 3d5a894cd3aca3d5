"""Bad input raises a clear ValueError/TypeError naming the problem, never a
PanicException, and changes nothing."""

from __future__ import annotations

import fractions
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import fvvha_gym


def no_panic(error: BaseException) -> None:
    assert type(error).__name__ != "PanicException"
    assert isinstance(error, (ValueError, TypeError, FileNotFoundError))


@pytest.mark.parametrize(
    "action, error, words",
    [
        (np.array([np.nan]), ValueError, "finite"),
        (np.array([np.inf], dtype=np.float32), ValueError, "finite"),
        (np.zeros(2), ValueError, "shape"),
        (np.zeros((1, 1)), ValueError, "shape"),
        ("abc", TypeError, "numeric"),
        ([object()], TypeError, "numeric"),
        (None, TypeError, "numeric"),
    ],
)
def test_bad_actions_raise_and_leave_the_episode_untouched(action: Any, error: type, words: str) -> None:
    env = gym.make("fvvha_gym/ValveLift-v1")
    env.reset(seed=0)
    reference = gym.make("fvvha_gym/ValveLift-v1")
    reference.reset(seed=0)
    with pytest.raises(error, match=words) as raised:
        env.step(action)
    no_panic(raised.value)
    a, b = env.step(np.zeros(1, np.float32)), reference.step(np.zeros(1, np.float32))
    np.testing.assert_array_equal(a[0], b[0])


def test_float64_arrays_lists_and_out_of_range_actions_are_accepted() -> None:
    env = fvvha_gym.ValveLiftEnv()
    env.reset(seed=0)
    for action in (np.array([0.25]), [0.25], (0.25,), np.array([0.25], np.float32), [7.0]):
        obs, reward, *_ = env.step(action)
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)


@pytest.mark.parametrize(
    "kwargs, error, words",
    [
        ({"action_mode": "torque"}, ValueError, "action_mode"),
        ({"baseline": "lqr"}, ValueError, "baseline"),
        ({"scenario": "highway"}, ValueError, "scenario"),
        ({"scenario": [{"rpm": 1200}]}, ValueError, "lift_mm"),
        ({"decimation": 0}, ValueError, "decimation"),
        ({"decimation": 2.5}, ValueError, "decimation"),
        ({"engine_speed_rpm": float("nan")}, ValueError, "engine_speed_rpm"),
        ({"engine_speed_rpm": -5.0}, ValueError, "rpm"),
        ({"lift_mm": "12"}, TypeError, "lift_mm"),
        ({"residual_scale": -1.0}, ValueError, "residual_scale"),
        ({"params": {"m": -0.17}}, fvvha_gym.InvalidParameterError, "`m`"),
        ({"params": {"mass": 0.17}}, fvvha_gym.InvalidParameterError, "mass"),
        ({"params": {"p_l": 20e6}}, fvvha_gym.InvalidParameterError, "p_l"),
        ({"params": {"m": "heavy"}}, TypeError, "params"),
        ({"params": 3}, TypeError, "params"),
        ({"params": "no/such/file.toml"}, FileNotFoundError, "no/such/file.toml"),
        ({"randomize": {"mass": (0.9, 1.1)}}, fvvha_gym.InvalidParameterError, "mass"),
        ({"randomize": {"m": (1.2, 0.8)}}, ValueError, "randomize"),
        ({"randomize": {"m": 0.9}}, TypeError, "randomize"),
        ({"sensor_noise": {"thermometer": 1.0}}, ValueError, "sensor_noise"),
        ({"sensor_noise": {"lift": -1.0}}, ValueError, "sensor_noise"),
        ({"reward_weights": {"speed": 1.0}}, ValueError, "reward_weights"),
        ({"action_mode": "gains", "baseline": "pid"}, fvvha_gym.InvalidInputError, "baseline"),
        ({"integrator": "rk45"}, ValueError, "integrator"),
        ({"substeps": 0}, ValueError, "substeps"),
        ({"colour": "red"}, TypeError, "colour"),
        ({"render_mode": "ascii"}, ValueError, "render_mode"),
    ],
)
def test_bad_arguments_raise_naming_the_argument(kwargs: dict[str, Any], error: type, words: str) -> None:
    with pytest.raises(error, match=words) as raised:
        fvvha_gym.ValveLiftEnv(**kwargs)
    no_panic(raised.value)


def test_parameter_files_load_and_malformed_ones_are_rejected(tmp_path: Path) -> None:
    good = tmp_path / "heavier.toml"
    good.write_text("m = 0.2\n")
    env = fvvha_gym.ValveLiftEnv(params=good)
    assert env.true_params["m"] == 0.2
    for text, words in (("m = [1, 2]\n", "heavier"), ("colour = 1\n", "colour"), ("m = 0.0\n", "`m`")):
        good.write_text(text)
        with pytest.raises(ValueError, match=words):
            fvvha_gym.ValveLiftEnv(params=good)


def test_unknown_reset_options_and_bad_seeds_raise() -> None:
    env = fvvha_gym.ValveLiftEnv()
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"warm_start": True})
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    vec = gym.make_vec("fvvha_gym/ValveLift-v1", num_envs=2)
    with pytest.raises(ValueError, match="seed"):
        vec.reset(seed=[1])
    with pytest.raises(ValueError, match="options"):
        vec.reset(options={"x": 1})


def test_vector_actions_are_checked_before_any_copy_steps() -> None:
    vec = gym.make_vec("fvvha_gym/ValveLift-v1", num_envs=3)
    vec.reset(seed=0)
    for actions, error in ((np.zeros((2, 1)), ValueError), (np.array([[0.0], [np.nan], [0.0]]), ValueError), ("x", TypeError)):
        with pytest.raises(error) as raised:
            vec.step(actions)
        no_panic(raised.value)
    fresh = gym.make_vec("fvvha_gym/ValveLift-v1", num_envs=3)
    fresh.reset(seed=0)
    np.testing.assert_array_equal(vec.step(np.zeros((3, 1)))[0], fresh.step(np.zeros((3, 1)))[0])
    with pytest.raises(ValueError, match="num_envs"):
        fvvha_gym.ValveLiftVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="num_threads"):
        fvvha_gym.ValveLiftVectorEnv(num_envs=2, num_threads=0)
    with pytest.raises(ValueError, match="params_per_env"):
        fvvha_gym.ValveLiftVectorEnv(num_envs=2, params_per_env=[{}])


def test_plant_rhs_and_simulate_reject_bad_input() -> None:
    with pytest.raises(ValueError, match="shape"):
        fvvha_gym.plant_rhs([0.0] * 5, 0.0)
    with pytest.raises(ValueError, match="finite"):
        fvvha_gym.plant_rhs([0.0, 0.0, 5e5, 5e5, np.nan, 0.0], 0.0)
    with pytest.raises(ValueError, match="valve_opening"):
        fvvha_gym.plant_rhs([0.0, 0.0, 5e5, 5e5, 5e5, 0.0], float("inf"))
    with pytest.raises(ValueError, match="baseline"):
        fvvha_gym.simulate(baseline="mpc")
    with pytest.raises(ValueError, match="cycles"):
        fvvha_gym.simulate(cycles=0)


ID = "fvvha_gym/ValveLift-v1"
RANGE_OF_THE_DEAD_TIME = r"`valve_dead_time` = .*: must be in \[0\.0, 1e-2\] s"


@pytest.mark.parametrize("dead_time", [1e30, 1e12, 1e6, 3600.0, math.nextafter(1e-2, 1.0), -1e-9, math.inf])
def test_a_dead_time_beyond_its_range_is_rejected_by_name_everywhere(dead_time: float) -> None:
    # 1e30 s once overflowed the dead-time buffer's size (a PanicException), 1e6-1e12 s
    # aborted the interpreter allocating it, and 3600 s took 1.4 GB per copy.
    params = {"valve_dead_time": dead_time}
    for build in (
        lambda: gym.make(ID, params=params),
        lambda: gym.make_vec(ID, num_envs=2, params=params),
        lambda: fvvha_gym.simulate(params=params, cycles=1),
        lambda: fvvha_gym.plant_rhs([0.0, 0.0, 5e5, 5e5, 5e5, 0.0], 0.0, params=params),
    ):
        with pytest.raises(fvvha_gym.InvalidParameterError, match=RANGE_OF_THE_DEAD_TIME):
            build()


def test_the_longest_dead_time_at_the_highest_sample_rate_runs() -> None:
    env = gym.make(ID, params={"valve_dead_time": 1e-2, "sample_rate": 1e6}, cycles=1)
    env.reset(seed=0)
    for _ in range(5):
        obs, reward, *_ = env.step(np.zeros(1))
        assert np.isfinite(obs).all() and np.isfinite(reward)


@pytest.mark.parametrize(
    "value",
    [np.float16(0.1875), np.float32(0.2), np.float64(0.2), np.longdouble(0.2), np.int8(1), np.uint16(1), np.int64(1),
     fractions.Fraction(1, 5), 1],
)
def test_numpy_scalar_parameter_values_of_any_real_dtype_are_accepted(value: Any) -> None:
    for env in (fvvha_gym.ValveLiftEnv(params={"m": value}), gym.make_vec(ID, num_envs=1, params={"m": value})):
        true_m = env.true_params["m"] if isinstance(env, fvvha_gym.ValveLiftEnv) else env.true_params[0]["m"]
        assert true_m == float(value)


@pytest.mark.parametrize("value", [True, np.bool_(False), np.timedelta64(1, "s"), np.complex64(1), "0.2", None, [0.2]])
def test_bool_and_other_non_numbers_are_rejected_as_parameter_values(value: Any) -> None:
    with pytest.raises(TypeError, match=r"^params\.m: ") as raised:
        fvvha_gym.ValveLiftEnv(params={"m": value})
    assert raised.value.field == "params.m" and isinstance(raised.value, fvvha_gym.InvalidInputError)
    with pytest.raises(TypeError, match="keys must be strings"):
        fvvha_gym.ValveLiftEnv(params={1: 0.2})


@pytest.mark.parametrize("value", [-math.inf, math.inf, math.nan, np.float32("inf"), 10**400, -(10**400), 11.0])
def test_non_finite_and_out_of_range_parameter_values_are_rejected_with_the_range(value: Any) -> None:
    with pytest.raises(fvvha_gym.InvalidParameterError, match=r"`m` = .*: must be in \[1e-3, 10\.0\] kg$"):
        fvvha_gym.ValveLiftEnv(params={"m": value})


@pytest.mark.parametrize("kwargs", [{"engine_speed_rpm": -math.inf}, {"lift_mm": math.nan}, {"residual_scale": math.inf}])
def test_non_finite_arguments_are_named_once(kwargs: dict[str, Any]) -> None:
    ((name, value),) = kwargs.items()
    with pytest.raises(ValueError, match=rf"^invalid input `{name}` = ") as raised:
        fvvha_gym.ValveLiftEnv(**kwargs)
    assert raised.value.field == name and str(raised.value).count(name) == 1


def test_simulate_refuses_runs_and_recordings_beyond_its_bounds_before_running() -> None:
    with pytest.raises(fvvha_gym.InvalidInputError, match=r"control ticks; at most 1e8"):
        fvvha_gym.simulate(cycles=10_000, engine_speed_rpm=10.0)
    with pytest.raises(fvvha_gym.InvalidInputError, match=r"samples; at most 1e6 \(raise record_every\)"):
        fvvha_gym.simulate(cycles=2000)
    with pytest.raises(fvvha_gym.InvalidInputError, match=r"cycles must be an integer in \[1, 10000\]"):
        fvvha_gym.simulate(cycles=10_001)
