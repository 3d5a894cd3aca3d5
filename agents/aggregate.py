"""Aggregates over the training seeds of a configuration: interval estimates
of the mean and the interquartile mean (IQM) of per-episode scores, paired
ratios against a baseline on the same episodes, and the summary section of
the report that opens with them.

A configuration's scores form a matrix of runs (training seeds) x episodes
(the evaluation set's episodes, the same for every controller). Intervals are
rliable's stratified bootstrap with the episodes resampled too
(``task_bootstrap``), so that they cover both the spread over training seeds
and the finite sample of episodes; an analytic baseline is one run.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from rliable import library as rly
from scipy.stats import trim_mean

import fvvha_gym

from .evaluation import EVALUATION_SETS, EpisodeResult

#: Bootstrap resamples of the aggregate intervals (rliable's default of 50 000
#: takes half a minute per row; its bounds move by about 1 % of the value).
REPS = 2_000
#: Bootstrap resamples of the paired ratios (vectorized, cheap).
PAIRED_REPS = 20_000
CONFIDENCE = 0.95


def score_matrix(results: Sequence[EpisodeResult], runs: int, key: str) -> np.ndarray:
    """Seed-major episode results -> (runs, episodes) values of `key`."""
    values = np.array([getattr(r, key) for r in results], dtype=float)
    if runs < 1 or len(values) % runs:
        raise ValueError(f"{len(values)} episode results do not split into {runs} runs")
    return values.reshape(runs, -1)


def mean_and_iqm(matrix: np.ndarray) -> np.ndarray:
    """Mean and interquartile mean over all entries."""
    return np.array([matrix.mean(), trim_mean(matrix, 0.25, axis=None)])


def interval_estimates(matrix: np.ndarray, seed: int) -> dict[str, float]:
    """Point estimates and 95 % stratified-bootstrap intervals of the mean and
    IQM over the episodes that every run finished with a score (an episode that
    fails in its first cycle has none; the failure rate counts it)."""
    matrix = matrix[:, np.isfinite(matrix).all(axis=0)]
    if matrix.size == 0:
        nan = float("nan")
        return dict.fromkeys(("mean", "mean_low", "mean_high", "iqm", "iqm_low", "iqm_high"), nan)
    # rliable draws its resamples from numpy's global generator
    # (StratifiedBootstrap.update_indices calls np.random.choice) whatever
    # random_state says, so the intervals would depend on what drew from it
    # before (torch, SB3, an earlier row); the global state is seeded here
    # and given back afterwards.
    global_state = np.random.get_state()
    np.random.seed(seed)
    with warnings.catch_warnings():
        # arch warns that the RandomState rliable hands it will be replaced by a Generator.
        warnings.simplefilter("ignore", FutureWarning)
        try:
            points, intervals = rly.get_interval_estimates(
                {"x": matrix},
                mean_and_iqm,
                task_bootstrap=True,
                reps=REPS,
                confidence_interval_size=CONFIDENCE,
                random_state=np.random.RandomState(seed),
            )
        finally:
            np.random.set_state(global_state)
    (mean, iqm), ((mean_low, iqm_low), (mean_high, iqm_high)) = points["x"], intervals["x"]
    return {
        "mean": float(mean),
        "mean_low": float(mean_low),
        "mean_high": float(mean_high),
        "iqm": float(iqm),
        "iqm_low": float(iqm_low),
        "iqm_high": float(iqm_high),
    }


def paired_ratio(candidate: np.ndarray, reference: np.ndarray, seed: int) -> tuple[float, float, float]:
    """Mean of `candidate` (runs x episodes) over the mean of `reference`
    (episodes) on the same episodes, with a 95 % interval of a bootstrap that
    resamples the episodes (the same ones for both) and the candidate's runs."""
    keep = np.isfinite(reference) & np.isfinite(candidate).all(axis=0)
    a, b = candidate[:, keep], reference[keep]
    if a.shape[1] == 0 or b.mean() == 0:
        return float("nan"), float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    episodes = rng.integers(0, a.shape[1], size=(PAIRED_REPS, a.shape[1]))
    runs = rng.integers(0, a.shape[0], size=(PAIRED_REPS, a.shape[0]))
    per_run = a[:, episodes].mean(axis=2)  # (runs, reps): each run's mean over the resampled episodes
    candidate_means = np.take_along_axis(per_run.T, runs, axis=1).mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        # A resample may hold only zeros of the reference (landings too soft to register).
        ratios = candidate_means / b[episodes].mean(axis=1)
    low, high = np.nanpercentile(np.where(np.isfinite(ratios), ratios, np.nan), [2.5, 97.5])
    return float(a.mean() / b.mean()), float(low), float(high)


