"""Monte Carlo experiments: run specs, executors, Table II and figures (paper §IV).

`runner` runs a list of (scenario, planner, seed) specs through any `concurrent.futures`
executor, writing each run as it finishes; `executors` provides the local process pool and
Dask; `table` and `figures` turn the per-run files into Table II and Figs. 3-8;
`reproduce` is the `eospp reproduce` command built from them.
"""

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

__all__ = [
    "CSV_COLUMNS", "TIMING_COLUMNS", "Progress", "RunOutcome", "RunSpec", "SpecGrid", "Sweep",
    "SweepError", "dask_executor", "execute", "local_executor", "make_specs",
    "open_executor", "read_runs_csv", "run_seed", "run_sweep", "spawn_seeds",
]
