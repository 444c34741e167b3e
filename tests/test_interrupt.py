"""Ctrl-C and data hygiene, for real: SIGINT to an `eospp run --out DIR` subprocess.

The run exits 130, and every file in DIR is complete and readable: the trajectory NPZ (no
pickle), metrics.json marked interrupted, the figures. Scenario files are data: nothing in
them is evaluated, and nothing they name becomes a path outside --out.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from eospp import cli
from eospp.results.storage import load_trajectory

ENV = {**os.environ, "MPLBACKEND": "Agg", "PYTHONUNBUFFERED": "1"}


def _as_from_a_terminal() -> None:
    """The child's Ctrl-C as a terminal delivers it: SIGINT at its default disposition and
    unblocked. A shell starts background jobs with SIGINT ignored, and a Python started so
    keeps ignoring it: pytest run as `pytest &` (as CI harnesses may) would hand that on to
    every child, whose Ctrl-C then never arrives (measured: both tests below exited 0)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT])


def _interrupt_run(signalled: Callable[..., int], out: Path, steps: int
                   ) -> subprocess.CompletedProcess:
    """`eospp run --out out`, sent SIGINT once its progress line says `steps` steps are done
    (`signalled`: the `signalled_at_step` fixture): a slow start outlasted the 5 s and 8 s
    sleeps this test had, and a signal just before the first step's record leaves a run of
    0 steps."""
    command = [sys.executable, "-m", "eospp", "run", "--scenario", "obstacle", "--budget-ms",
               "150", "--out", str(out)]
    stderr = out.parent / f"{out.name}.stderr"
    code = signalled(command, steps, signal.SIGINT, stderr, env=ENV,
                     preexec_fn=_as_from_a_terminal)
    return subprocess.CompletedProcess(command, code, "", stderr.read_text())


