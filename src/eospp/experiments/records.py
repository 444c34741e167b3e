"""The per-run records of a sweep and runs.csv: which keys a record has and what each must
hold, when a run counts as finished, and the CSV rebuilt from the records."""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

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
    "congestion_lower_bound", "lower_bound",
)
#: Keys every per-run record has (`outcome_record`, `failure_record`); a JSON without them
#: is not a record and its run is redone.
RECORD_KEYS = frozenset({"scenario", "planner", "seed", "run", "success", "outcome", "error"})
#: What each field the tables, figures and progress read must hold in a finished run's
#: record: a count (an integer >= 0), a measure (a finite number >= 0) or a signed measure
#: (a finite number: a clearance is negative inside an obstacle); a measure may be None
#: where the run has none (JSON has no inf). A field a record lacks is read as missing (a
#: sweep written before the field existed); `steps` must be there.
RECORD_COUNTS = ("steps", "safety_violations", "workspace_violations", "infeasible_steps",
                 "lower_bound_steps", "makespan_lower_bound", "congestion_lower_bound",
                 "lower_bound")
RECORD_MEASURES = ("flight_time", "path_length", "min_separation", "mean_generations",
                   "plan_time_ms_p50", "plan_time_ms_p99", "plan_time_ms_max",
                   "lower_bound_path_length", "mean_heading_change", "mean_speed_change",
                   "wall_time_s")
RECORD_SIGNED_MEASURES = ("min_clearance",)
FINISHED_OUTCOMES = ("success", "collision", "timeout")
TIMING_COLUMNS = ("plan_time_ms_p50", "plan_time_ms_p99", "plan_time_ms_max", "wall_time_s")


def is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def is_count(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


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


class RunsCsv:
    """runs.csv, rewritten from the records in memory; skipped while the time since the
    last write is under 9 times what that write took (a large sweep's file takes a second
    or more to write), unless `now`."""

    def __init__(self, path: Path):
        self.path = path
        self.next_write = -math.inf  # time.monotonic(), s

    def write(self, records: Mapping[int, dict[str, Any]], now: bool = False) -> None:
        t0 = time.monotonic()
        if not now and t0 < self.next_write:
            return
        write_runs_csv(self.path, (records[i] for i in sorted(records)))
        t1 = time.monotonic()
        self.next_write = t1 + 9.0 * (t1 - t0)
