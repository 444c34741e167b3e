"""Monte Carlo sweeps: run specs executed through any `concurrent.futures`-style executor.

A sweep is a sequence of `RunSpec` (scenario, planner, seed); `make_specs` gives the full
factorial one as a `SpecGrid`, which makes each spec (and its seed) only when asked, so a
sweep of any length costs no memory before it runs. Each spec runs independently in a
worker (`execute`); at most `in_flight` are handed to the executor at a time, and the main
process writes each finished run the moment it arrives: `runs/<run_id>.npz` (the
trajectory) and then `runs/<run_id>.json` (its metrics), both atomically, so a run whose
JSON exists is complete. `runs.csv` is rebuilt from those records. Nothing depends on
scheduling: a run's randomness comes only from its own seed, child k of one root
`numpy.random.SeedSequence`, so with a counted budget the rows are identical whatever the
executor and the number of workers.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import socket
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, overload

import numpy as np

from eospp.experiments.progress import Progress as Progress
from eospp.experiments.records import CSV_COLUMNS as CSV_COLUMNS
from eospp.experiments.records import FINISHED_OUTCOMES as FINISHED_OUTCOMES
from eospp.experiments.records import RECORD_COUNTS as RECORD_COUNTS
from eospp.experiments.records import RECORD_KEYS as RECORD_KEYS
from eospp.experiments.records import RECORD_MEASURES as RECORD_MEASURES
from eospp.experiments.records import RECORD_SIGNED_MEASURES as RECORD_SIGNED_MEASURES
from eospp.experiments.records import TIMING_COLUMNS as TIMING_COLUMNS
from eospp.experiments.records import RunsCsv, is_count, is_number
from eospp.experiments.records import csv_row as csv_row
from eospp.experiments.records import is_finished as is_finished
from eospp.experiments.records import read_runs_csv as read_runs_csv
from eospp.experiments.records import write_runs_csv as write_runs_csv
from eospp.experiments.request import MAX_RUNS as MAX_RUNS
from eospp.experiments.request import RUNS_CSV, RUNS_DIR
from eospp.experiments.request import SweepError as SweepError
from eospp.optimizers.budget import Budget
from eospp.scenario import Scenario
from eospp.world.record import RunResult

#: Runs handed to the executor ahead of the ones running, per worker: enough to keep every
#: worker busy, few enough that an interruption has little to cancel.
IN_FLIGHT_PER_WORKER = 2


def run_seed(root: int, k: int) -> int:
    """Run k's seed: child k of `SeedSequence(root)` (its spawn key is (k,), what
    `SeedSequence(root).spawn(n)[k]` gives for any n > k), as a 63-bit integer, made
    without the k children before it."""
    child = np.random.SeedSequence(root, spawn_key=(k,))
    return int(child.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def spawn_seeds(root: int, count: int) -> list[int]:
    """The seeds of runs 0 … count − 1 (`run_seed`). Run k's does not depend on `count`, so
    the first runs of a longer sweep are the runs of a shorter one with the same root."""
    return [run_seed(root, k) for k in range(count)]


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
        return f"{_cell_id(self.scenario.name, self.planner)}__{self.index:03d}-{self.seed}"


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)


def _cell_id(scenario: str, planner: str) -> str:
    """The part of a run_id its scenario and planner give."""
    return f"{_safe(scenario)}__{_safe(planner)}"


_RUN_TAIL = re.compile(r"([0-9]+)-([0-9]+)", re.ASCII)  # "<index:03d>-<seed>" of a run_id


@dataclass(frozen=True)
class SpecGrid(Sequence[RunSpec]):
    """Every cell (scenario, planner) × runs 0 … runs − 1, in that order: item c · runs + k
    is run k of cell c, with seed `run_seed(root_seed, k)`. A spec is made when it is asked
    for, so the grid's size costs nothing until its runs are."""

    cells: tuple[tuple[Scenario, str], ...]
    runs: int
    root_seed: int
    budget: Budget | None = None

    def __post_init__(self) -> None:
        if len(self.cell_positions) != len(self.cells):
            raise SweepError("two run specs share a (scenario, planner, seed)")

    def __len__(self) -> int:
        return len(self.cells) * self.runs

    @overload
    def __getitem__(self, item: int) -> RunSpec: ...

    @overload
    def __getitem__(self, item: slice) -> list[RunSpec]: ...

    def __getitem__(self, item: int | slice) -> RunSpec | list[RunSpec]:
        if isinstance(item, slice):
            return [self[i] for i in range(*item.indices(len(self)))]
        i = int(item) + (len(self) if item < 0 else 0)
        if not 0 <= i < len(self):
            raise IndexError("SpecGrid index out of range")
        c, k = divmod(i, self.runs)
        scenario, planner = self.cells[c]
        return RunSpec(scenario, planner, run_seed(self.root_seed, k), k, self.budget)

    def __iter__(self) -> Iterator[RunSpec]:
        for scenario, planner in self.cells:
            for k in range(self.runs):
                yield RunSpec(scenario, planner, run_seed(self.root_seed, k), k, self.budget)

    def position(self, run_id: str) -> int | None:
        """The item whose `run_id` this is, or None: the id is parsed (cell, index, seed),
        never looked up among all the specs."""
        cell, _, tail = run_id.rpartition("__")
        match = _RUN_TAIL.fullmatch(tail)
        c = self.cell_positions.get(cell)
        if match is None or c is None:
            return None
        k, seed = int(match[1]), int(match[2])
        if k >= self.runs or tail != f"{k:03d}-{seed}" or seed != run_seed(self.root_seed, k):
            return None
        return c * self.runs + k

    @cached_property
    def cell_positions(self) -> dict[str, int]:
        """Each cell's part of a run_id -> the cell's position (two cells whose names give
        the same file names are refused at construction)."""
        return {_cell_id(sc.name, planner): c for c, (sc, planner) in enumerate(self.cells)}


