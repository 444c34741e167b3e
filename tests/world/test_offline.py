"""Offline planning (`[run] offline`, `eospp run --offline`): each step plans to the
preset's counted stopping rule, the clock is never consulted, and the record is a run
record like any other."""

from __future__ import annotations

import dataclasses
import itertools
import json

import numpy as np
import pytest

from eospp import cli
from eospp.optimizers.budget import Budget
from eospp.optimizers.es import MixedIntegerES
from eospp.planners.settings import OFFLINE_BUDGETS, Preset, offline_budget
from eospp.scenario import builtin_scenario, builtin_text
from eospp.world.loop import run


def _offline(name: str, max_steps: int | None = None, preset: Preset | None = None):
    sc = builtin_scenario(name)
    changes = {"offline": True} | ({} if max_steps is None else {"max_steps": max_steps})
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, **changes))
    return sc if preset is None else sc.with_planner(preset=preset)


def test_every_preset_declares_a_counted_offline_rule() -> None:
    assert set(OFFLINE_BUDGETS) == set(Preset)
    for preset in Preset:
        b = offline_budget(preset)
        assert b.seconds is None and b.generations is not None and b.patience is not None


def test_patience_stops_a_run_that_finds_no_better_best() -> None:
    b = Budget(generations=100, patience=3)
    never = b.deadline()
    assert b.reached(never, 10, 0, 1, stalled=2) is None
    assert b.reached(never, 10, 0, 1, stalled=3) == "converged"
    assert b.reached(never, 100, 0, 1, stalled=0) == "generations"
    s = Budget(generations=100, sweeps=4)
    assert s.reached(never, 4, 0, 1) is None  # a joint-ES generation count
    assert s.reached(never, 4, 0, 1, sweeps=True) == "generations"
    with pytest.raises(ValueError, match=r"Budget\.patience"):
        Budget(generations=1, patience=0)
    with pytest.raises(ValueError, match=r"Budget\.sweeps"):
        Budget(generations=1, sweeps=-1)


def test_the_es_stops_as_converged_once_its_best_stalls() -> None:
    from eospp.bench.common import scale_problem

    pb = scale_problem(9)
    es = MixedIntegerES()
    r = es.minimize(pb, Budget(generations=5000, patience=5), np.random.default_rng(0))
    assert r.message == "converged" and r.nit < 5000
    # the same stream to that point: without patience, as many generations give that best
    same = es.minimize(pb, Budget(generations=r.nit), np.random.default_rng(0))
    assert same.fun == r.fun and np.array_equal(same.levels, r.levels)


@pytest.mark.parametrize("name, preset", [("calm", None), ("scale-100", None),
                                          ("calm", Preset.PAPER), ("3d-calm", None)])
def test_offline_runs_repeat_and_never_read_the_clock_to_decide(monkeypatch, name, preset):
    sc = _offline(name, max_steps=12, preset=preset)
    first = run(sc, "eospp", seed=3)
    # The budget's clock leaps an hour at every reading: any decision taken on it (a
    # deadline, a predicted cost) would change the trajectory.
    leap = itertools.count(0.0, 3600.0)
    monkeypatch.setattr(Budget, "clock", lambda self: lambda: next(leap))
    second = run(sc, "eospp", seed=3)
    assert first.steps == second.steps == 12 or first.outcome == second.outcome
    assert np.array_equal(first.positions, second.positions)
    assert np.array_equal(first.generations, second.generations)
    assert first.generations.min() >= 1


def test_an_offline_scenario_refuses_a_time_budget() -> None:
    with pytest.raises(ValueError, match="budget: an offline scenario"):
        run(_offline("calm", 2), "eospp", budget=Budget(seconds=0.1))


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("eospp: error: ")
    return err


@pytest.mark.parametrize("extra", [["--budget-ms", "50"], ["--generations", "3"]])
def test_offline_with_a_budget_option_is_one_line_and_exit_2(capsys, extra):
    assert cli.main(["run", "--scenario", "calm", "--offline", *extra]) == 2
    assert f"{extra[0]}: --offline plans each step" in _one_line_error(capsys)


