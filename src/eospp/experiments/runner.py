"""Monte Carlo sweeps: run specs executed through any `concurrent.futures`-style executor.

A sweep is a list of `RunSpec` (scenario, planner, seed). Each spec runs independently in a
worker (`execute`), and the main process writes each finished run the moment it arrives:
`runs/<run_id>.npz` (the trajectory) and then `runs/<run_id>.json` (its metrics), both
atomically, so a run whose JSON exists is complete. `runs.csv` is rebuilt from those files.
Nothing depends on scheduling: a run's randomness comes only from its own seed, spawned from
one root with `numpy.random.SeedSequence`, so with a counted budget the rows are identical
whatever the executor and the number of workers.
"""

from __future__ import annotations

import math
import os
import re
import socket
import sys
import time
import traceback
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from eospp.optimizers.budget import Budget
from eospp.scenario import Scenario
from eospp.world.record import RunResult

RUNS_DIR = "runs"
RUNS_CSV = "runs.csv"


class SweepError(Exception):
    """A sweep cannot start as asked (e.g. DIR holds results and resume was not asked)."""


def spawn_seeds(root: int, count: int) -> list[int]:
    """Per-run seeds: child k of `SeedSequence(root)`, as a 63-bit integer.

    Child k does not depend on `count`, so the first runs of a longer sweep are the runs of
    a shorter one with the same root.
    """
    children = np.random.SeedSequence(root).spawn(count)
    return [int(c.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1)) for c in children]


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep. `index` is the seed's position in the root's spawn order.

    The same seed gives the same world to every planner (`simulation.run`), so runs with
    equal `index` are paired across planners. Scenario names identify runs: give variants of
    one scenario distinct names (`dataclasses.replace(scenario, name=...)`).
    """

    scenario: Scenario
    planner: str
    seed: int
    index: int = 0
    budget: Budget | None = None  # None: the scenario's default (one interval of wall clock)

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.scenario.name, self.planner, self.seed)

    @property
    def run_id(self) -> str:
        """File stem of the run's files: unique per (scenario, planner, seed)."""
        return f"{_safe(self.scenario.name)}__{_safe(self.planner)}__{self.index:03d}-{self.seed}"


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)


def make_specs(scenarios: Sequence[Scenario], planners: Sequence[str], root_seed: int,
               runs: int, budget: Budget | None = None) -> list[RunSpec]:
    """The full factorial sweep: every scenario × planner × one of `runs` spawned seeds,
    less the pairs whose planner does not fly the scenario (a 2D-only planner on a 3D
    scenario, a mixed swarm for a planner without classes: `world.registry.applicable`;
    `eospp compare` reports them as n/a)."""
    from eospp.world.registry import applicable

    seeds = spawn_seeds(root_seed, runs)
    return [RunSpec(sc, planner, seed, k, budget)
            for sc in scenarios for planner in planners
            if (sc.dimensions == 2 and not sc.classes) or applicable(planner, sc)
            for k, seed in enumerate(seeds)]


@dataclass(frozen=True, eq=False)
class RunOutcome:
    """What a worker sends back: the result, or the error that stopped the run."""

    spec: RunSpec
    result: RunResult | None
    error: str | None
    traceback: str | None
    wall_time: float  # s
    host: str
    pid: int


def execute(spec: RunSpec) -> RunOutcome:
    """Run one spec in a worker. An exception becomes a failed outcome, never a crash."""
    from eospp.world.loop import run

    t0 = time.perf_counter()
    try:
        result = run(spec.scenario, spec.planner, seed=spec.seed, budget=spec.budget)
        error = tb = None
        if result.interrupted:  # a signal reached the worker: not a result, redo on resume
            result, error = None, "KeyboardInterrupt: the run was interrupted in the worker"
    except Exception as exc:
        result, error, tb = None, f"{type(exc).__name__}: {exc}", traceback.format_exc()
    return RunOutcome(spec, result, error, tb, time.perf_counter() - t0,
                      socket.gethostname(), os.getpid())


# --------------------------------------------------------------------------- records

#: runs.csv columns, in order. Plan times and wall time are measurements: they differ between
#: two executions of the same run even with a counted budget; every other column does not.
CSV_COLUMNS = (
    "scenario", "planner", "run", "seed", "success", "outcome", "steps", "flight_time",
    "path_length", "min_separation", "min_clearance", "safety_violations",
    "workspace_violations", "infeasible_steps",
    "mean_generations", "plan_time_ms_p50", "plan_time_ms_p99", "plan_time_ms_max",
    "lower_bound_steps", "lower_bound_path_length", "wind_onset", "collision",
    "collision_check", "budget_seconds", "budget_generations", "budget_evaluations",
    "wall_time_s", "error", "makespan_lower_bound", "mean_heading_change", "mean_speed_change",
)
#: Keys every per-run record has (`outcome_record`, `failure_record`); a JSON without them
#: is not a record and its run is redone.
RECORD_KEYS = frozenset({"scenario", "planner", "seed", "run", "success", "outcome", "error"})
TIMING_COLUMNS = ("plan_time_ms_p50", "plan_time_ms_p99", "plan_time_ms_max", "wall_time_s")


