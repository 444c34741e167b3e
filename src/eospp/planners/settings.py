"""The `[planner]` table: which optimiser the eospp planner runs and how (docs/model.md, The problem
and The ES)."""

from __future__ import annotations

from dataclasses import dataclass, field

from eospp.optimizers.budget import Budget
from eospp.optimizers.es import ESConfig
from eospp.planners.variants import DEFAULT_HORIZON, DEFAULT_PRESET, MAX_HORIZON, Preset
from eospp.problem.collision import CollisionCheck


@dataclass(frozen=True)
class PlannerSettings:
    """The `[planner]` table: ES settings (docs/model.md, The ES) and the problem's options
    (docs/model.md, The problem)."""

    es: ESConfig = field(default_factory=ESConfig)
    collision_check: CollisionCheck = CollisionCheck.SWEPT
    penalty_weight: float = 1.0  # w_p
    delta: float = 1.0  # m, buffer margin of the warning penalty
    budget: Budget | None = None  # None: one planning interval of wall clock
    fallback: bool = True  # ours: try a fixed safe set when the ES ends infeasible
    disturbance_observer: bool = True  # ours: the fallback predicts the drift seen last step
    preset: Preset = DEFAULT_PRESET
    horizon: int = DEFAULT_HORIZON  # steps each candidate is scored over (guided preset
    # only; 1: one step)

    def __post_init__(self) -> None:
        for name, kind in (("collision_check", CollisionCheck), ("preset", Preset)):
            value = getattr(self, name)
            try:
                object.__setattr__(self, name, kind(value))
            except ValueError:
                raise ValueError(f"PlannerSettings.{name}: must be one of "
                                 f"{', '.join(kind)}, got {value!r}") from None
        if self.budget is not None and not isinstance(self.budget, Budget):
            raise ValueError(f"PlannerSettings.budget: must be an eospp.Budget or None, got "
                             f"{type(self.budget).__name__}")
        h = self.horizon
        if isinstance(h, bool) or not isinstance(h, int) or not 1 <= h <= MAX_HORIZON:
            raise ValueError(f"PlannerSettings.horizon: must be an integer in [1, {MAX_HORIZON}], "
                             f"got {h!r}")
        if not isinstance(self.es, ESConfig):
            raise ValueError(f"PlannerSettings.es: must be an ESConfig, got "
                             f"{type(self.es).__name__}")


OFFLINE_BUDGETS = {
    Preset.PAPER: Budget(generations=300, patience=30),
    Preset.FAST: Budget(generations=4, patience=1),
    Preset.GUIDED: Budget(generations=300, sweeps=4, patience=30),
}
"""What a step of an offline run (`[run] offline = true`, `eospp run --offline`) plans to,
by preset: at most `generations` generations of the joint ES (`sweeps` sweeps of the
per-UAV coevolution, whose generation visits every UAV), or until `patience` of them in a
row find no better best. No clock is consulted: an offline run is the same on any machine."""


def offline_budget(preset: Preset) -> Budget:
    """The counted stopping rule of one offline planning step for `preset`."""
    return OFFLINE_BUDGETS[Preset(preset)]
