"""The numbers the README repeats from the pages, records and files that
measured them are theirs: the results table and the paired ratios
(``agents/results/report.json`` and ``report.md``, and the table of
``docs/agents-results.md``), the compute (the run records), the paper's
cases on the ``-v2`` controllers (``docs/controllers.md``), the times and
sizes of ``make demo`` and ``make setup`` (the Makefile) and the episode
lengths (the registered ids). Tables are parsed and compared cell by cell.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import gymnasium as gym
import pytest

import fvvha_gym  # noqa: F401  (registers the ids)

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
RESULTS = ROOT / "agents" / "results"
MAKEFILE = (ROOT / "Makefile").read_text()
#: The analytic controllers of the results tables; the other rows are learned configurations.
ANALYTIC = ("bif", "nobif", "pid", "bif+ilc")

Table = list[dict[str, str]]


def section(text: str, heading: str) -> str:
    """The text under the Markdown heading `heading` (its whole line), up to
    the next heading of the same or a higher level."""
    match = re.search(rf"^{re.escape(heading)}\s*$", text, re.MULTILINE)
    assert match, f"no heading {heading!r}"
    level = len(heading) - len(heading.lstrip("#"))
    end = re.compile(rf"^#{{1,{level}}}\s", re.MULTILINE).search(text, match.end())
    return text[match.end() : end.start() if end else len(text)]


def tables(text: str) -> list[Table]:
    """Every Markdown table of `text`, as rows keyed by the header cells."""
    found: list[Table] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("|") and i + 1 < len(lines) and re.fullmatch(r"\|[-:| ]+\|", lines[i + 1].strip()):
            header = cells(lines[i])
            rows = []
            i += 2
            while i < len(lines) and lines[i].startswith("|"):
                rows.append(dict(zip(header, cells(lines[i]), strict=True)))
                i += 1
            found.append(rows)
        else:
            i += 1
    return found


def cells(line: str) -> list[str]:
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


def one(pattern: str, text: str, where: str) -> tuple[str, ...]:
    """The groups of the one match of `pattern` in `text`: a space in it
    matches any run of whitespace, line ends included, and so does ``.``."""
    matches = re.findall(pattern.replace(" ", r"\s+"), text, re.DOTALL)
    assert len(matches) == 1, f"{where}: {len(matches)} matches of {pattern!r}"
    return matches[0] if isinstance(matches[0], tuple) else (matches[0],)


def agrees(quoted: str, measured: float) -> bool:
    """A number quoted to its own digits agrees with a measured one (itself
    given to two decimals) within half a unit of the quoted number's last digit."""
    digits = len(quoted.partition(".")[2])
    return abs(float(quoted) - measured) <= 0.5 * 10.0**-digits + 0.005


def v2_rows() -> dict[tuple[str, str], dict[str, object]]:
    rows = json.loads((RESULTS / "report.json").read_text())
    return {(r["controller"], r["evaluation_set"]): r for r in rows if r["env_id"].endswith("-v2")}


def results_cell(row: dict[str, object]) -> str:
    """A report.json row as the results tables print it."""
    return "{rms_error_mm:.2f} ({rms_error_mm_ci_low:.2f}-{rms_error_mm_ci_high:.2f}) / {seating_velocity_m_s:.2f} / {late_closing_ms_worst:.1f} / {spec_met_rate:.2f} / {failure_rate:.2f}".format(**row)


def results_tables() -> tuple[Table, Table]:
    readme = tables(section(README, "## Results"))[0]
    page = tables(section((ROOT / "docs" / "agents-results.md").read_text(), "## Results"))[0]
    return readme, page


def controller_of(row: dict[str, str]) -> str:
    return row["controller"].split(" (")[0]  # "residual-scale2 (1 seed)"


def test_the_results_tables_are_the_report_s_rows() -> None:
    rows = v2_rows()
    readme, page = results_tables()
    for table in (readme, page):
        for row in table:
            for column, cell in row.items():
                if column != "controller":
                    assert cell == results_cell(rows[(controller_of(row), column.strip("`"))]), (row["controller"], column)
    # The README's table is a part of the page's, cell for cell.
    by_controller = {controller_of(row): row for row in page}
    for row in readme:
        assert row.items() <= by_controller[controller_of(row)].items()


def paired_ratios() -> dict[tuple[str, str], tuple[str, str, str]]:
    """The ``-v2`` paired RMS ratios against BIF of report.md (its first
    table, the newest version's section): (configuration, set) -> ratio, low, high."""
    table = tables((RESULTS / "report.md").read_text())[0]
    ratios = {}
    for row in table:
        for column, cell in row.items():
            match = re.fullmatch(r"(\S+)x BIF \((\S+)-(\S+)\)", cell)
            if column.endswith(" vs BIF") and match:
                ratios[(row["configuration"], column.removesuffix(" vs BIF").strip("`"))] = match.groups()
    return ratios