def aggregate_row(
    controller: str, evaluation_set: str, results: Sequence[EpisodeResult], runs: int, env_id: str, seed: int
) -> dict[str, Any]:
    """The report row of a configuration (all its seeds) on one evaluation set."""
    rms = score_matrix(results, runs, "rms_error_mm")
    estimates = interval_estimates(rms, seed)
    column = lambda key: np.array([getattr(r, key) for r in results], dtype=float)  # noqa: E731
    finite_mean = lambda values: float(values[np.isfinite(values)].mean()) if np.isfinite(values).any() else float("nan")  # noqa: E731
    max_errors = column("max_abs_error_mm")
    return {
        "controller": controller,
        "evaluation_set": evaluation_set,
        "episodes": len(results),
        "max_abs_error_mm": float(np.nanmax(max_errors)) if np.isfinite(max_errors).any() else float("nan"),
        "rms_error_mm": estimates["mean"],
        "rms_error_mm_ci_low": estimates["mean_low"],
        "rms_error_mm_ci_high": estimates["mean_high"],
        "rms_error_mm_iqm": estimates["iqm"],
        "rms_error_mm_iqm_ci_low": estimates["iqm_low"],
        "rms_error_mm_iqm_ci_high": estimates["iqm_high"],
        "seating_velocity_m_s": finite_mean(column("seating_velocity_m_s")),
        "seating_velocity_m_s_worst": float(np.nanmax(column("seating_velocity_m_s"))) if np.isfinite(column("seating_velocity_m_s")).any() else float("nan"),
        "delay_deg": finite_mean(column("delay_deg")),
        "valve_effort": finite_mean(column("valve_effort")),
        "failure_rate": float(np.mean([r.failed for r in results])),
        "seeds": runs,
        "env_id": env_id,
        "late_closing_ms_worst": worst(column("late_closing_ms")),
        "late_closing_deg_worst": worst(column("late_closing_deg")),
        "bounce_mm_worst": worst(column("bounce_mm")),
        "spec_met_rate": finite_mean(column("spec_met_share")),
        "normalized_score": normalized(results, env_id) if evaluation_set == "paper" else float("nan"),
    }


def worst(values: np.ndarray) -> float:
    return float(np.nanmax(values)) if np.isfinite(values).any() else float("nan")


def normalized(results: Sequence[EpisodeResult], env_id: str) -> float:
    """The mean normalized score (0 = BIF, 100 = the oracle;
    :func:`fvvha_gym.normalized_score`) over the `paper` set's episode groups
    that have a reference score (its steady cases), each scored by its mean
    RMS; NaN where none has (ids without reference scores). The `mismatch`
    set's groups run random cycles, not the oracle's steady ones: no score."""
    try:
        scored = fvvha_gym.reference_scores(env_id)
    except fvvha_gym.InvalidInputError:
        return float("nan")
    by_group: dict[str, list[float]] = {}
    for r in results:
        if r.group in scored and math.isfinite(r.rms_error_mm):
            by_group.setdefault(r.group, []).append(r.rms_error_mm)
    if not by_group:
        return float("nan")
    return float(np.mean([fvvha_gym.normalized_score(group, float(np.mean(rms)), env_id) for group, rms in by_group.items()]))


#: The baselines every configuration is compared with.
BASELINES = ("bif", "bif+ilc")


