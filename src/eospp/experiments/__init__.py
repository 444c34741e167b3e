"""Monte Carlo experiments: run specs, executors, Table II and figures (paper §IV).

`runner` runs a list of (scenario, planner, seed) specs through any `concurrent.futures`
executor, writing each run as it finishes; `executors` provides the local process pool and
Dask; `table` and `figures` turn the per-run files into Table II and Figs. 3-8;
`reproduce` is the `eospp reproduce` command built from them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_EXPORTS = {
    "dask_executor": "executors", "local_executor": "executors", "open_executor": "executors",
    **{name: "runner" for name in (
        "CSV_COLUMNS", "TIMING_COLUMNS", "Progress", "RunOutcome", "RunSpec", "SpecGrid",
        "Sweep", "SweepError", "execute", "make_specs", "read_runs_csv", "run_seed",
        "run_sweep", "spawn_seeds")},
}

__all__ = [
    "CSV_COLUMNS", "TIMING_COLUMNS", "Progress", "RunOutcome", "RunSpec", "SpecGrid", "Sweep",
    "SweepError", "dask_executor", "execute", "local_executor", "make_specs",
    "open_executor", "read_runs_csv", "run_seed", "run_sweep", "spawn_seeds",
]
assert set(__all__) == set(_EXPORTS)


def __getattr__(name: str) -> Any:
    # imported on first use (PEP 562): the command line reads `choices` without the runner
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f"eospp.experiments.{_EXPORTS[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'eospp.experiments' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, imported eagerly
    from eospp.experiments.executors import dask_executor, local_executor, open_executor
    from eospp.experiments.runner import (
        CSV_COLUMNS,
        TIMING_COLUMNS,
        Progress,
        RunOutcome,
        RunSpec,
        SpecGrid,
        Sweep,
        SweepError,
        execute,
        make_specs,
        read_runs_csv,
        run_seed,
        run_sweep,
        spawn_seeds,
    )
