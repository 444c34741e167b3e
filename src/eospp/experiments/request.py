"""What a sweep can be asked for: its limits, choices and defaults, and the checks of what
was asked (planners, scenarios) before any run. Imports nothing of a sweep's machinery, so
the command line builds its options and refuses bad input at once."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from eospp.scenario import Scenario

RUNS_DIR = "runs"  # the per-run files of a sweep, in its output folder
RUNS_CSV = "runs.csv"
#: Most runs per scenario × planner `eospp reproduce` and `eospp compare` accept. The main
#: process holds every finished run's record (about 4 KB) for runs.csv and the tables, and
#: the figures read every trajectory: at this size that stays within a few hundred MB.
MAX_RUNS = 10_000
BACKENDS = ("local", "dask")  # executors: a local process pool, or Dask
FIGURE_FORMATS = ("png", "svg", "pdf")
TABLE_FORMATS = ("md", "tex")  # comparison.md (always written) and comparison.tex
PAPER_COLLISION_CHECK = "endpoint"  # `eospp reproduce`: the paper checks predicted end points

#: `eospp compare`'s default planners and scenarios.
DEFAULT_PLANNERS = ("eospp", "baseline", "orca", "orca-levels", "cbf", "capt")
DEFAULT_SCENARIOS = ("obstacle", "obstacle-blocking", "wind", "dense-field", "narrow-gap",
                     "crossing", "swap")


class SweepError(Exception):
    """A sweep cannot start as asked (e.g. DIR holds results and resume was not asked)."""


def load_scenarios(names: Sequence[str]) -> list[Scenario]:
    """Built-in names or TOML files; raises ScenarioError naming the bad one (an unknown
    built-in name before any scenario is built)."""
    from eospp.scenario import builtin_scenario, builtin_text, load_scenario

    for name in names:
        if not name.endswith(".toml"):
            builtin_text(name)
    return [load_scenario(n) if n.endswith(".toml") else builtin_scenario(n) for n in names]


def check_planners(names: Sequence[str], scenarios: Sequence[Scenario] = ()) -> None:
    """Every planner known and installed, before any run starts; raises SweepError for an
    unknown one or a variant whose overrides contradict a scenario's `[planner]` table
    (lambda below mu), and PlannerUnavailable for one whose extra is missing (a planner
    that does not fly a scenario's dimension passes: its cells are n/a). Without scenarios:
    the names only (imports nothing of the planners)."""
    from eospp.world.registry import lookup

    for name in names:
        try:
            entry = lookup(name)
            entry.check_installed()
            for scenario in scenarios:
                entry.check_settings(scenario)
        except ValueError as exc:
            raise SweepError(f"--planners: {exc}") from None