def make_specs(scenarios: Sequence[Scenario], planners: Sequence[str], root_seed: int,
               runs: int, budget: Budget | None = None) -> SpecGrid:
    """The full factorial sweep: every scenario × planner × one of `runs` seeds, less the
    pairs whose planner does not fly the scenario (a 2D-only planner on a 3D scenario, a
    mixed swarm for a planner without classes, acceleration limits for one that flies eq.
    (1) only: `world.registry.applicable`; `eospp compare`
    reports them as n/a)."""
    from eospp.world.registry import applicable

    cells = tuple((sc, planner) for sc in scenarios for planner in planners
                  if (sc.dimensions == 2 and not sc.classes and sc.limits.dynamics is None)
                  or applicable(planner, sc))
    return SpecGrid(cells, runs, root_seed, budget)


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
    result: RunResult | None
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


def record_problem(record: Any, spec: RunSpec) -> str | None:
    """Why `record` (a per-run JSON, parsed) cannot be trusted as `spec`'s, or None: not an
    object, a key of `RECORD_KEYS` missing, another run's, or a field the tables read of the
    wrong type or out of range (`RECORD_COUNTS`, `RECORD_MEASURES`,
    `RECORD_SIGNED_MEASURES`)."""
    if not isinstance(record, dict):
        return "not a JSON object"
    missing = RECORD_KEYS - record.keys()
    if missing:
        return f"no {sorted(missing)[0]!r}"
    if (record["scenario"], record["planner"], record["seed"]) != spec.key \
            or not is_count(record["seed"]) or record["run"] != spec.index \
            or not is_count(record["run"]):
        return "the record of another run"
    if record["error"] is not None and not isinstance(record["error"], str):
        return "'error' is not a string"
    if not isinstance(record["success"], bool):
        return "'success' is not true or false"
    if not is_finished(record):
        return None if record["outcome"] == "error" else "a failed run's 'outcome' is not 'error'"
    if record["outcome"] not in FINISHED_OUTCOMES:
        return f"'outcome' is not one of {', '.join(FINISHED_OUTCOMES)}"
    if record["success"] != (record["outcome"] == "success"):
        return "'success' does not match 'outcome'"
    if "steps" not in record:
        return "no 'steps'"
    for key in RECORD_COUNTS:
        if key in record and not is_count(record[key]):
            return f"{key!r} is not an integer >= 0"
    for key in RECORD_MEASURES:
        v = record.get(key)
        if v is not None and not (is_number(v) and math.isfinite(v) and v >= 0):
            return f"{key!r} is not a finite number >= 0"
    for key in RECORD_SIGNED_MEASURES:
        v = record.get(key)
        if v is not None and not (is_number(v) and math.isfinite(v)):
            return f"{key!r} is not a finite number"
    return None


