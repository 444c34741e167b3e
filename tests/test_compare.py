"""`eospp compare` writes runs.csv for every planner and the comparison table."""

from __future__ import annotations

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
    assert "| Scenario | Planner | Success |" in table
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
    assert line.startswith("| 3d-city | cbf | n/a |") and line.count("n/a") == 14
    assert comparison_csv([row]).splitlines()[1].endswith(",n/a,n/a")
