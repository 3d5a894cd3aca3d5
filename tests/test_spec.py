"""The valve-event spec of every cycle: ``bounce_mm`` and ``spec_met`` in
``info["cycle"]`` and in ``simulate``'s cycles, its limits as options, and
the BIF table of docs/environments.md recomputed."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import fvvha_gym

ROOT = Path(__file__).resolve().parent.parent
#: The options' mechanics are tested on -v2, whose reward and cost leave them
#: at their defaults (-v3 sets them: tests/test_v3.py).
V2 = "fvvha_gym/ValveLift-v2"


def _first_cycle(env: gym.Env, residual_after_closing: float) -> dict[str, Any]:
    """Runs BIF with a zero residual while the reference is open and
    `residual_after_closing` once it has returned to 0; the first cycle."""
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, np.float32)
    opened = False
    while True:
        _, _, terminated, truncated, info = env.step(action)
        assert not (terminated or truncated)
        opened |= info["reference"] > 0.0
        if opened and info["reference"] == 0.0:
            action[:] = residual_after_closing
        if "cycle" in info:
            return info["cycle"]


def test_a_hover_above_the_seat_fails_the_spec_by_its_late_closing() -> None:
    env = gym.make(fvvha_gym.DEFAULT_ENV_ID)
    # A positive residual once the reference closed holds the valve off its
    # seat: the soft landing a hovering agent buys with late closing.
    hover = _first_cycle(env, 0.4)
    assert hover["late_closing_deg"] > 100.0 and not hover["spec_met"], hover
    assert {"bounce_mm", "spec_met"} <= set(hover)
    # A lenient enough spec passes the same kind of cycle only when the limits allow it.
    lenient = gym.make(fvvha_gym.DEFAULT_ENV_ID, late_closing_limit_deg=720.0, landing_speed_limit=100.0)
    cycle = _first_cycle(lenient, 0.0)
    assert cycle["spec_met"] == (cycle["bounce_mm"] <= 0.02), cycle


def test_the_spec_metrics_are_in_every_cycle_and_finite() -> None:
    result = fvvha_gym.simulate("bif", cycles=2)
    for cycle in result.cycles:
        assert isinstance(cycle["spec_met"], bool) or cycle["spec_met"] in (0, 1)
        assert math.isfinite(cycle["bounce_mm"]) and cycle["bounce_mm"] >= 0.0


@pytest.mark.parametrize("value", [-1.0, float("nan"), 721.0])
def test_a_bad_late_closing_limit_is_refused_by_name(value: float) -> None:
    with pytest.raises(fvvha_gym.InvalidInputError) as raised:
        gym.make(fvvha_gym.DEFAULT_ENV_ID, late_closing_limit_deg=value)
    assert raised.value.field == "late_closing_limit_deg" and "720" in raised.value.allowed


def test_the_default_limits_come_from_the_core() -> None:
    defaults = fvvha_gym._core.default_task_args()
    assert defaults["late_closing_limit_deg"] == 10.0 and defaults["landing_speed_limit"] == 0.3


@pytest.mark.slow
def test_the_bif_spec_table_of_the_environments_page_is_what_simulate_gives() -> None:
    page = (ROOT / "docs" / "environments.md").read_text()
    rows = re.findall(
        r"^\| (\d+) r/min, (\d+) mm \| ([\d.]+) ms, (\d+) deg CA \| ([\d.]+) m/s \| ([\d.]+) mm \| (\d+) of (\d+) \|$", page, re.MULTILINE
    )
    assert len(rows) == 5
    for rpm, lift, late_ms, late_deg, landing, bounce, met, total in rows:
        cycles = []
        for seed in range(3):
            result = fvvha_gym.simulate("bif", engine_speed_rpm=float(rpm), lift_mm=float(lift), cycles=6, seed=seed)
            cycles += list(result.cycles)[3:]
        assert len(cycles) == int(total)
        assert f"{max(c['late_closing_ms'] for c in cycles):.1f}" == late_ms
        assert f"{max(c['late_closing_deg'] for c in cycles):.0f}" == late_deg
        assert f"{max(c['seating_velocity'] for c in cycles):.2f}" == landing
        assert float(bounce) == pytest.approx(max(c["bounce_mm"] for c in cycles), abs=0.5 * 10 ** -len(bounce.split(".")[1]))
        assert sum(bool(c["spec_met"]) for c in cycles) == int(met)


def _cycle_costs(env: gym.Env, hover: float) -> tuple[dict[str, float], dict[str, Any]]:
    """The first cycle's summed cost parts and its metrics, with BIF's residual
    0 until the closing reference is below 0.5 mm and `hover` from then on
    (0.4 holds the valve off its seat until the cycle ends)."""
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, np.float32)
    peaked, sums = False, {"cost": 0.0, "cost_landing": 0.0, "cost_late_closing": 0.0}
    while True:
        _, _, _, _, info = env.step(action)
        for key in sums:
            assert math.isfinite(info[key]) and info[key] >= 0.0
            sums[key] += info[key]
        peaked |= info["reference"] > 0.011
        if peaked and info["reference"] < 0.5e-3:
            action[:] = hover
        if "cycle" in info:
            return sums, info["cycle"]


def test_the_cost_is_its_parts_and_its_late_closing_part_is_the_excess() -> None:
    weight = 0.03
    env = gym.make(V2, late_closing_cost_weight=weight)
    hover, cycle = _cycle_costs(env, 0.4)
    assert hover["cost"] == pytest.approx(hover["cost_landing"] + hover["cost_late_closing"])
    # The hover stays off its seat until the cycle ends: its part is the
    # weight times the late closing's excess over the limit.
    assert cycle["late_closing_deg"] > 300.0
    assert hover["cost_late_closing"] == pytest.approx(weight * (cycle["late_closing_deg"] - 10.0), rel=1e-9)
    bif, _ = _cycle_costs(env, 0.0)
    # Hovering to land softly costs more than BIF's hard landing and late closing together.
    assert hover["cost"] > 2 * bif["cost"] > 0.0
    # Without the weight the cost is the landing cost alone, as before.
    plain, _ = _cycle_costs(gym.make(V2), 0.4)
    assert plain["cost_late_closing"] == 0.0 and plain["cost"] == plain["cost_landing"] == hover["cost_landing"]


def _cycle_return(env: gym.Env, hover: float) -> tuple[float, float, dict[str, Any]]:
    """The first cycle's return and closing-term sum, run as `_cycle_costs` runs it."""
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, np.float32)
    peaked, total, closing = False, 0.0, 0.0
    while True:
        _, reward, _, _, info = env.step(action)
        total += float(reward)
        closing += info["closing"]
        peaked |= info["reference"] > 0.011
        if peaked and info["reference"] < 0.5e-3:
            action[:] = hover
        if "cycle" in info:
            return total, closing, info["cycle"]


