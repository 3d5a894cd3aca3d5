"""The package's functions beside the environments, and its typing."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import fvvha_gym

def test_simulate_records_trajectories_and_matches_the_environment_with_zero_residual() -> None:
    v1 = fvvha_gym.VARIANTS["fvvha_gym/ValveLift-v1"]  # the plant, valve and gains of the environment's own defaults
    sim = fvvha_gym.simulate(baseline="bif", scenario="steady", engine_speed_rpm=1200.0, lift_mm=12.0, cycles=2, record_every=10, **v1)
    t = sim.trajectory
    assert set(t) == {"time", "lift", "velocity", "p_b", "p_c", "p_d", "spool", "reference", "command", "baseline_command"}
    assert all(len(v) == len(t["time"]) for v in t.values()) and len(t["time"]) > 1000
    # BIF overshoots the default valve's 12 mm by 0.57 mm (measured); 1.2x that.
    assert 0 < t["lift"].max() - 0.012 < 0.68e-3
    assert [c["cycle"] for c in sim.cycles] == [0.0, 1.0]
    env = fvvha_gym.ValveLiftEnv()
    env.reset(seed=0)
    cycles = []
    while len(cycles) < 2:
        info = env.step(np.zeros(1))[4]
        cycles += [info["cycle"]] if "cycle" in info else []
    # The same loop without an agent: same metrics (the sensors are ideal, so the seed does not matter).
    assert cycles == sim.cycles


def test_pid_tracks_worse_than_bif_through_simulate() -> None:
    bif = fvvha_gym.simulate("bif", cycles=2).cycles[-1]
    pid = fvvha_gym.simulate("pid", cycles=2).cycles[-1]
    assert pid["max_abs_error"] > 4 * bif["max_abs_error"]


def test_plant_rhs_at_rest_and_under_supply() -> None:
    p = fvvha_gym.default_params()
    at_rest = [0.0, 0.0, p["p_l"], p["p_l"], p["p_l"], 0.0]
    np.testing.assert_array_equal(fvvha_gym.plant_rhs(at_rest, 0.0), np.zeros(6))
    # Valve open to supply: chamber C fills at beta_e / V_C * C_dC omega x_v sqrt(2/rho (P_h - P_C)).
    rate = fvvha_gym.plant_rhs(at_rest, 2.0)
    expected = p["beta_e"] / p["v_c"] * p["c_dc"] * p["omega"] * 2.0 * np.sqrt(2 / p["rho"] * (p["p_h"] - p["p_l"]))
    assert np.isclose(rate[3], expected, rtol=1e-12)
    heavier = fvvha_gym.plant_rhs(at_rest, 2.0, params={"v_c": 2 * p["v_c"]})
    assert np.isclose(heavier[3], expected / 2, rtol=1e-12)


def test_parameter_mapping_has_units_and_sources() -> None:
    info = fvvha_gym.parameter_info()
    defaults = fvvha_gym.default_params()
    assert set(info) == set(defaults)
    assert info["m"]["unit"] == "kg" and info["m"]["default"] == defaults["m"] == 0.17
    assert all(entry["source"] and entry["unit"] for entry in info.values())


@pytest.mark.slow
def test_the_stub_matches_the_binary() -> None:
    done = subprocess.run([sys.executable, "-m", "mypy.stubtest", "fvvha_gym._core"], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.slow
def test_the_package_type_checks() -> None:
    # By package name: the installed package may live in site-packages, which mypy will not check by path.
    done = subprocess.run([sys.executable, "-m", "mypy", "--no-incremental", "-p", "fvvha_gym"], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def test_importing_the_package_needs_only_numpy_and_gymnasium() -> None:
    code = (
        "import sys, fvvha_gym, gymnasium; gymnasium.make('fvvha_gym/ValveLift-v1').reset(seed=0); "
        "print(sorted(m for m in ('torch', 'stable_baselines3', 'matplotlib', 'yaml') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