# --------------------------------------------------------------------------- sweep


class Sweep:
    """The files of one sweep in `out`: per-run results under runs/, and runs.csv.

    `specs` is kept as given, never copied: a `SpecGrid` makes its specs on demand, so the
    records are found from the files in runs/, whose names say which spec they belong to.
    """

    def __init__(self, out: str | Path, specs: Sequence[RunSpec]):
        self.out = Path(out)
        self.runs_dir = self.out / RUNS_DIR
        self.specs = specs
        self._position: Callable[[str], int | None]
        if isinstance(specs, SpecGrid):
            self._position = specs.position
        else:
            positions = {s.run_id: i for i, s in enumerate(specs)}
            if len(positions) != len(specs):
                raise SweepError("two run specs share a (scenario, planner, seed)")
            self._position = positions.get

    def json_path(self, spec: RunSpec) -> Path:
        return self.runs_dir / f"{spec.run_id}.json"

    def npz_path(self, spec: RunSpec) -> Path:
        return self.runs_dir / f"{spec.run_id}.npz"

    def spec_of(self, record: Mapping[str, Any]) -> RunSpec | None:
        """The spec whose run `record` (a per-run JSON or a runs.csv row) is, or None."""
        try:
            run_id = (f"{_cell_id(str(record['scenario']), str(record['planner']))}__"
                      f"{int(record['run']):03d}-{int(record['seed'])}")
        except (KeyError, TypeError, ValueError):
            return None
        position = self._position(run_id)
        return None if position is None else self.specs[position]

    def load(self, spec: RunSpec) -> dict[str, Any] | None:
        """The run's record, or None when there is none to trust: the JSON is missing, does
        not parse, is not a record of this spec or holds a field the tables cannot read
        (`record_problem`), or says the run finished but its trajectory file is missing."""
        try:
            record = json.loads(self.json_path(spec).read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError):
            return None
        if record_problem(record, spec) is not None:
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

    def recorded(self) -> dict[int, dict[str, Any]]:
        """Every recorded run of the sweep (finished or failed), by its position in
        `specs`, in that order; found from the JSON files in runs/, not by asking every
        spec."""
        try:
            names = [entry.name for entry in os.scandir(self.runs_dir)]
        except (FileNotFoundError, NotADirectoryError):
            return {}
        found = {}
        for name in names:
            if name.endswith(".json") and not name.startswith("."):
                position = self._position(name[: -len(".json")])
                if position is not None:
                    record = self.load(self.specs[position])
                    if record is not None:
                        found[position] = record
        return dict(sorted(found.items()))

    def records(self) -> list[dict[str, Any]]:
        """Every recorded run of the sweep (finished or failed), in spec order."""
        return list(self.recorded().values())

    def write(self, spec: RunSpec, record: dict[str, Any],
              result: RunResult | None = None) -> None:
        """Trajectory first, then the JSON: a run with a JSON is complete."""
        from eospp.results.files import atomic_write_json
        from eospp.results.storage import save_trajectory

        if result is not None:
            save_trajectory(result, self.npz_path(spec))
        atomic_write_json(self.json_path(spec), record)

    def remove_partial_files(self) -> None:
        """Temporary files left by a process killed in the middle of a write."""
        if self.runs_dir.is_dir():
            for tmp in self.runs_dir.glob(".*.tmp"):
                tmp.unlink(missing_ok=True)