def paired_comparisons(
    results: Mapping[str, Mapping[str, Sequence[EpisodeResult]]], learned: Mapping[str, int], seed: int
) -> list[dict[str, Any]]:
    """Each learned configuration (name -> its number of seeds) against each
    baseline on each set, paired on the episodes: ratios of mean RMS error and
    of mean seating velocity, with intervals, and failures."""
    rows = []
    for name, k in learned.items():
        for baseline in (b for b in BASELINES if b in results):
            for evaluation_set, episodes in results[name].items():
                reference = results[baseline].get(evaluation_set)
                if reference is None:
                    continue
                row = {"controller": name, "baseline": baseline, "evaluation_set": evaluation_set, "seeds": k}
                for key, label in (("rms_error_mm", "rms_ratio"), ("seating_velocity_m_s", "seating_ratio")):
                    ratio = paired_ratio(score_matrix(episodes, k, key), score_matrix(reference, 1, key)[0], seed)
                    row[label], row[f"{label}_ci_low"], row[f"{label}_ci_high"] = ratio
                seating = lambda results: float(np.nanmean([r.seating_velocity_m_s for r in results])) if any(np.isfinite(r.seating_velocity_m_s) for r in results) else float("nan")  # noqa: E731
                row["seating_m_s"], row["baseline_seating_m_s"] = seating(episodes), seating(reference)
                # Rates: a configuration's episodes are its seeds times the baseline's.
                row["failure_rate"] = float(np.mean([r.failed for r in episodes]))
                row["baseline_failure_rate"] = float(np.mean([r.failed for r in reference]))
                rows.append(row)
    return rows


def ratio_text(ratio: float, low: float, high: float, baseline: str) -> str:
    """A ratio as "0.42x BIF (0.38-0.47)"; ratios are never turned into percentages."""
    if not math.isfinite(ratio):
        return "-"
    digits = 2 if ratio < 10 else 1
    return f"{ratio:.{digits}f}x {baseline.upper()} ({low:.{digits}f}-{high:.{digits}f})"


def summary_lines(comparisons: Sequence[Mapping[str, Any]]) -> list[str]:
    """The table that opens the report: configuration x evaluation set, RMS
    ratio to BIF and to BIF+ILC with their paired 95 % intervals; then one
    verdict line per configuration that names every set where it is worse."""
    sets = [s for s in EVALUATION_SETS if any(c["evaluation_set"] == s for c in comparisons)]
    names = list(dict.fromkeys(c["controller"] for c in comparisons))
    find = lambda name, baseline, s: next((c for c in comparisons if (c["controller"], c["baseline"], c["evaluation_set"]) == (name, baseline, s)), None)  # noqa: E731
    lines = [
        "RMS lift error of each learned configuration (all its seeds) over that of the baseline on the same",
        "episodes, with paired 95 % bootstrap intervals (episodes and seeds resampled); below 1 is better.",
        "",
        "| configuration | seeds | " + " | ".join(f"`{s}` vs BIF | `{s}` vs BIF+ILC" for s in sets) + " |",
        "|---|---:|" + "---|---|" * len(sets),
    ]
    for name in names:
        cells = []
        for s in sets:
            for baseline in BASELINES:
                c = find(name, baseline, s)
                cells.append(ratio_text(c["rms_ratio"], c["rms_ratio_ci_low"], c["rms_ratio_ci_high"], baseline) if c else "-")
        seeds = next(c["seeds"] for c in comparisons if c["controller"] == name)
        lines.append(f"| {name} | {seeds} | " + " | ".join(cells) + " |")
    lines += ["", "Verdicts (\"better\"/\"worse\": the whole interval below/above 1; seating: the hardest landing per episode, mean ratio):", ""]
    for name in names:
        lines.append(f"- **{name}**: " + verdict([c for c in comparisons if c["controller"] == name]))
    return lines + [""]