def _spec_fields(spec: RunSpec) -> dict[str, Any]:
    from eospp.world.registry import default_budget

    budget = spec.budget or default_budget(spec.scenario)
    return {"scenario": spec.scenario.name, "planner": spec.planner, "run": spec.index,
            "seed": spec.seed, "collision_check": spec.scenario.planner.collision_check,
            "budget_seconds": budget.seconds, "budget_generations": budget.generations,
            "budget_evaluations": budget.evaluations}


def outcome_record(outcome: RunOutcome) -> dict[str, Any]:
    """The per-run JSON object: the run's metrics (`result_summary`, without the per-step
    lists, which the NPZ holds), the spec, where and how long it ran, and any error."""
    from eospp.results.metrics import result_summary

    record = _spec_fields(outcome.spec)
    if outcome.result is not None:
        summary = result_summary(outcome.result)
        summary.pop("per_step")
        summary.update(record)
        record = summary
    else:
        record.update(success=False, outcome="error")
    record.update(wall_time_s=outcome.wall_time, host=outcome.host, pid=outcome.pid,
                  error=outcome.error, traceback=outcome.traceback)
    return record


def failure_record(spec: RunSpec, exc: BaseException) -> dict[str, Any]:
    """A run whose future raised (a worker died, a task could not be sent)."""
    record = _spec_fields(spec)
    record.update(success=False, outcome="error", wall_time_s=None, host=None, pid=None,
                  error=f"{type(exc).__name__}: {exc}",
                  traceback="".join(traceback.format_exception(exc)))
    return record


def is_finished(record: Mapping[str, Any] | None) -> bool:
    """A run counts as done when it produced a result: its record (the per-run JSON, or a
    runs.csv row, where no error is an empty cell) has no error. Failed runs are redone on
    resume."""
    return record is not None and not record.get("error")


def csv_row(record: dict[str, Any]) -> dict[str, str]:
    """A record as runs.csv text: None and ±inf become empty cells, floats keep repr."""
    row = {}
    for col in CSV_COLUMNS:
        v = record.get(col)
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            row[col] = ""
        elif isinstance(v, bool):
            row[col] = "true" if v else "false"
        else:
            row[col] = str(v).replace("\n", " ")
    return row


def write_runs_csv(path: Path, records: Iterable[dict[str, Any]]) -> None:
    import csv
    import io

    from eospp.results.files import atomic_write_text

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for record in records:
        writer.writerow(csv_row(record))
    atomic_write_text(path, buf.getvalue())


def read_runs_csv(path: str | Path) -> list[dict[str, str]]:
    import csv

    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# --------------------------------------------------------------------------- sweep