def test_the_readme_paired_ratios_are_the_report_s() -> None:
    ratios = paired_ratios()
    residual, residual_ilc = ratios[("residual", "randomized-plants")], ratios[("residual-ilc", "randomized-plants")]
    quoted = one(r"\(([\d.]+)x, 95 % interval ([\d.]+)-([\d.]+); ([\d.]+)x, ([\d.]+)-([\d.]+)\)", README, "README held-out plants")
    assert quoted == (*residual, *residual_ilc)
    # "paired ratios 1.5-3.4x BIF" on the nominal sets, over the README table's configurations.
    learned = [controller_of(row) for row in results_tables()[0] if controller_of(row) not in ANALYTIC]
    nominal = [float(ratios[(name, s)][0]) for name in learned for s in ("paper", "random", "mismatch")]
    low, high = one(r"paired ratios ([\d.]+)-([\d.]+)x BIF", README, "README nominal ratios")
    assert agrees(low, min(nominal)) and agrees(high, max(nominal))


def test_the_readme_landings_are_the_report_s() -> None:
    rows = v2_rows()
    learned = [controller_of(row) for row in results_tables()[0] if controller_of(row) not in ANALYTIC]
    bound = float(one(r"Landings are within the (\S+) m/s bound", README, "README landings")[0])
    over = {(name, s) for (name, s), row in rows.items() if name in learned and row["seating_velocity_m_s"] > bound}
    named = one(r"bound except `([\w-]+)` on `([\w-]+)`", README, "README landings")
    assert over == {named}


def test_the_readme_compute_is_the_run_records() -> None:
    minutes = [json.loads(path.read_text())["wall_seconds"] / 60 for path in sorted(RESULTS.glob("v2*/*/seed*/run.json"))]
    runs, total, wall = one(r"(\d+) runs, (\d+) min of training in about (\d+) min", README, "README compute")
    fastest, slowest = one(r"\(([\d.]+)-([\d.]+) min a run\)", README, "README compute")
    assert int(runs) == len(minutes)
    assert int(total) == round(sum(minutes))
    assert (fastest, slowest) == (f"{round(min(minutes), 1)}", f"{round(max(minutes), 1)}")
    compute = section((ROOT / "docs" / "agents-results.md").read_text(), "## Compute")
    measured_total, measured_wall = one(r"([\d.]+) min of training in about (\d+) min of wall time", compute, "agents-results compute")
    assert measured_total == f"{sum(minutes):.1f}" and measured_wall == wall


def controllers_tables() -> tuple[Table, Table]:
    page = (ROOT / "docs" / "controllers.md").read_text()
    noise = tables(section(page, "### Sensor noise against tracking"))[0]
    v2_cases = tables(section(page, "### The paper's cases on the `-v2` controllers"))[0]
    return noise, v2_cases


def case(table: Table, name: str, lift: str, controller: str) -> dict[str, str]:
    (row,) = [r for r in table if (r["case"], r["lift mm"], r["controller"]) == (name, lift, controller)]
    return row


def test_the_readme_bif_figures_are_the_controllers_page_s() -> None:
    noise, v2_cases = controllers_tables()
    bif = case(v2_cases, "case1", "12", "bif")
    error, ideal, landing = one(r"BIF (\S+) mm max error at 12 mm and 1200 r/min \(paper: about 1 mm; (\S+) mm on ideal sensors\), landing at (\S+) m/s", README, "README paper cases")
    assert error == f"{float(bif['max abs error mm']):.2f}"
    assert landing == f"{float(bif['seating velocity m/s']):.2f}"
    # Ideal sensors: the same controller (model estimator, noise-matched gains) without noise.
    (noise_free,) = [r for r in noise if (r["controller"], r["estimator"]) == ("bif", "model")]
    assert ideal == noise_free["0/0"].split()[0]


def test_bif_and_nobif_are_as_close_as_the_readme_says() -> None:
    _, v2_cases = controllers_tables()
    (percent,) = one(r"BIF and noBIF within (\d+) %", README, "README BIF against noBIF")
    lifts = [("case1", lift) for lift in ("12", "10", "8", "5")] + [("case2", "12")]
    for name, lift in lifts:
        errors = [float(case(v2_cases, name, lift, c)["max abs error mm"]) for c in ("bif", "nobif")]
        assert max(errors) / min(errors) <= 1 + int(percent) / 100, (name, lift, errors)