def verdict(rows: Sequence[Mapping[str, Any]]) -> str:
    """One line over every set and baseline: where better, where worse, where not distinguishable."""
    better, worse, unclear, notes = [], [], [], []
    for c in rows:
        where = f"`{c['evaluation_set']}` ({ratio_text(c['rms_ratio'], c['rms_ratio_ci_low'], c['rms_ratio_ci_high'], c['baseline'])})"
        if not math.isfinite(c["rms_ratio"]):
            unclear.append(where)
        elif c["rms_ratio_ci_high"] < 1:
            better.append(where)
        elif c["rms_ratio_ci_low"] > 1:
            worse.append(where)
        else:
            unclear.append(where)
        # A baseline that never lands (its valve never opens) has no seating ratio: the means say it.
        harder = c["seating_ratio_ci_low"] > 1 if math.isfinite(c["seating_ratio"]) else c["seating_m_s"] > c["baseline_seating_m_s"]
        if harder:
            notes.append(f"lands harder than {c['baseline'].upper()} on `{c['evaluation_set']}` ({c['seating_m_s']:.2f} vs {c['baseline_seating_m_s']:.2f} m/s)")
        if c["failure_rate"] > c["baseline_failure_rate"]:
            notes.append(f"fails more often than {c['baseline'].upper()} on `{c['evaluation_set']}` (failure rate {c['failure_rate']:.2f} vs {c['baseline_failure_rate']:.2f})")
    parts = [f"better on {', '.join(better)}" if better else "better nowhere"]
    parts.append(f"WORSE on {', '.join(worse)}" if worse else "worse nowhere")
    if unclear:
        parts.append(f"not distinguishable on {', '.join(unclear)}")
    return "; ".join(parts + notes) + "."


#: The targets the project sets for its learned controllers.
TARGET_SETS = ("paper", "randomized-plants", "mismatch")
#: Landing bounds of the targets: the mean of each episode's hardest landing [m/s],
#: absolute and over BIF's.
TARGET_LANDING_M_S = 0.5
TARGET_LANDING_OVER_BIF_M_S = 0.1
#: How much later than BIF the best configuration may close, worst over a set's episodes [ms].
TARGET_LATE_CLOSING_OVER_BIF_MS = 1.0
#: The moonshot: this fraction of BIF's RMS error on these sets, under the same landing bound.
MOONSHOT_RATIO = 0.5
MOONSHOT_SETS = ("randomized-plants", "mismatch")
TARGET_TRAIN_MINUTES = 30.0


def best_configuration(comparisons: Sequence[Mapping[str, Any]]) -> str | None:
    """The learned configuration with the lowest geometric mean of its RMS
    ratios to BIF over the target sets it was evaluated on (None without comparisons)."""
    scores: dict[str, list[float]] = {}
    for c in comparisons:
        if c["baseline"] == "bif" and c["evaluation_set"] in TARGET_SETS:
            scores.setdefault(c["controller"], []).append(c["rms_ratio"])
    finite = {name: float(np.exp(np.mean(np.log(v)))) for name, v in scores.items() if all(math.isfinite(x) and x > 0 for x in v)}
    return min(finite, key=finite.__getitem__) if finite else None


