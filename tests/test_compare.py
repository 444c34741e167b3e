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