def run_sweep(specs: Sequence[RunSpec], out: str | Path, executor: Executor, *,
              resume: bool = False, progress: Progress | None = None,
              in_flight: int | None = None) -> list[dict[str, Any]]:
    """Run every spec not yet finished in `out` through `executor`; return all records.

    At most `in_flight` runs (default `IN_FLIGHT_PER_WORKER` a core) are with the executor
    at a time, running or queued; the next spec is made when one of them finishes, so a
    sweep of any length holds only those, plus the records of the finished runs. Each run
    is written when it finishes; runs.csv is rewritten after it (less often once that takes
    long: at most a tenth of the time) and when the sweep ends, however it ends, so an
    interruption (Ctrl-C raises KeyboardInterrupt out of here, after cancelling what has not
    started) loses at most the runs in flight. `resume=False` refuses a DIR that already
    holds results of these specs; `resume=True` skips the finished ones and redoes the
    rest, including runs that failed with an error and runs whose files cannot be trusted
    (`Sweep.load`).
    """
    from eospp.experiments.executors import available_cores
    from eospp.results.files import own_folder

    in_flight = IN_FLIGHT_PER_WORKER * available_cores() if in_flight is None else in_flight
    if in_flight < 1:
        raise ValueError(f"in_flight: must be >= 1, got {in_flight}")
    sweep = Sweep(out, specs)
    own_folder(sweep.runs_dir)  # a symbolic link there is refused, before anything runs
    sweep.remove_partial_files()
    # Resume trusts nothing: a finished run counts only with a trajectory that loads.
    recorded = {i: r for i, r in sweep.recorded().items()
                if not is_finished(r) or sweep.trajectory_readable(specs[i])}
    done = {i for i, r in recorded.items() if is_finished(r)}
    if done and not resume:
        raise SweepError(f"{sweep.out} already holds {len(done)} finished runs of this sweep; "
                         "pass --resume to continue it, or choose another --out")
    todo = ((i, spec) for i, spec in enumerate(specs) if i not in done)
    csv = RunsCsv(sweep.out / RUNS_CSV)
    progress = progress or Progress(enabled=False)
    progress.start(len(specs), [recorded[i] for i in sorted(done)])
    futures: dict[Future, tuple[int, RunSpec]] = {}
    writing: list[tuple[int, RunSpec]] = []  # the run being kept, while it is

    def keep(i: int, spec: RunSpec, record: dict[str, Any],
             result: RunResult | None = None) -> None:
        writing.append((i, spec))
        sweep.write(spec, record, result)
        recorded[i] = json.loads(json.dumps(record, allow_nan=False))  # as on disk
        writing.clear()
        csv.write(recorded)
        progress.update(record)

    try:
        while True:
            batch = list(itertools.islice(todo, in_flight - len(futures)))
            for i, spec in batch:
                try:
                    futures[executor.submit(execute, spec)] = (i, spec)
                except Exception as exc:  # the executor takes no more work (a worker died)
                    keep(i, spec, failure_record(spec, exc))
            if not futures and not batch:
                break
            finished, _ = wait(futures, timeout=1.0, return_when=FIRST_COMPLETED)
            for fut in finished:
                i, spec = futures.pop(fut)
                try:
                    outcome = fut.result()
                except Exception as exc:  # the worker died or the task could not be sent
                    keep(i, spec, failure_record(spec, exc))
                else:
                    keep(i, spec, outcome_record(outcome), outcome.result)
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise
    finally:
        # A signal between a run's JSON landing and `recorded` holding it: the disk decides.
        for i, spec in writing:
            on_disk = sweep.load(spec)
            if on_disk is not None:
                recorded[i] = on_disk
        progress.close()
        csv.write(recorded, now=True)
    return [recorded[i] for i in sorted(recorded)]