def targets(
    rows: Sequence[Mapping[str, Any]], comparisons: Sequence[Mapping[str, Any]], wall_seconds: Mapping[str, Sequence[float]]
) -> list[dict[str, Any]]:
    """Each target with the measured numbers it was judged on and whether it is met."""
    row = lambda name, s: next((r for r in rows if (r["controller"], r["evaluation_set"]) == (name, s)), None)  # noqa: E731
    out: list[dict[str, Any]] = []
    best = best_configuration(comparisons)
    moonshot: dict[str, bool] = {}
    moonshot_measured: list[str] = []
    if best is not None:
        for s in TARGET_SETS:
            mine, bif = row(best, s), row("bif", s)
            paired = next((c for c in comparisons if (c["controller"], c["baseline"], c["evaluation_set"]) == (best, "bif", s)), None)
            if mine is None or bif is None or paired is None:
                continue
            landing, bif_landing = mine["seating_velocity_m_s"], bif["seating_velocity_m_s"]
            landing_ok = landing <= TARGET_LANDING_M_S and landing <= bif_landing + TARGET_LANDING_OVER_BIF_M_S
            checks = {
                "paired RMS ratio's interval below 1": paired["rms_ratio_ci_high"] < 1,
                f"mean hardest landing <= {TARGET_LANDING_M_S} m/s": landing <= TARGET_LANDING_M_S,
                f"mean hardest landing <= BIF's + {TARGET_LANDING_OVER_BIF_M_S} m/s": landing <= bif_landing + TARGET_LANDING_OVER_BIF_M_S,
                "failure rate not above BIF's": mine["failure_rate"] <= bif["failure_rate"],
                "spec pass rate not below BIF's": not mine["spec_met_rate"] < bif["spec_met_rate"],
                f"worst late closing <= BIF's + {TARGET_LATE_CLOSING_OVER_BIF_MS} ms": not mine["late_closing_ms_worst"] > bif["late_closing_ms_worst"] + TARGET_LATE_CLOSING_OVER_BIF_MS,
            }
            out.append(
                {
                    "target": f"best learned configuration ({best}) better than BIF on `{s}`",
                    "measured": (
                        f"RMS {mine['rms_error_mm']:.4f} mm vs BIF {bif['rms_error_mm']:.4f}, paired "
                        f"{ratio_text(paired['rms_ratio'], paired['rms_ratio_ci_low'], paired['rms_ratio_ci_high'], 'bif')}; mean hardest landing "
                        f"{landing:.3f} vs BIF {bif_landing:.3f} m/s; failure rate {mine['failure_rate']:.2f} vs BIF {bif['failure_rate']:.2f}; "
                        f"spec pass rate {mine['spec_met_rate']:.2f} vs BIF {bif['spec_met_rate']:.2f}; worst late closing "
                        f"{mine['late_closing_ms_worst']:.1f} vs BIF {bif['late_closing_ms_worst']:.1f} ms"
                    ),
                    "checks": checks,
                    "met": all(checks.values()),
                }
            )
            if s in MOONSHOT_SETS:
                moonshot[f"RMS <= {MOONSHOT_RATIO}x BIF on `{s}`"] = paired["rms_ratio"] <= MOONSHOT_RATIO
                moonshot[f"landing bound on `{s}`"] = landing_ok
                moonshot_measured.append(f"`{s}` {ratio_text(paired['rms_ratio'], paired['rms_ratio_ci_low'], paired['rms_ratio_ci_high'], 'bif')}, landing {landing:.3f} m/s")
    if moonshot:
        out.append(
            {
                "target": f"moonshot: the best learned configuration ({best}) at <= {MOONSHOT_RATIO}x BIF's RMS on {', '.join(f'`{s}`' for s in MOONSHOT_SETS)} under the landing bound",
                "measured": "; ".join(moonshot_measured),
                "checks": moonshot,
                "met": all(moonshot.values()),
            }
        )
    ilc = [c for c in comparisons if c["controller"] == "residual-ilc" and c["baseline"] == "bif+ilc"]
    if ilc:
        worse = [c for c in ilc if c["rms_ratio_ci_low"] > 1]
        out.append(
            {
                "target": "`residual-ilc` not worse than BIF+ILC on any set (paired interval)",
                "measured": "; ".join(f"`{c['evaluation_set']}` {ratio_text(c['rms_ratio'], c['rms_ratio_ci_low'], c['rms_ratio_ci_high'], 'bif+ilc')}" for c in ilc),
                "checks": {f"not worse on `{c['evaluation_set']}`": c["rms_ratio_ci_low"] <= 1 for c in ilc},
                "met": not worse,
            }
        )
    if wall_seconds:
        longest = max(max(v) for v in wall_seconds.values())
        out.append(
            {
                "target": f"every run trains in <= {TARGET_TRAIN_MINUTES:.0f} min",
                "measured": "; ".join(f"{name}: " + ", ".join(f"{w / 60:.1f}" for w in v) + " min" for name, v in wall_seconds.items()),
                "checks": {"longest run": longest <= TARGET_TRAIN_MINUTES * 60},
                "met": longest <= TARGET_TRAIN_MINUTES * 60,
            }
        )
    return out


def target_lines(judged: Sequence[Mapping[str, Any]]) -> list[str]:
    if not judged:
        return []
    lines = ["## Targets", ""]
    for t in judged:
        missed = [name for name, ok in t["checks"].items() if not ok]
        state = "met" if t["met"] else "NOT met (" + "; ".join(missed) + ")"
        lines.append(f"- {t['target']}: **{state}**. Measured: {t['measured']}.")
    return lines + [""]
