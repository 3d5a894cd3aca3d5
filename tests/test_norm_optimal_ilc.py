"""BIF+ILC's norm-optimal law through the package: chosen by ``ilc_law``,
its settings checked by name, and learning the headroom above BIF."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import fvvha_gym

SETUP = fvvha_gym.VARIANTS[fvvha_gym.DEFAULT_ENV_ID]


def scored_rms_mm(result: fvvha_gym.Simulation, scored: int = 3) -> float:
    return float(np.mean([c["rms_error"] for c in result.cycles[-scored:]]) * 1e3)


@pytest.mark.parametrize(
    "law, field",
    [
        ({"kind": "norm-optimal", "knots": 1}, "ilc_law.knots"),
        ({"kind": "norm-optimal", "learning_step": 0.0}, "ilc_law.learning_step"),
        ({"kind": "norm-optimal", "effort_weight": -1.0}, "ilc_law.effort_weight"),
        ({"kind": "norm-optimal", "effort_weight": float("nan")}, "ilc_law.effort_weight"),
        ({"kind": "p-type", "landing_weight": float("inf")}, "ilc_law.landing_weight"),
    ],
)
def test_a_bad_setting_of_the_law_is_refused_by_name(law: dict[str, object], field: str) -> None:
    with pytest.raises(fvvha_gym.InvalidInputError) as raised:
        fvvha_gym.simulate("bif+ilc", cycles=1, ilc_law=law, **SETUP)
    assert raised.value.field == field
    # The environments refuse it as they are made, with the range (a NaN
    # must not reach the resolved configuration, which crosses into Python).
    with pytest.raises(fvvha_gym.InvalidInputError, match="must be") as raised:
        gymnasium.make(fvvha_gym.DEFAULT_ENV_ID, baseline="bif+ilc", ilc_law=law)
    assert raised.value.field == field


def test_the_norm_optimal_law_learns_below_bif_and_the_p_type_law_is_the_default() -> None:
    bif = fvvha_gym.simulate("bif", cycles=6, **SETUP)
    default = fvvha_gym.simulate("bif+ilc", cycles=6, **SETUP)
    p_type = fvvha_gym.simulate("bif+ilc", cycles=6, ilc_law="p-type", **SETUP)
    assert [c["rms_error"] for c in default.cycles] == [c["rms_error"] for c in p_type.cycles]
    learned = fvvha_gym.simulate("bif+ilc", cycles=40, ilc_law="norm-optimal", **SETUP)
    assert scored_rms_mm(learned) < 0.5 * scored_rms_mm(bif)
    assert max(c["late_closing_ms"] for c in learned.cycles[-3:]) <= max(c["late_closing_ms"] for c in bif.cycles[-3:])
