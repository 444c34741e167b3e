"""`eospp compare` writes runs.csv for every planner and the comparison table."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from eospp import cli
from eospp.experiments.runner import read_runs_csv

PLANNERS = ("eospp", "baseline", "orca", "cbf", "capt")
SCENARIOS = ("obstacle-blocking", "wind")


def test_compare_writes_runs_csv_for_every_planner_and_a_markdown_table(tmp_path, capsys):
    pytest.importorskip("pyrvo")  # orca
    pytest.importorskip("qpsolvers")  # cbf
    out = tmp_path / "D"
    code = cli.main(["compare", "--planners", ",".join(PLANNERS), "--scenarios",
                     ",".join(SCENARIOS), "--runs", "2", "--generations", "30", "--out",
                     str(out)])
    assert code == 0
    rows = read_runs_csv(out / "runs.csv")
    cells = {(r["scenario"], r["planner"]) for r in rows}
    assert cells == {(s, p) for s in SCENARIOS for p in PLANNERS}
    assert len(rows) == 2 * len(SCENARIOS) * len(PLANNERS)
    assert all(r["error"] == "" for r in rows)
    table = (out / "comparison.md").read_text(encoding="utf-8")
    assert "| Scenario | Planner | Runs | Success | Success 95 % CI |" in table
    assert "Compute ms/step median" in table
    for p in PLANNERS:
        assert f"| {p} |" in table
    assert (out / "comparison.csv").exists() and (out / "comparison.png").stat().st_size > 0
    assert "| wind | capt |" in capsys.readouterr().out


def test_compare_rejects_an_unknown_planner_before_running(tmp_path, capsys):
    code = cli.main(["compare", "--planners", "eospp,rrt", "--scenarios", "calm", "--runs",
                     "1", "--out", str(tmp_path / "D")])
    assert code == 2
    assert "unknown planner 'rrt'" in capsys.readouterr().err
    assert not (tmp_path / "D").exists()


def test_a_2d_only_planner_on_a_3d_scenario_is_an_n_a_cell(tmp_path, capsys):
    pytest.importorskip("pyrvo")  # orca, 2D only
    out = tmp_path / "D"
    assert cli.main(["compare", "--planners", "capt,orca", "--scenarios", "3d-calm",
                     "--runs", "1", "--out", str(out)]) == 0
    rows = read_runs_csv(out / "runs.csv")
    assert {(r["scenario"], r["planner"]) for r in rows} == {("3d-calm", "capt")}
    assert rows[0]["outcome"] == "success"
    table = (out / "comparison.md").read_text(encoding="utf-8")
    assert "| 3d-calm | orca | n/a | n/a |" in table
    assert "| 3d-calm | orca | n/a |" in capsys.readouterr().out
    csv_rows = (out / "comparison.csv").read_text().splitlines()
    orca = next(line for line in csv_rows if line.startswith("3d-calm,orca,"))
    assert set(orca.split(",")[2:]) == {"n/a"}
    assert "applicable" not in csv_rows[0]  # the 2D table's columns are as they were


def test_comparison_table_and_csv_write_n_a_for_a_cell_not_run():
    from eospp.experiments.compare import (
        comparison_csv,
        comparison_markdown,
        not_applicable_row,
        summarize_comparison,
    )

    (row,) = summarize_comparison([], {}, cells=[("3d-city", "cbf")])
    assert not row.applicable and row.runs == 0
    assert not not_applicable_row("3d-city", "cbf").applicable
    line = comparison_markdown([row]).splitlines()[2]
    assert line.startswith("| 3d-city | cbf | n/a |") and line.count("n/a") == 19
    assert comparison_csv([row]).splitlines()[1].endswith(",n/a,n/a")


class Crash:
    """A planner that fails with an error at its first step (a cell of error runs)."""

    dimensions = (2, 3)

    def __init__(self, scenario, rng, budget) -> None:
        pass

    def plan(self, observation):
        raise RuntimeError("this planner always fails")


def _short_scenario(path) -> str:
    """calm with max_steps = 2: every run times out."""
    from eospp.scenario import builtin_text

    text = builtin_text("calm").replace("max_steps = 500", "max_steps = 2")
    path.write_text(text.replace('name = "calm"', 'name = "short"'), encoding="utf-8")
    return str(path)


def _compare(tmp_path, planners: str, scenarios: str, *extra: str) -> str:
    out = tmp_path / "D"
    assert cli.main(["compare", "--planners", planners, "--scenarios", scenarios, "--runs",
                     "1", "--generations", "1", "--workers", "1", "--out", str(out),
                     *extra]) == 0
    assert (out / "comparison.png").stat().st_size > 0
    assert (out / "comparison.csv").exists()
    if "--sizes" in extra:
        assert (out / "sizes.png").stat().st_size > 0
    if "md,tex" in extra:
        assert (out / "comparison.tex").read_text().startswith("\\begin{tabular}")
    return (out / "comparison.md").read_text(encoding="utf-8")


def test_every_comparison_output_is_written_when_every_cell_is_n_a(tmp_path):
    pytest.importorskip("pyrvo")  # orca, 2D only
    table = _compare(tmp_path, "orca,orca-levels", "3d-calm")
    assert "| 3d-calm | orca | n/a |" in table and "| 3d-calm | orca-levels | n/a |" in table


def test_every_comparison_output_is_written_when_every_run_fails(tmp_path, monkeypatch):
    here = str(Path(__file__).parent)
    monkeypatch.syspath_prepend(here)
    monkeypatch.setenv("PYTHONPATH", here)  # the spawned worker imports test_compare:Crash
    table = _compare(tmp_path, "capt,test_compare:Crash", _short_scenario(tmp_path / "s.toml"))
    line = next(x for x in table.splitlines() if x.startswith("| short | capt |"))
    assert line.startswith("| short | capt | 1 | 0.00 (0/1) | [0.00, 0.79] | 0 | 0 | 1 |")
    crash = next(x for x in table.splitlines() if x.startswith("| short | test_compare:Crash"))
    assert "| 1 | 0.00 (0/1) (1 error) | [0.00, 0.79] |" in crash


def test_a_sweep_mixing_n_a_failed_and_successful_cells_is_drawn(tmp_path):
    pytest.importorskip("pyrvo")
    table = _compare(tmp_path, "capt,orca",
                     f"{_short_scenario(tmp_path / 's.toml')},calm,3d-calm")
    assert "| calm | capt | 1 | 1.00 (1/1) | [0.21, 1.00] |" in table
    assert "| 3d-calm | orca | n/a |" in table and "| short | orca | 1 | 0.00 (0/1) |" in table


def test_wilson_interval_matches_its_closed_form():
    from eospp.experiments.table import wilson_interval

    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(0, 1) == pytest.approx((0.0, 0.7935), abs=1e-4)
    assert wilson_interval(20, 20)[1] == 1.0 and wilson_interval(20, 20)[0] > 0.83
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_comparison_figure_writes_n_a_and_hatches_successes_with_violations():
    from dataclasses import replace

    from eospp.experiments.compare import (
        Distributions,
        Row,
        comparison_figure,
        not_applicable_row,
    )

    base = replace(not_applicable_row("calm", "a"), applicable=True, runs=4, successes=3,
                   success_rate=0.75, success_ci_low=0.3, success_ci_high=0.95,
                   plan_time_ms_median=1.0, plan_time_ms_p99=2.0)
    rows: list[Row] = [replace(base, successes_with_violations=1),
                       not_applicable_row("calm", "b")]
    fig = comparison_figure(rows, Distributions({"a": [1.1, 1.2, 1.3]}, {"a": [1.05]},
                                                {"a": [1.2, 0.9], "b": []}))
    top, middle, path, separation, bottom = fig.axes
    texts = [t.get_text() for t in top.texts]
    assert "n/a" in texts and "3/4" in texts
    bars = [p for p in top.patches if p.get_height() > 0]
    solid = [p.get_height() for p in bars if not p.get_hatch()]
    hatched = [v for p in bars if p.get_hatch() for v in (p.get_y(), p.get_height())]
    assert solid == pytest.approx([0.5]) and hatched == pytest.approx([0.5, 0.25])
    assert "no successful run" in [t.get_text() for t in middle.texts]  # planner b
    assert "no successful run" in [t.get_text() for t in path.texts]
    assert "no finished run" in [t.get_text() for t in separation.texts]
    assert len(separation.lines) > 1  # a box drawn for a, and the line at d_uav
    assert "n/a" in [t.get_text() for t in bottom.texts]
    assert bottom.get_yscale() == "log"
    empty = comparison_figure([not_applicable_row("calm", "b")])
    assert empty.axes[4].get_yscale() == "linear"


def test_a_size_sweep_whose_cells_are_all_n_a_writes_every_output(tmp_path):
    pytest.importorskip("pyrvo")  # orca, 2D only
    table = _compare(tmp_path, "orca,orca-levels", "3d-calm", "--sizes", "9,18", "--table",
                     "md,tex")
    assert "| 3d-calm@18 | orca | n/a |" in table
    assert "3d-calm@9 & orca & \\multicolumn{6}{c}{n/a}" in (tmp_path / "D" /
                                                            "comparison.tex").read_text()


def test_a_size_sweep_whose_runs_all_fail_writes_every_output(tmp_path, monkeypatch):
    here = str(Path(__file__).parent)
    monkeypatch.syspath_prepend(here)
    monkeypatch.setenv("PYTHONPATH", here)  # the spawned worker imports test_compare:Crash
    table = _compare(tmp_path, "capt,test_compare:Crash", _short_scenario(tmp_path / "s.toml"),
                     "--sizes", "4,9", "--table", "md,tex")
    assert "| short@9 | capt | 1 | 0.00 (0/1) |" in table
    assert "| short@4 | test_compare:Crash | 1 | 0.00 (0/1) (1 error) |" in table


def test_the_size_figure_draws_what_it_has_and_lists_what_it_has_not():
    from dataclasses import replace

    from eospp.experiments.compare import not_applicable_row, size_figure

    ok = replace(not_applicable_row("s@10", "a"), applicable=True, runs=2, successes=2,
                 success_rate=1.0, steps_mean=50.0, steps_std=2.0, makespan_lower_bound=45.0,
                 plan_time_ms_median=1.0, plan_time_ms_p99=3.0)
    rows = [ok, replace(ok, scenario="s@100", steps_mean=80.0, plan_time_ms_median=9.0),
            replace(ok, scenario="s@1000", steps_mean=math.nan, steps_std=math.nan),  # failed
            not_applicable_row("s@10", "b"), not_applicable_row("s@100", "b")]
    sizes = {"s@10": 10, "s@100": 100, "s@1000": 1000}
    left, right = size_figure(rows, sizes).axes
    assert left.get_xscale() == left.get_yscale() == "log"
    assert right.get_xscale() == right.get_yscale() == "log"
    shown = " ".join(t.get_text() for t in left.texts)
    assert "a N=1000" in shown and "b N=10" in shown
    assert [len(c.lines[0].get_xdata()) for c in right.containers
            if c.get_label() == "a"] == [3]  # the failed N is timed all the same
    assert [len(c.lines[0].get_xdata()) for c in left.containers
            if c.get_label() == "a"] == [2]
    empty_left, empty_right = size_figure(rows[3:], sizes).axes
    assert [t.get_text() for t in empty_left.texts] == ["no successful run"]
    assert [t.get_text() for t in empty_right.texts] == ["no step timed"]
    assert empty_left.get_yscale() == "linear"