def test_a_file_with_offline_and_a_planner_budget_is_refused(tmp_path, capsys):
    toml = tmp_path / "o.toml"
    toml.write_text(builtin_text("calm").replace("[run]", "[run]\noffline = true", 1)
                    + "\n[planner]\nbudget_ms = 50\n")
    assert cli.main(["run", str(toml)]) == 2
    assert "run.offline: an offline run plans each step" in _one_line_error(capsys)
    toml.write_text(builtin_text("calm").replace("[run]", "[run]\noffline = 1", 1))
    assert cli.main(["run", str(toml)]) == 2
    assert "run.offline: must be true or false" in _one_line_error(capsys)
    toml.write_text(builtin_text("calm").replace("[run]", "[run]\noffline = true", 1))
    assert cli.main(["run", str(toml), "--budget-ms", "50"]) == 2
    assert "--budget-ms: the scenario's [run] offline = true" in _one_line_error(capsys)


def test_offline_file_runs_reports_time_and_memory_and_exports(tmp_path, capsys):
    from eospp.results.export import read_skyc
    from eospp.results.storage import load_result

    text = builtin_text("calm").replace("[run]", "[run]\noffline = true", 1)
    toml = tmp_path / "calm-offline.toml"
    toml.write_text(text)
    out = tmp_path / "o"
    assert cli.main(["run", str(toml), "--json", "--out", str(out), "--export",
                     "csv,skyc"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["outcome"] == "success" and summary["safety_violations"] == 0
    assert summary["budget"]["offline"] is True and summary["budget"]["seconds"] is None
    assert summary["planning"]["wall_s"] == pytest.approx(
        sum(summary["per_step"]["plan_time_ms"]) / 1000.0)
    assert summary["planning"]["peak_rss_mb"] > 10.0
    assert json.loads((out / "metrics.json").read_text())["planning"] == summary["planning"]
    assert len(read_skyc(out / "show.skyc")["swarm"]["drones"]) == 9
    assert (out / "safety.json").is_file()
    assert load_result(out / "trajectory.npz").steps == summary["steps"]
    # the same run by the option, in words
    assert cli.main(["run", "--scenario", "calm", "--offline"]) == 0
    assert "offline: planned in " in capsys.readouterr().out


def _grid_file(tmp_path, rows: int, cols: int):
    toml = tmp_path / f"grid-{rows}x{cols}.toml"
    toml.write_text(f"""name = "big"
[workspace]
bounds = [[0.0, 2000.0], [0.0, 2000.0]]
[swarm]
start = {{ kind = "grid", rows = {rows}, cols = {cols}, spacing = 2.0, center = [1000.0, 1000.0] }}
target = {{ kind = "grid", rows = {rows}, cols = {cols}, spacing = 4.0, center = [1000.0, 1000.0] }}
""")
    return toml


def test_the_loader_takes_20000_uavs_and_states_the_memory_of_more(tmp_path, capsys):
    from eospp.scenario import ScenarioError, load_scenario
    from eospp.scenario.reader import MAX_UAVS, estimated_memory_mb

    assert MAX_UAVS == 20_000
    assert len(load_scenario(_grid_file(tmp_path, 100, 200)).start_positions()) == 20_000
    big = _grid_file(tmp_path, 100, 201)
    need = estimated_memory_mb(20_100, 500) / 1024.0
    with pytest.raises(ScenarioError) as caught:
        load_scenario(big)
    assert str(caught.value) == (
        f"swarm.start: 20,100 points, more than the 20,000 eospp accepts (a run of 20,100 "
        f"UAVs over 500 steps needs about {need:.1f} GB of memory)")
    assert cli.main(["run", str(big)]) == 2
    err = _one_line_error(capsys)
    assert "20,100 points, more than the 20,000" in err and "GB of memory" in err
    assert estimated_memory_mb(40_000, 500) > 2 * estimated_memory_mb(15_000, 500)
