"""The `[planner]` table: which optimiser the eospp planner runs and how (docs/model.md, The problem
and The ES)."""

from __future__ import annotations

from dataclasses import dataclass, field

from eospp.optimizers.budget import Budget
from eospp.optimizers.es import ESConfig
from eospp.params import check, param
from eospp.planners.names import DEFAULT_HORIZON, DEFAULT_PRESET, MAX_HORIZON, Preset
from eospp.problem.collision import CollisionCheck


@dataclass(frozen=True)
class PlannerSettings:
    """The `[planner]` table: ES settings (docs/model.md, The ES), the problem's options
    (docs/model.md, The problem) and the guided preset's stage parameters. Every key is
    declared once, with its range and description, on the dataclass it sets
    (`eospp.planners.keys`)."""

    es: ESConfig = field(default_factory=ESConfig)
    collision_check: CollisionCheck = param(CollisionCheck.SWEPT, None, None,
                                            "how the hard constraints are measured over a "
                                            "step")
    penalty_weight: float = param(1.0, 0.0, None, "w_p, weight of the warning penalty")
    delta: float = param(1.0, 0.0, None, "m, buffer margin of the warning penalty")
    budget: Budget | None = None  # None: one planning interval of wall clock
    fallback: bool = param(True, None, None, "try a fixed safe set when the ES ends "
                           "infeasible")
    disturbance_observer: bool = param(True, None, None, "the fallback predicts the drift "
                                       "seen last step")
    preset: Preset = param(DEFAULT_PRESET, None, None, "the optimiser (docs/model.md)")
    horizon: int = param(DEFAULT_HORIZON, 1, MAX_HORIZON, "steps each candidate is scored "
                         "over (guided only; 1: one step)")
    way_out_steps: int = param(10, 0, 50, "steps of a straight way out of every moving "
                              "obstacle's path each UAV keeps after the step (guided "
                              "only; 0: none)")
    # (key, value) of the guided preset's stage parameters set away from their declared
    # defaults, sorted by key; checked against the declarations when the stages are built
    # (`eospp.planners.keys.stage`)
    stage_params: tuple[tuple[str, float], ...] = ()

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
        check(self)
        if not isinstance(self.es, ESConfig):
            raise ValueError(f"PlannerSettings.es: must be an ESConfig, got "
                             f"{type(self.es).__name__}")
        problem = survival_error(self.es)
        if problem is not None:
            raise ValueError(f"PlannerSettings.es: {problem}")
        object.__setattr__(self, "stage_params", tuple(sorted(self.stage_params)))


def survival_error(es: ESConfig) -> str | None:
    """Why `es` cannot run (mu, lambda) survival (lambda below mu), else None."""
    if es.lam < es.mu:
        return f"lambda ({es.lam}) must be >= mu ({es.mu}): (mu, lambda) survival"
    return None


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