class Sweep:
    """The files of one sweep in `out`: per-run results under runs/, and runs.csv."""

    def __init__(self, out: str | Path, specs: Sequence[RunSpec]):
        self.out = Path(out)
        self.runs_dir = self.out / RUNS_DIR
        self.specs = list(specs)
        ids = [s.run_id for s in self.specs]
        if len(set(ids)) != len(ids):
            raise SweepError("two run specs share a (scenario, planner, seed)")

    def json_path(self, spec: RunSpec) -> Path:
        return self.runs_dir / f"{spec.run_id}.json"

    def npz_path(self, spec: RunSpec) -> Path:
        return self.runs_dir / f"{spec.run_id}.npz"

    def load(self, spec: RunSpec) -> dict[str, Any] | None:
        """The run's record, or None when there is none to trust: the JSON is missing, does
        not parse, is not a record of this spec (not an object, keys missing, another run),
        or says the run finished but its trajectory file is missing."""
        import json

        try:
            record = json.loads(self.json_path(spec).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(record, dict) or not record.keys() >= RECORD_KEYS:
            return None
        if (record["scenario"], record["planner"], record["seed"]) != spec.key:
            return None
        if is_finished(record) and not self.npz_path(spec).is_file():
            return None
        return record

    def trajectory_readable(self, spec: RunSpec) -> bool:
        """Does the run's NPZ load as a complete trajectory (`load_result` checks it)?"""
        from eospp.results.storage import load_result

        try:
            load_result(self.npz_path(spec))
        except ValueError:
            return False
        return True

    def records(self) -> list[dict[str, Any]]:
        """Every recorded run of the sweep (finished or failed), in spec order."""
        return [r for r in (self.load(s) for s in self.specs) if r is not None]

    def write(self, spec: RunSpec, record: dict[str, Any],
              result: RunResult | None = None) -> None:
        """Trajectory first, then the JSON: a run with a JSON is complete."""
        from eospp.results.files import atomic_write_json
        from eospp.results.storage import save_trajectory

        if result is not None:
            save_trajectory(result, self.npz_path(spec))
        atomic_write_json(self.json_path(spec), record)

    def rebuild_csv(self) -> list[dict[str, Any]]:
        """runs.csv from the per-run files, atomically; returns the records."""
        records = self.records()
        write_runs_csv(self.out / RUNS_CSV, records)
        return records

    def remove_partial_files(self) -> None:
        """Temporary files left by a process killed in the middle of a write."""
        if self.runs_dir.is_dir():
            for tmp in self.runs_dir.glob(".*.tmp"):
                tmp.unlink(missing_ok=True)


def run_sweep(specs: Sequence[RunSpec], out: str | Path, executor: Executor, *,
              resume: bool = False, progress: Progress | None = None) -> list[dict[str, Any]]:
    """Run every spec not yet finished in `out` through `executor`; return all records.

    Each run is written when it finishes and runs.csv is rewritten after it, so an
    interruption (Ctrl-C raises KeyboardInterrupt out of here, after cancelling what has not
    started) loses at most the runs in flight. `resume=False` refuses a DIR that already
    holds results of these specs; `resume=True` skips the finished ones and redoes the rest,
    including runs that failed with an error.
    """
    from eospp.results.files import own_folder

    sweep = Sweep(out, specs)
    own_folder(sweep.runs_dir)  # a symbolic link there is refused, before anything runs
    sweep.remove_partial_files()
    existing = {s.run_id: sweep.load(s) for s in sweep.specs}
    # Resume trusts nothing: a finished run counts only with a trajectory that loads.
    done = {s.run_id for s in sweep.specs
            if is_finished(existing[s.run_id]) and sweep.trajectory_readable(s)}
    if done and not resume:
        raise SweepError(f"{sweep.out} already holds {len(done)} finished runs of this sweep; "
                         "pass --resume to continue it, or choose another --out")
    todo = [s for s in sweep.specs if s.run_id not in done]
    progress = progress or Progress(enabled=False)
    progress.start(len(sweep.specs), [existing[k] for k in done])
    futures: dict[Future, RunSpec] = {}
    try:
        futures = {executor.submit(execute, spec): spec for spec in todo}
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
            for fut in finished:
                spec = futures[fut]
                try:
                    outcome = fut.result()
                    result, record = outcome.result, outcome_record(outcome)
                except Exception as exc:  # the worker died or the task could not be sent
                    result, record = None, failure_record(spec, exc)
                sweep.write(spec, record, result)
                sweep.rebuild_csv()
                progress.update(record)
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise
    finally:
        progress.close()
        sweep.rebuild_csv()
    return sweep.records()


# --------------------------------------------------------------------------- progress


class Progress:
    """Runs done, ETA and the current success rate: a tqdm bar on a terminal, plain lines
    on stderr otherwise (logs, CI)."""

    def __init__(self, enabled: bool = True, stream: Any = None, tty: bool | None = None):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self._bar: Any = None

    def start(self, total: int, finished: Sequence[dict[str, Any]]) -> None:
        self.total = total
        self.done = len(finished)
        self.successes = sum(bool(r.get("success")) for r in finished)
        self.failed = 0
        self.started = self.done
        self.t0 = time.monotonic()
        if not self.enabled:
            return
        if self.tty:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=self.done, unit="run", file=self.stream,
                             dynamic_ncols=True)
            self._bar.set_postfix_str(self._rate())
        elif self.done:
            print(f"resuming: {self.done}/{total} runs already finished", file=self.stream,
                  flush=True)

    def _rate(self) -> str:
        return f"success {self.successes}/{self.done}" if self.done else "success -"

    def update(self, record: dict[str, Any]) -> None:
        self.done += 1
        self.successes += bool(record.get("success"))
        self.failed += not is_finished(record)
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(1)
            self._bar.set_postfix_str(self._rate())
            return
        this_session = self.done - self.started
        elapsed = time.monotonic() - self.t0
        eta = elapsed / this_session * (self.total - self.done)
        what = (f"error: {record['error']}" if record.get("error") else
                f"{record['outcome']}, {record['steps']} steps")
        line = (f"[{self.done}/{self.total}] {record['scenario']} {record['planner']} run "
                f"{record['run']}: {what} · {self._rate()} · elapsed {_hms(elapsed)}, "
                f"eta {_hms(eta)}")
        try:
            print(line, file=self.stream, flush=True)
        except OSError:  # stderr closed (e.g. piped into `head`): the sweep goes on silently
            self.enabled = False

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _hms(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else \
        f"{s // 60}:{s % 60:02d}"