def test_the_demo_s_times_are_the_makefile_s_and_add_up() -> None:
    (cell,) = [row["time, disk (2-core machine)"] for row in tables(section(README, "## Two commands"))[0] if row["command"] == "`make demo`"]
    fresh, _, setup, after = one(r"about (\S+) min and (\S+) GB from a fresh clone \((\S+) min of it the set-up\); (\S+) min after", cell, "README demo")
    assert one(r"About (\S+) min from a fresh clone \((\S+) of them the set-up\), (\S+) min after", MAKEFILE, "Makefile demo") == (fresh, setup, after)
    (phase_setup,) = one(r"demo 1/3: set-up \(about (\S+) min from a fresh clone", MAKEFILE, "Makefile demo 1/3")
    (train,) = one(r"demo 2/3: [^\"]*\(about (\S+) min\)", MAKEFILE, "Makefile demo 2/3")
    (evaluate,) = one(r"demo 3/3: [^\"]*\(about (\S+) min\)", MAKEFILE, "Makefile demo 3/3")
    assert phase_setup == setup
    # Once set up, the set-up phase does nothing: the other two are the time after.
    assert float(train) + float(evaluate) == pytest.approx(float(after), abs=0.5)
    assert float(setup) + float(after) == pytest.approx(float(fresh), abs=0.5)


def test_the_quick_tests_take_the_makefile_s_time() -> None:
    (readme,) = one(r"`make test-quick` \(the edit loop: Rust unit tests and the Python tests not marked slow, about ([\d.]+) min\)", README, "README test-quick")
    assert one(r"# For the edit loop, about ([\d.]+) min once built", MAKEFILE, "Makefile test-quick") == (readme,)


def test_the_venv_sizes_are_the_makefile_s() -> None:
    readme = one(r"a download of about ([\d.]+) GB,.*?CUDA libraries \(([\d.]+) GB\): a `.venv` of about ([\d.]+) GB;.*?a `.venv` of about ([\d.]+) GB", README, "README .venv")
    makefile = one(r"a download of about ([\d.]+) GB.*?CUDA libraries \(([\d.]+) GB\): a .venv of about ([\d.]+) GB;.*?a .venv of about ([\d.]+) GB", MAKEFILE.replace("\n#", ""), "Makefile .venv")
    assert readme == makefile


def test_the_readme_episode_lengths_are_the_registered_ones() -> None:
    readme = tables(section(README, "## Environments"))[0]
    page = tables(section((ROOT / "docs" / "environments.md").read_text(), "## Ids"))[0]
    listed = {row["id (`-v3` to `-v0`)"].strip("`"): row["max_episode_steps"] for row in page}
    for row in readme:
        env_id = row["id (`-v3` to `-v0`)"].strip("`")
        steps = int(row["steps per episode"])
        assert int(listed[env_id]) == steps, env_id
        for version in ("v3", "v2", "v1", "v0"):
            assert gym.spec(env_id.replace("-v3", f"-{version}")).max_episode_steps == steps, (env_id, version)


def test_the_helpers_find_a_wrong_number() -> None:
    # The parsing these tests rest on: a changed cell or figure is seen.
    text = "## A\n\n| controller | `paper` |\n|---|---|\n| bif | 0.53 (0.50-0.55) / 0.27 / 20.6 / 0.00 / 0.00 |\n\n## B\n\nBIF 1.90 mm\n"
    (table,) = tables(section(text, "## A"))
    row = {"rms_error_mm": 0.5276, "rms_error_mm_ci_low": 0.5048, "rms_error_mm_ci_high": 0.5518, "seating_velocity_m_s": 0.2717, "late_closing_ms_worst": 20.6, "spec_met_rate": 0.0, "failure_rate": 0.0}
    assert table[0]["`paper`"] == results_cell(row)
    assert table[0]["`paper`"] != results_cell({**row, "seating_velocity_m_s": 0.2817})
    assert "BIF" not in section(text, "## A") and one(r"BIF (\S+) mm", text, "text") == ("1.90",)
    assert agrees("1.5", 1.51) and agrees("3.4", 3.35) and not agrees("1.5", 1.62)
    with pytest.raises(AssertionError):
        one(r"(\d) mm", "1 mm and 2 mm", "two numbers")


def test_the_normalized_scores_quoted_are_the_report_s() -> None:
    # The report's scores follow the shipped reference scores: a new oracle
    # needs a new report, and the pages quote what it gives.
    rows = v2_rows()
    score = lambda name: round(float(rows[(name, "paper")]["normalized_score"]))  # type: ignore[arg-type]  # noqa: E731
    page = (ROOT / "docs" / "agents-results.md").read_text()
    quoted = one(r"`residual` (-?\d+), `gains` (-?\d+), `residual-ilc` (-?\d+), `residual-scale2` (-?\d+); BIF\+ILC (-?\d+), PID (-?\d+)\. BIF itself scores (-?\d+)", page, "normalized scores")
    assert tuple(int(q) for q in quoted) == tuple(score(n) for n in ("residual", "gains", "residual-ilc", "residual-scale2", "bif+ilc", "pid", "bif"))
    learned = [score(n) for n in ("residual", "gains", "residual-ilc", "residual-scale2")]
    low, high = one(r"normalized scores are (-?\d+) to (-?\d+) \(0 = BIF", README, "README normalized scores")
    assert (int(low), int(high)) == (min(learned[:3]), max(learned[:3]))
