"""Figures a reader can read: the rendered frame and every report figure
have labelled axes with units and legends outside the data; the report
draws and references each of its figures, numbered after the paper's."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import fvvha_gym  # noqa: E402
from agents import evaluation, report  # noqa: E402
from agents.evaluation import Evaluation, Trace  # noqa: E402

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
CONTROLLERS = ("bif", "nobif", "pid", "residual")
UNIT = re.compile(r"\[[^\]]+\]")
NUMBER = re.compile(r"^[-\u2212]?[\d.]")


def synthetic_trace(seed: int, seconds: float = 0.3, step: float = 2e-4) -> Trace:
    rng = np.random.default_rng(seed)
    time = np.arange(1, int(seconds / step) + 1) * step
    reference = 0.006 * (1 - np.cos(2 * np.pi * time / 0.1))
    lift = reference + rng.normal(0, 1e-4, len(time))
    switching = np.sign(rng.normal(size=len(time))) * 10
    return Trace(list(time), list(reference), list(lift), list(switching), list(np.clip(switching, -10, 10)))


def all_traces() -> dict[str, dict[str, Trace]]:
    # Long enough for the last of three 1 s cycles at 120 r/min (case 2).
    return {group: {name: synthetic_trace(i, seconds=3.0) for i, name in enumerate(CONTROLLERS)} for group in evaluation.TRACED}


def rms_rows() -> list[dict[str, Any]]:
    return [
        {"controller": name, "evaluation_set": s, "rms_error_mm": 0.1 * (i + 1), "rms_error_mm_ci_low": 0.05, "rms_error_mm_ci_high": 0.5 * (i + 1)}
        for i, name in enumerate(CONTROLLERS)
        for s in evaluation.EVALUATION_SETS
    ]


def overlaps(a: Any, b: Any) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def check_layout(figure: Any) -> None:
    """Every visible axes has a y label with a unit (in its row's first
    column where rows share a y axis), every bottom axes an x label (with a
    unit unless its ticks are names), no legend covers an axes, and no text
    leaves the frame."""
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    frame = figure.bbox
    axes = [axis for axis in figure.axes if axis.get_visible()]
    for axis in axes:
        own_y = len(axis.get_shared_y_axes().get_siblings(axis)) == 1
        if own_y or axis.get_subplotspec().is_first_col():
            assert UNIT.search(axis.get_ylabel()), f"y axis without a unit: {axis.get_ylabel()!r}"
        assert axis.get_legend() is None, "a legend inside the axes covers the data"
        if axis.get_subplotspec().is_last_row():
            named_ticks = any(tick.get_text() and not NUMBER.match(tick.get_text()) for tick in axis.get_xticklabels())
            assert axis.get_xlabel() and (named_ticks or UNIT.search(axis.get_xlabel())), f"x axis without a unit: {axis.get_xlabel()!r}"
        for text in (axis.xaxis.label, axis.yaxis.label, axis.title):
            if text.get_text():
                box = text.get_window_extent(renderer)
                assert frame.x0 - 1 <= box.x0 and box.x1 <= frame.x1 + 1 and frame.y0 - 1 <= box.y0 and box.y1 <= frame.y1 + 1, f"{text.get_text()!r} is cut off"
    for legend in figure.legends:
        box = legend.get_window_extent(renderer)
        assert not any(overlaps(box, axis.get_window_extent(renderer)) for axis in axes), "the legend covers an axes"


def test_the_rendered_frame_labels_every_axis_with_units_and_keeps_the_legend_off_the_data() -> None:
    env = fvvha_gym.ValveLiftEnv(render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(300):
        env.step(np.zeros(1))
    env.render()
    check_layout(env._figure)
    assert [text.get_text() for text in env._figure.legends[0].get_texts()] == ["reference x_1d", "lift", "lift error (lift - x_1d)", "valve command"]
    env.close()


def test_every_report_figure_is_drawn_readably_and_referenced_with_its_caption(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Keep the figures open so their layout can be inspected after saving.
    close = plt.close
    monkeypatch.setattr(plt, "close", lambda figure=None: None)
    before = set(plt.get_fignums())
    written = report.plot_traces(all_traces(), tmp_path) + report.plot_rms(rms_rows(), tmp_path)
    expected = [figure.name for figure in report.TRACE_FIGURES] + [report.RMS_FIGURE.name]
    assert [path.stem for path in written] == expected
    assert all(path.is_file() and path.stat().st_size > 10_000 for path in written)
    for number in sorted(set(plt.get_fignums()) - before):
        check_layout(plt.figure(number))
        close(number)
    text = report.markdown([], Evaluation(), written, {}, 0, "python -m agents.evaluate", "fvvha_gym/ValveLift-v1")
    for path in written:
        assert f"![{path.stem}]({path.name})\n\n*{report.CAPTIONS[path.stem]}*" in text


def test_the_switching_signals_get_one_row_per_controller(tmp_path: Path) -> None:
    figure = next(f for f in report.TRACE_FIGURES if f.name == "fig4_valve_signals")
    opened: list[Any] = []
    original = plt.subplots

    def recording(*args: Any, **kwargs: Any) -> Any:
        fig, axes = original(*args, **kwargs)
        opened.append(axes)
        return fig, axes

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(plt, "subplots", recording)
        patch.setattr(report, "TRACE_FIGURES", (figure,))
        report.plot_traces(all_traces(), tmp_path)
    assert np.shape(opened[0]) == (len(CONTROLLERS), 2)


def test_figures_are_numbered_after_the_paper_and_draw_traced_episodes() -> None:
    paper = {"4": {"case1-12mm"}, "5": {"case1-10mm", "case1-8mm", "case1-5mm"}, "6": {"case2"}, "7": {"case3"}, "8": {"case4"}}
    numbered: dict[str, set[str]] = {}
    for figure in report.TRACE_FIGURES:
        match = re.match(r"Fig\. (\d)", figure.caption)
        if match:
            numbered.setdefault(match.group(1), set()).update(figure.groups)
    assert numbered == paper
    traced_groups = {group.name for s in ("paper", "randomized-plants", "mismatch") for group in evaluation.groups(s, 1, 1, "fvvha_gym/ValveLift-v1")}
    assert set(evaluation.TRACED) <= traced_groups
    assert {group for figure in report.TRACE_FIGURES for group in figure.groups} == set(evaluation.TRACED)


def test_every_figure_the_shipped_report_shows_exists() -> None:
    shown = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", (ROOT / "agents" / "results" / "report.md").read_text())
    assert shown
    assert [name for name in shown if not (ROOT / "agents" / "results" / name).is_file()] == []


def test_a_signal_switching_between_the_stops_reads_as_its_mean_inside_its_envelope() -> None:
    time = np.arange(100) * 2e-4
    switching = np.where(np.arange(100) % 2 == 0, 10.0, -10.0)
    mean, low, high = report.running_band(time, switching)
    assert np.all(np.abs(mean[10:-10]) <= 1.0)
    assert np.all(low == -10.0) and np.all(high == 10.0)


def test_an_episode_that_ended_early_is_marked_and_the_reference_spans_the_whole_cycle(tmp_path: Path) -> None:
    figure = next(f for f in report.TRACE_FIGURES if f.name == "fig4_case1_12mm")
    traces = {name: synthetic_trace(i) for i, name in enumerate(CONTROLLERS)}
    # The first controller, whose trace would otherwise give the reference, ends in the second cycle.
    short = traces["bif"]
    cut = len(short.time) // 2
    traces["bif"] = Trace(short.time[:cut], short.reference[:cut], short.lift[:cut], short.command[:cut], short.spool[:cut], termination="lift_error")
    kept: list[Any] = []
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(report, "TRACE_FIGURES", (figure,))
        patch.setattr(plt, "close", lambda fig=None: kept.append(fig))
        report.plot_traces({"case1-12mm": traces}, tmp_path)
    single, whole, error = kept[0].axes
    for axis, ended in ((single, "before this cycle"), (whole, "(lift_error)"), (error, "before this cycle")):
        notes = [t.get_text() for t in axis.texts]
        assert any("episode ended early" in n and "bif: ended at 0.150 s" in n and ended in n for n in notes), notes
    reference = next(line for line in whole.get_lines() if line.get_label() == "reference x_1d")
    assert reference.get_xdata()[-1] == pytest.approx(traces["pid"].time[-1])
    markers = [line for line in whole.get_lines() if line.get_marker() == "X"]
    assert len(markers) == 1 and markers[0].get_xdata()[0] == pytest.approx(short.time[cut - 1])
    plt.close(kept[0])