def test_the_closing_term_makes_a_hover_cost_more_than_bif_s_landing() -> None:
    weight = 0.01  # per ms off the seat after the reference closed
    env = gym.make(V2, reward_weights={"closing": weight})
    hover, hover_closing, cycle = _cycle_return(env, 0.4)
    # Off its seat from the reference's return to 0 to the cycle's end, to a step (0.2 ms).
    assert hover_closing == pytest.approx(-weight * cycle["late_closing_ms"], abs=weight * 0.2)
    bif, bif_closing, bif_cycle = _cycle_return(env, 0.0)
    assert bif_cycle["seating_velocity"] > 0.4 and cycle["seating_velocity"] < bif_cycle["seating_velocity"]
    assert hover < bif and bif_closing < 0.0
    # Without the weight the hover's soft landing pays: the term is what made the difference.
    plain = gym.make(V2)
    plain_hover, zero, _ = _cycle_return(plain, 0.4)
    assert zero == 0.0 and plain_hover == pytest.approx(hover - hover_closing)


@pytest.mark.source_tree
def test_the_agents_spec_table_is_what_the_script_computes() -> None:
    from agents import spec_table

    page = (ROOT / "docs" / "agents-results.md").read_text()
    assert spec_table.table([0, 1, 2], [1]) in page


@pytest.mark.source_tree
def test_the_check_run_s_spec_table_is_what_the_script_computes() -> None:
    from agents import spec_table

    page = (ROOT / "docs" / "agents-results.md").read_text()
    assert spec_table.table([], spec_table.CHECK_NOISE_SEEDS, spec_table.CHECK_POLICIES) in page


@pytest.mark.source_tree
@pytest.mark.slow
def test_the_check_runs_returns_table_is_what_the_script_computes() -> None:
    from agents import spec_table

    page = (ROOT / "docs" / "agents-results.md").read_text()
    assert spec_table.returns_table(spec_table.CHECK_NOISE_SEEDS, spec_table.CHECK_POLICIES) in page