def test_ctrl_c_during_a_run_exits_130_and_leaves_complete_files(tmp_path: Path,
                                                                 signalled_at_step) -> None:
    # At 150 ms a step the run takes at least 62 steps × 0.15 s ≈ 9 s; interrupt it at step 5
    out = tmp_path / "out"
    done = _interrupt_run(signalled_at_step, out, 5)
    assert done.returncode == 130, done.stderr
    assert "Traceback" not in done.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == ["anytime.png", "metrics.json", "replay.html", "trajectory.npz",
                     "trajectory.png"]
    traj = load_trajectory(out / "trajectory.npz")
    assert bool(traj["interrupted"]) and str(traj["outcome"]) == "interrupted"
    steps = len(traj["levels"])
    assert 5 <= steps < 500
    assert traj["positions"].shape == (steps + 1, 9, 2)
    for key in ("plan_time", "feasible", "sum_distance", "generations"):
        assert len(traj[key]) == steps
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True and metrics["outcome"] == "interrupted"
    assert metrics["steps"] == steps
    for png in ("anytime.png", "trajectory.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("wait", [0.8, 1.6, 2.4])
def test_ctrl_c_in_the_first_seconds_never_crashes_the_process(tmp_path: Path,
                                                               wait: float) -> None:
    # Early on, the signal lands in the imports, the kernels' loading or the first planning
    # steps, where compiled code runs most of the time. A crash there (a Python callback
    # inside a numba call raising KeyboardInterrupt) showed as exit -11 or SystemError.
    proc = subprocess.Popen(
        [sys.executable, "-X", "faulthandler", "-m", "eospp", "run", "--scenario", "obstacle",
         "--budget-ms", "20", "--out", str(tmp_path / "out")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
        preexec_fn=_as_from_a_terminal)
    time.sleep(wait)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    # 130, or 0 when the run had already finished. Not -SIGINT: CPython ends the process by
    # SIGINT when a caught KeyboardInterrupt had passed through an exec'd string during the
    # imports, unless main() clears that (cli.main).
    assert proc.returncode in (130, 0), stderr[-2000:]
    assert "Fatal Python error" not in stderr and "SystemError" not in stderr


def test_npz_with_pickled_objects_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "evil.npz"
    np.savez(path, positions=np.array([object()], dtype=object))
    with pytest.raises(ValueError, match="allow_pickle"):
        load_trajectory(path)


def test_scenario_text_is_never_evaluated_and_its_name_never_becomes_a_path(
        tmp_path: Path, capsys) -> None:
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.toml"
    evil.write_text(f'name = "../../../{marker.name}"\n'
                    f'description = "__import__(\'os\').system(\'touch {marker}\')"\n'
                    '[run]\nmax_steps = 2\n')
    out = tmp_path / "deep" / "out"
    rc = cli.main(["run", str(evil), "--generations", "1", "--out", str(out), "--json"])
    assert rc == 0
    assert not marker.exists()
    written = {p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file()}
    assert written == {Path("evil.toml")} | {Path("deep/out") / n for n in (
        "anytime.png", "metrics.json", "replay.html", "trajectory.npz", "trajectory.png")}
    summary = json.loads(capsys.readouterr().out)
    assert summary["scenario"] == f"../../../{marker.name}"  # kept as data, in the record


REPRODUCE = ["reproduce", "--runs", "2", "--budget-ms", "50", "--workers", "1"]
REPRODUCE_RUNS = 3 * 2 * 2  # scenarios × planners × runs


def test_ctrl_c_during_reproduce_exits_130_and_every_written_file_is_readable(
        tmp_path: Path) -> None:
    import csv

    from eospp.experiments import read_runs_csv

    out = tmp_path / "rep"
    proc = subprocess.Popen(
        [sys.executable, "-m", "eospp", *REPRODUCE, "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
        preexec_fn=_as_from_a_terminal)
    try:
        # Interrupt once at least one run is finished (its JSON is written last), so the
        # interrupted sweep has something to keep; a fixed sleep could land before that.
        deadline = time.monotonic() + 120
        while not list((out / "runs").glob("*.json")):
            if proc.poll() is not None:
                pytest.fail(f"reproduce ended (rc {proc.returncode}) before the first run "
                            "finished")
            if time.monotonic() > deadline:
                pytest.fail("no run finished within 120 s")
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, stderr[-2000:]
    assert "Traceback" not in stderr
    files = [p for p in out.rglob("*") if p.is_file()]
    assert not [p for p in files if p.name.endswith(".tmp")]
    for p in files:
        if p.suffix == ".json":
            json.loads(p.read_text())
        elif p.suffix == ".csv":
            list(csv.reader(p.open()))
        elif p.suffix == ".npz":
            load_trajectory(p)
        elif p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"
    assert [s["status"] for s in manifest["sessions"]] == ["interrupted"]
    rows = read_runs_csv(out / "runs.csv")
    assert 1 <= len(rows) < REPRODUCE_RUNS
    assert all(r["error"] == "" for r in rows)

    done = subprocess.run([sys.executable, "-m", "eospp", *REPRODUCE, "--out", str(out),
                           "--resume"], capture_output=True, text=True, env=ENV, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    rows = read_runs_csv(out / "runs.csv")
    assert len(rows) == REPRODUCE_RUNS and all(r["error"] == "" for r in rows)
    assert len({(r["scenario"], r["planner"], r["seed"]) for r in rows}) == REPRODUCE_RUNS
    assert not list(out.rglob("*.tmp"))
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "complete"
    assert [s["status"] for s in manifest["sessions"]] == ["interrupted", "complete"]


def test_a_ctrl_c_after_the_command_returned_is_ignored() -> None:
    """Once `main()` has returned (everything written), a Ctrl-C before the interpreter
    exits ended the process by SIGINT (-2) instead of its exit status: the window a Ctrl-C
    at the very end of a run hit (test above, at 2.4 s). The program (argv None) ignores
    it from then on."""
    script = ("import os, signal, sys\n"
              "sys.argv = ['eospp', '--version']\n"
              "from eospp.cli import main\n"
              "code = main()\n"
              "os.kill(os.getpid(), signal.SIGINT)\n"
              "sys.exit(code)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          env=ENV, timeout=120, preexec_fn=_as_from_a_terminal)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "KeyboardInterrupt" not in done.stderr
