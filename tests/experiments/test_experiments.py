"""The experiment runner and `eospp reproduce` (issue 3): files, resume, executors, errors.

Counted budgets throughout (a few generations a step), so rows are exact and comparable.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from eospp.cli import main
from eospp.experiments import (
    CSV_COLUMNS,
    TIMING_COLUMNS,
    RunSpec,
    local_executor,
    read_runs_csv,
    run_sweep,
    spawn_seeds,
)
from eospp.experiments.executors import available_cores
from eospp.experiments.figures import representative
from eospp.optimizers.budget import Budget
from eospp.scenario import builtin_scenario

SMALL = ["--runs", "2", "--generations", "10", "--workers", "2"]
CELLS = 3 * 2  # scenarios × planners
FIGURES = ("fig3_anytime_obstacle", "fig4_anytime_wind", "fig5_trajectory_obstacle_eospp",
           "fig6_trajectory_obstacle_baseline", "fig7_trajectory_wind_eospp",
           "fig8_trajectory_wind_baseline")


def rows_without_timing(path: Path) -> list[tuple]:
    """runs.csv as a sorted list of rows, without the measured (wall-clock) columns."""
    rows = read_runs_csv(path)
    return sorted(tuple((k, v) for k, v in r.items() if k not in TIMING_COLUMNS)
                  for r in rows)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """An uninterrupted small sweep on the local process pool."""
    out = tmp_path_factory.mktemp("reference")
    assert main(["reproduce", *SMALL, "--out", str(out)]) == 0
    return out


def test_small_sweep_writes_every_file_with_the_right_shape(reference: Path):
    rows = read_runs_csv(reference / "runs.csv")
    assert len(rows) == 2 * CELLS
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len({(r["scenario"], r["planner"], r["seed"]) for r in rows}) == len(rows)
    assert all(r["error"] == "" and r["outcome"] in ("success", "collision", "timeout")
               for r in rows)
    assert all(r["collision_check"] == "endpoint" and r["budget_generations"] == "10"
               for r in rows)
    runs = reference / "runs"
    assert len(list(runs.glob("*.json"))) == len(list(runs.glob("*.npz"))) == len(rows)
    assert not list(runs.glob(".*.tmp"))

    table = read_runs_csv(reference / "table2.csv")
    assert [(r["scenario"], r["planner"]) for r in table] == [
        (s, p) for s in ("obstacle", "wind", "obstacle-blocking") for p in ("eospp", "baseline")]
    assert table[0]["paper_path_length_mean"] == "232.3"
    assert table[0]["lower_bound_steps"] == "62.0"
    md = (reference / "table2.md").read_text()
    assert "232.3 ± 8.2" in md and "384.7 ± 19.4" in md and "kinematically impossible" in md
    assert md.count("\n| ") == 1 + CELLS  # header and one row a cell

    m = json.loads((reference / "manifest.json").read_text())
    assert m["status"] == "complete" and m["config"]["root_seed"] == 0
    assert m["config"]["budget"]["generations"] == 10 and "counted" in m["budget_mode"]
    assert {"eospp", "numpy", "scipy", "python"} <= set(m["versions"])
    assert m["machine"]["cpu_model"] and m["wall_time_s"] > 0
    for stem in FIGURES:
        assert (reference / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_sweep_killed_mid_way_and_resumed_gives_the_same_rows(reference: Path, tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "eospp", "reproduce", *SMALL, "--out",
                             str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True, env={**os.environ, "MPLBACKEND": "Agg"})
    try:
        deadline = time.monotonic() + 60
        while not list((out / "runs").glob("*.json")):
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the command and its workers, mid-run
        proc.wait()
    finished = len(list((out / "runs").glob("*.json")))
    assert 0 < finished < 2 * CELLS
    assert main(["reproduce", *SMALL, "--out", str(out), "--resume"]) == 0
    assert rows_without_timing(out / "runs.csv") == rows_without_timing(reference / "runs.csv")
    sessions = json.loads((out / "manifest.json").read_text())["sessions"]
    assert [s["status"] for s in sessions] == ["running", "complete"]


def test_dask_local_cluster_gives_the_same_rows_as_the_process_pool(reference: Path,
                                                                     tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "dask"
    assert main(["reproduce", *SMALL, "--backend", "dask", "--out", str(out)]) == 0
    assert rows_without_timing(out / "runs.csv") == rows_without_timing(reference / "runs.csv")
    session = json.loads((out / "manifest.json").read_text())["sessions"][-1]
    assert session["backend"] == "dask" and session["workers"] == min(2, available_cores())


def test_an_exception_in_a_worker_is_a_failed_row_and_the_sweep_goes_on(tmp_path):
    scenario = builtin_scenario("calm")
    seed = spawn_seeds(0, 1)[0]
    specs = [RunSpec(scenario, "eospp", seed, 0, Budget(generations=3)),
             RunSpec(scenario, "no-such-planner", seed, 0, Budget(generations=3))]
    with local_executor(1) as executor:
        records = run_sweep(specs, tmp_path, executor)
        good, bad = records
        assert good["error"] is None and good["steps"] > 0
        assert bad["outcome"] == "error" and "unknown planner" in bad["error"]
        assert "Traceback" in bad["traceback"]
        rows = read_runs_csv(tmp_path / "runs.csv")
        assert [bool(r["error"]) for r in rows] == [False, True]
        # resuming keeps the finished run and retries the failed one
        stamp = (tmp_path / "runs" / f"{specs[0].run_id}.json").stat().st_mtime_ns
        again = run_sweep(specs, tmp_path, executor, resume=True)
    assert (tmp_path / "runs" / f"{specs[0].run_id}.json").stat().st_mtime_ns == stamp
    assert again[0] == good and "unknown planner" in again[1]["error"]


@pytest.mark.parametrize("options", [
    ["--workers", "0"],
    ["--runs", "0"],
    ["--format", "jpg"],
    ["--generations", "5", "--budget-ms", "10"],
    ["--backend", "local", "--scheduler", "tcp://127.0.0.1:1"],
    ["--backend", "mpi"],
    ["--seed", "-1"],
    ["--collision-check", "none"],
])
def test_bad_options_exit_2_with_one_line(options, tmp_path, capsys):
    assert main(["reproduce", *options, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("eospp: error:") and err.count("\n") == 1
    assert not (tmp_path / "x").exists()


def test_a_directory_holding_another_sweep_is_refused(reference: Path, tmp_path, capsys):
    # without --resume, and with --resume but another budget: exit 2, nothing touched
    before = (reference / "manifest.json").read_bytes()
    assert main(["reproduce", *SMALL, "--out", str(reference)]) == 2
    assert main(["reproduce", "--runs", "2", "--generations", "11", "--out", str(reference),
                 "--resume"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert "--resume" in err[0] and "different 'budget'" in err[1]
    assert (reference / "manifest.json").read_bytes() == before
    a_file = tmp_path / "file"
    a_file.write_text("")
    assert main(["reproduce", *SMALL, "--out", str(a_file)]) == 2


def test_run_seeds_do_not_depend_on_the_number_of_runs():
    assert spawn_seeds(7, 3) == spawn_seeds(7, 30)[:3]
    assert len(set(spawn_seeds(7, 30))) == 30
    assert all(0 <= s < 2**63 for s in spawn_seeds(7, 30))


def test_the_representative_run_has_the_median_steps_of_the_common_outcome():
    rec = [{"outcome": o, "steps": s, "run": k, "error": None}
           for k, (o, s) in enumerate([("success", 70), ("collision", 5), ("success", 64),
                                       ("success", 90), ("success", 66)])]
    assert representative(rec)["run"] == 4  # successes 64, 66, 70, 90: lower median 66


def _table_records() -> list[dict[str, str]]:
    """runs.csv-style rows of one cell: two successes, a collision, a timeout, an error."""
    base = {"scenario": "obstacle", "planner": "eospp", "error": "",
            "lower_bound_path_length": "200.0", "lower_bound_steps": "62"}
    return [
        {**base, "seed": "1", "outcome": "success", "path_length": "230.0", "steps": "70"},
        {**base, "seed": "2", "outcome": "success", "path_length": "240.0", "steps": "80"},
        {**base, "seed": "3", "outcome": "collision", "path_length": "10.0", "steps": "3"},
        {**base, "seed": "4", "outcome": "timeout", "path_length": "900.0", "steps": "500"},
        {**base, "seed": "5", "outcome": "error", "path_length": "", "steps": "",
         "error": "RuntimeError: boom", "lower_bound_path_length": "",
         "lower_bound_steps": ""},
    ]


def test_table2_statistics_are_over_the_successful_runs_only():
    from eospp.experiments.table import PAPER_TABLE2, summarize

    (cell,) = summarize(_table_records())
    assert (cell.scenario, cell.planner) == ("obstacle", "eospp")
    assert cell.successes == 2 and cell.collisions == 1 and cell.timeouts == 1
    assert cell.errors == 1
    # mean and sample std (ddof = 1) of 230, 240 and of 70, 80: the collision, the timeout
    # and the error row do not enter them
    assert cell.path_length_mean == pytest.approx(235.0)
    assert cell.path_length_std == pytest.approx(7.0710678118654755)  # 10 / sqrt(2)
    assert cell.steps_mean == pytest.approx(75.0)
    assert cell.steps_std == pytest.approx(7.0710678118654755)
    assert cell.lower_bound_steps == pytest.approx(62.0)
    assert cell.paper == PAPER_TABLE2[("obstacle", "eospp")]


def test_a_single_success_has_a_mean_and_no_std():
    from eospp.experiments.table import summarize

    (cell,) = summarize([r for r in _table_records() if r["seed"] != "2"])
    assert cell.successes == 1 and cell.path_length_mean == pytest.approx(230.0)
    assert math.isnan(cell.path_length_std) and math.isnan(cell.steps_std)


def test_table2_success_rate_counts_successes_over_all_runs_including_errors():
    from eospp.experiments.table import summarize

    (cell,) = summarize(_table_records())
    assert cell.success_rate == pytest.approx(2 / 5)


def test_the_comparison_summary_counts_successes_collisions_timeouts_and_errors():
    from eospp.experiments.compare import summarize_comparison

    records = _table_records()
    (row,) = summarize_comparison(records, {("obstacle", "eospp"): np.array([1.0, 2.0, 9.0])})
    assert (row.scenario, row.planner) == ("obstacle", "eospp")
    assert row.collisions == 1 and row.timeouts == 1 and row.errors == 1
    assert row.steps_mean == pytest.approx(75.0)
    assert row.path_length_std == pytest.approx(7.0710678118654755)
    assert row.plan_time_ms_median == pytest.approx(2.0)


def test_the_comparison_success_rate_counts_successes_over_all_runs_including_errors():
    from eospp.experiments.compare import summarize_comparison

    (row,) = summarize_comparison(_table_records(), {})
    assert row.success_rate == pytest.approx(2 / 5)


# ------------------------------------------------------------- hostile inputs: sweeps
# A sweep of any length costs nothing before it runs; --out never overwrites a sweep's files
# without --resume; --resume trusts no record the tables could not read; --workers is capped.

#: SeedSequence(root).spawn(n)[k] >> 1 as the sweeps made it before seeds were made lazily:
#: run k's seed must never change, or existing results and --resume lose their runs.
KNOWN_SEEDS = {(0, 0): 4334430513956379144, (0, 1): 2440950710608614359,
               (0, 9999): 7064161848136538112, (7, 0): 1693125408465869867,
               (7, 2): 8779501138110131270}


def test_run_k_keeps_its_seed_and_a_grid_makes_only_the_specs_asked_for(monkeypatch):
    from eospp.experiments import runner

    for (root, k), seed in KNOWN_SEEDS.items():
        assert runner.run_seed(root, k) == seed
        child = np.random.SeedSequence(root).spawn(k + 1)[k]
        assert seed == int(child.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
    made = []
    real = runner.run_seed
    monkeypatch.setattr(runner, "run_seed", lambda root, k: made.append(k) or real(root, k))
    scenarios = [builtin_scenario("calm"), builtin_scenario("obstacle")]
    grid = runner.make_specs(scenarios, ["eospp", "baseline"], 0, runner.MAX_RUNS)
    assert len(grid) == 4 * runner.MAX_RUNS and made == []
    last = grid[-1]
    assert (last.scenario.name, last.planner, last.index) == ("obstacle", "baseline", 9999)
    assert last.seed == KNOWN_SEEDS[(0, 9999)] and made == [9999]
    assert grid.position(last.run_id) == len(grid) - 1
    assert grid.position(last.run_id.replace("9999-", "09999-")) is None  # not its name
    assert grid.position(f"calm__eospp__000-{KNOWN_SEEDS[(0, 1)]}") is None  # run 1's seed
    assert [s.seed for s in grid[:3]] == spawn_seeds(0, 3)


class _CountingExecutor:
    """A one-thread executor that counts the runs it holds (queued or running). A run is
    let go inside the task, before its future is done: a done-callback runs after the
    waiter wakes, so the sweep could submit the next run while the finished one was still
    counted (`most` 3 of 2, with the worker thread descheduled for a moment)."""

    def __init__(self):
        import threading
        from concurrent.futures import ThreadPoolExecutor

        self.pool, self.held, self.most = ThreadPoolExecutor(1), 0, 0
        self.lock = threading.Lock()

    def submit(self, fn, *args):
        with self.lock:
            self.held += 1
            self.most = max(self.most, self.held)

        def task():
            try:
                return fn(*args)
            finally:
                with self.lock:
                    self.held -= 1

        return self.pool.submit(task)


def test_a_sweep_of_the_most_runs_hands_its_executor_a_few_at_a_time(tmp_path, monkeypatch):
    import dataclasses

    from eospp.experiments import runner

    class StopAfterThree(runner.Progress):
        def update(self, record):
            super().update(record)
            if self.done == 3:
                raise KeyboardInterrupt

    made = []
    real = runner.run_seed
    monkeypatch.setattr(runner, "run_seed", lambda root, k: made.append(k) or real(root, k))
    sc = builtin_scenario("calm")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=3))
    grid = runner.make_specs([sc], ["eospp"], 0, runner.MAX_RUNS, Budget(generations=1))
    executor = _CountingExecutor()
    with pytest.raises(KeyboardInterrupt):
        run_sweep(grid, tmp_path, executor, in_flight=2, progress=StopAfterThree(False))
    executor.pool.shutdown(wait=True, cancel_futures=True)
    assert executor.most <= 2
    assert len(made) <= 3 + 2  # the finished runs' seeds and those in flight, no more
    assert len(read_runs_csv(tmp_path / "runs.csv")) == 3  # written on the way out


def test_an_interrupt_just_after_a_run_lands_on_disk_still_lists_it_in_runs_csv(tmp_path,
                                                                               monkeypatch):
    # CI once sent SIGTERM in the instant between a run's JSON landing and the sweep noting
    # it: runs.csv came out empty beside one finished run.
    import dataclasses

    from eospp.experiments import runner

    real_write = runner.Sweep.write

    def write_then_interrupt(self, spec, record, result=None):
        real_write(self, spec, record, result)
        raise KeyboardInterrupt

    monkeypatch.setattr(runner.Sweep, "write", write_then_interrupt)
    sc = builtin_scenario("calm")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=3))
    grid = runner.make_specs([sc], ["eospp"], 0, 4, Budget(generations=1))
    executor = _CountingExecutor()
    with pytest.raises(KeyboardInterrupt):
        run_sweep(grid, tmp_path, executor, in_flight=1)
    executor.pool.shutdown(wait=True, cancel_futures=True)
    rows = read_runs_csv(tmp_path / "runs.csv")
    assert len(rows) == len(list((tmp_path / "runs").glob("*.json"))) == 1


@pytest.mark.parametrize("command", ["reproduce", "compare"])
@pytest.mark.parametrize("runs", ["10001", "1000000000"])
def test_more_runs_than_the_cap_is_one_line_and_exit_2(command, runs, tmp_path, capsys):
    assert main([command, "--runs", runs, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err == (f"eospp: error: argument --runs: must be at most 10000, got {runs} "
                   f"(see 'eospp {command} --help')\n")
    assert not (tmp_path / "x").exists()


def _vm_peak_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    raise AssertionError("no VmHWM")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigterm_to_a_sweep_of_the_most_runs_exits_143_at_once_with_little_memory(tmp_path):
    # compare's 7 scenarios × 6 planners × 10,000 runs: 420,000 runs. Before specs were made
    # on demand, this process held 1.3 GB when its first run finished (55 s after start) and
    # took 21 s to exit after SIGTERM, making every spec again.
    from eospp.experiments.runner import MAX_RUNS

    out = tmp_path / "cmp"
    proc = subprocess.Popen([sys.executable, "-m", "eospp", "compare", "--runs", str(MAX_RUNS),
                             "--generations", "1", "--workers", "1", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg"})
    try:
        deadline = time.monotonic() + 120
        while not list((out / "runs").glob("*.json")):
            assert proc.poll() is None, proc.communicate()[1][-2000:]
            assert time.monotonic() < deadline, "no run finished within 120 s"
            time.sleep(0.05)
        peak_kb = _vm_peak_kb(proc.pid)
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=10)  # a hang guard, not a timing claim
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 143, stderr[-2000:]
    assert "Traceback" not in stderr
    assert re.search(r"interrupted; \d+ finished runs? kept in ", stderr)  # 1 run: "run"
    assert peak_kb < 700_000, f"{peak_kb} kB"  # about 270 MB, what one run's sweep holds
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"
    assert len(read_runs_csv(out / "runs.csv")) == len(list((out / "runs").glob("*.json")))


@pytest.mark.parametrize(("command", "name"), [
    ("reproduce", "runs.csv"), ("reproduce", "table2.md"), ("reproduce", "manifest.json"),
    ("compare", "comparison.md"), ("compare", "runs.csv")])
def test_a_dir_holding_a_sweeps_files_but_no_runs_is_refused_without_resume(
        command, name, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / name).write_text("the user's own file\n")
    done = subprocess.run([sys.executable, "-m", "eospp", command, "--runs", "1",
                           "--generations", "1", "--out", str(out)], capture_output=True,
                          text=True, env={**os.environ, "MPLBACKEND": "Agg"}, timeout=120)
    assert done.returncode == 2
    assert done.stderr == (f"eospp: error: {out} already holds {name}, which this sweep would "
                           "overwrite; pass --resume to continue the sweep there, or choose "
                           "another --out\n")
    assert sorted(p.name for p in out.iterdir()) == [name]
    assert (out / name).read_text() == "the user's own file\n"


@pytest.mark.parametrize("command", ["reproduce", "compare"])
def test_sweep_help_says_what_out_refuses_and_the_caps(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "is refused, and nothing in it is overwritten" in text
    assert "at most 10000" in text and "a larger N is lowered to that" in text


def _tiny_toml(tmp_path: Path) -> Path:
    from eospp.scenario import builtin_text

    path = tmp_path / "tiny.toml"
    path.write_text(builtin_text("calm").replace('name = "calm"', 'name = "tiny"')
                    .replace("max_steps = 500", "max_steps = 3"))
    return path


def test_resume_redoes_a_run_whose_record_the_tables_cannot_read(tmp_path):
    out = tmp_path / "cmp"
    command = [sys.executable, "-m", "eospp", "compare", "--scenarios",
               str(_tiny_toml(tmp_path)), "--planners", "eospp", "--runs", "1",
               "--generations", "1", "--workers", "1", "--out", str(out)]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    assert subprocess.run(command, capture_output=True, env=env, timeout=120).returncode == 0
    (path,) = (out / "runs").glob("*.json")
    record = json.loads(path.read_text())
    path.write_text(json.dumps({**record, "steps": "abc"}))
    done = subprocess.run([*command, "--resume"], capture_output=True, text=True, env=env,
                          timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    again = json.loads(path.read_text())
    assert again["steps"] == record["steps"] and again["pid"] != record["pid"]
    assert read_runs_csv(out / "runs.csv")[0]["steps"] == str(record["steps"])


def test_every_record_a_sweep_writes_is_one_resume_trusts(reference: Path):
    from eospp.experiments.reproduce import PAPER_PLANNERS, paper_scenarios
    from eospp.experiments.runner import Sweep, make_specs, record_problem

    grid = make_specs(paper_scenarios(), PAPER_PLANNERS, 0, 2, Budget(generations=10))
    sweep = Sweep(reference, grid)
    outcomes = set()
    for spec in grid:
        record = json.loads(sweep.json_path(spec).read_text())
        assert record_problem(record, spec) is None, record
        outcomes.add(record["outcome"])
    assert {"success", "collision", "timeout"} <= outcomes
    assert len(sweep.records()) == len(grid)


def test_more_workers_than_cores_is_one_warning_and_as_many_workers_as_cores(tmp_path,
                                                                             capsys):
    cores = available_cores()
    out = tmp_path / "cmp"
    assert main(["compare", "--scenarios", str(_tiny_toml(tmp_path)), "--planners", "eospp",
                 "--runs", "1", "--generations", "1", "--workers", "64", "--out",
                 str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0] == (f"eospp: warning: --workers 64: {cores} cores are available; using "
                      f"{cores} workers")
    session = json.loads((out / "manifest.json").read_text())["sessions"][-1]
    assert session["workers"] == cores and "--workers 64" not in session["command"]


def test_an_executor_that_takes_no_more_runs_fails_the_rest_and_the_sweep_ends(tmp_path):
    import dataclasses
    from concurrent.futures import ThreadPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    from eospp.experiments.runner import make_specs

    class BreaksAfterOne(ThreadPoolExecutor):
        def submit(self, fn, *args):
            if getattr(self, "taken", 0):
                raise BrokenProcessPool("a worker died")
            self.taken = 1
            return super().submit(fn, *args)

    sc = builtin_scenario("calm")
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, max_steps=3))
    grid = make_specs([sc], ["eospp"], 0, 4, Budget(generations=1))
    with BreaksAfterOne(1) as executor:
        records = run_sweep(grid, tmp_path, executor, in_flight=2)
    assert [r["error"] is None for r in records] == [True, False, False, False]
    assert all("BrokenProcessPool: a worker died" in r["error"] for r in records[1:])
    assert len(read_runs_csv(tmp_path / "runs.csv")) == 4
