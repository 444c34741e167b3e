"""When an optimiser stops: a `Budget` (limits that compose: time OR generations OR
evaluations, OR no better best for `patience` generations) and the `Deadline` of one
planning step (a clock and an absolute end).

The deadline is made once, when a planner's `plan()` is entered, and handed to everything
that works within the step (the optimiser, then the fallback), so building the step's
problem counts against the budget and no part of the step can run past it, whichever clock
the budget uses.
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Budget:
    """When to stop: whichever limit is reached first; at least one must be set."""

    seconds: float | None = None  # s, wall clock (time.perf_counter)
    generations: int | None = None
    evaluations: int | None = None
    cpu_time: bool = False  # measure `seconds` in this process's CPU time (benchmarks on a
    # shared machine: the budget a dedicated core would give), time.process_time
    patience: int | None = None  # generations in a row without a better best (Deb's
    # ordering) after which the run has converged; None: never
    sweeps: int | None = None  # the per-UAV coevolution's cap: its generation is a sweep
    # over every UAV, N times a joint-ES generation's work; None: `generations` caps it too

    def __post_init__(self) -> None:
        if self.seconds is None and self.generations is None and self.evaluations is None:
            raise ValueError("Budget needs seconds, generations or evaluations")
        if self.seconds is not None:
            s = self.seconds
            if (isinstance(s, bool) or not isinstance(s, numbers.Real)
                    or not math.isfinite(s) or s < 0.0):
                raise ValueError(f"Budget.seconds: must be a finite number >= 0, got {s!r}")
            object.__setattr__(self, "seconds", float(s))
        for name in ("generations", "evaluations", "patience", "sweeps"):
            value = getattr(self, name)
            if value is None:
                continue
            least = 1 if name == "patience" else 0
            if (isinstance(value, bool) or not isinstance(value, numbers.Integral)
                    or value < least):
                raise ValueError(f"Budget.{name}: must be an integer >= {least}, got {value!r}")
            object.__setattr__(self, name, int(value))
        if not isinstance(self.cpu_time, bool):
            raise ValueError(f"Budget.cpu_time: must be True or False, got {self.cpu_time!r}")

    def clock(self) -> Callable[[], float]:
        """The clock `seconds` is measured with."""
        return time.process_time if self.cpu_time else time.perf_counter

    def deadline(self) -> Deadline:
        """The deadline of a step that starts now."""
        return Deadline.start(self)

    def reached(self, deadline: Deadline, generations: int, evaluations: int,
                next_cost: int, next_seconds: float = 0.0, stalled: int = 0, *,
                sweeps: bool = False) -> str | None:
        """The name of the limit that stops a run before its next generation, or None.

        next_cost: evaluations the next generation needs; next_seconds: how long it is
        expected to take. A generation that would end past the deadline is not started,
        so a time budget is kept rather than overrun by up to one generation. stalled:
        generations in a row that found no better best ("converged" at `patience`);
        sweeps: the caller's generations are sweeps (the `sweeps` cap applies when set).
        """
        cap = self.sweeps if sweeps and self.sweeps is not None else self.generations
        if cap is not None and generations >= cap:
            return "generations"
        if self.patience is not None and stalled >= self.patience:
            return "converged"
        if self.evaluations is not None and evaluations + next_cost > self.evaluations:
            return "evaluations"
        if deadline.remaining() <= next_seconds:
            return "seconds"
        return None


@dataclass(frozen=True)
class Deadline:
    """An absolute end on a clock; `end = inf` for a counted budget (no time limit)."""

    clock: Callable[[], float]
    end: float

    @classmethod
    def start(cls, budget: Budget) -> Deadline:
        clock = budget.clock()
        end = math.inf if budget.seconds is None else clock() + budget.seconds
        return cls(clock, end)

    @classmethod
    def never(cls) -> Deadline:
        return cls(time.perf_counter, math.inf)

    def remaining(self) -> float:
        """Seconds left on the deadline's clock (inf without a time limit)."""
        return self.end - self.clock() if self.end < math.inf else math.inf

    def passed(self) -> bool:
        return self.end < math.inf and self.clock() >= self.end
