"""The `[planner]` table's keys, each from its one declaration (`eospp.params.param`) on the
dataclass it sets: `PlannerSettings` (the problem's options, the preset, the horizon),
`ESConfig` (the ES), `StepBudget` (the step budget) and the guided preset's stages
(`Assign`, `Guidance`, `Escapes`, `Escalation`, `Search`, `Straight`). The scenario
reader, the command line's `NAME:KEY=VALUE` and `eospp planners show` read the keys'
defaults, ranges and descriptions here; a new key is a `param` field on one of these
classes.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, TypeVar

from eospp.optimizers.budget import Budget
from eospp.optimizers.es import ESConfig
from eospp.params import Declared, declared, param
from eospp.planners.settings import PlannerSettings, survival_error
from eospp.planners.stages.assign import Assign
from eospp.planners.stages.escalate import Escalation
from eospp.planners.stages.escape import Escapes
from eospp.planners.stages.guide import Guidance
from eospp.planners.stages.search import Search
from eospp.planners.stages.straight import Straight

# the guided preset's stage parameters
STAGES = (Assign, Guidance, Escapes, Escalation, Search, Straight)
_NOT_STAGES = ("ESConfig", "PlannerSettings", "StepBudget")
S = TypeVar("S")


@dataclass(frozen=True)
class StepBudget:
    """The step budget's keys (none given: one planning interval of wall clock)."""

    budget_ms: float | None = param(None, 0.0, None, "ms of wall clock per step",
                                    low_open=True, kind=float)
    generations: int | None = param(None, 0, None, "ES generations per step (0: the "
                                    "heuristics' seeds only; beside a time budget, "
                                    "whichever ends first)", kind=int)
    evaluations: int | None = param(None, 1, None, "fitness evaluations per step (>= mu)",
                                    kind=int)


@functools.cache
def planner_keys() -> Mapping[str, Declared]:
    """Every key of the `[planner]` table by name, in the order a scenario file lists them."""
    out: dict[str, Declared] = {}
    for d in (*declared(ESConfig), *declared(PlannerSettings), *declared(StepBudget),
              *(d for stage in STAGES for d in declared(stage))):
        if d.key in out:
            raise RuntimeError(f"[planner] key {d.key!r}: declared by {out[d.key].owner} and "
                               f"{d.owner}")
        out[d.key] = d
    return out


def value_of(settings: PlannerSettings, key: str) -> Any:
    """The value `settings` gives `key` (None: a budget key not set)."""
    d = planner_keys()[key]
    if d.owner == "ESConfig":
        return getattr(settings.es, d.field)
    if d.owner == "PlannerSettings":
        return getattr(settings, d.field)
    if d.owner == "StepBudget":
        b = settings.budget
        if b is None:
            return None
        if key == "budget_ms":
            return None if b.seconds is None else b.seconds * 1000.0
        return getattr(b, key)
    return dict(settings.stage_params).get(key, d.default)


def apply(settings: PlannerSettings, values: Mapping[str, Any]) -> PlannerSettings:
    """`settings` with the keys in `values` (already converted: `Declared.convert` or
    `Declared.parse`) set, the budget keys left to `budget_of`; ValueError when the result
    contradicts itself (lambda below mu)."""
    keys = planner_keys()
    top: dict[str, Any] = {}
    es: dict[str, Any] = {}
    stages = dict(settings.stage_params)
    for key, value in values.items():
        d = keys[key]
        if d.owner == "ESConfig":
            es[d.field] = value
        elif d.owner == "PlannerSettings":
            top[d.field] = value
        elif d.owner != "StepBudget":
            stages[key] = value
    if es:
        new_es = replace(settings.es, **es)
        problem = survival_error(new_es)
        if problem is not None:
            raise ValueError(problem)
        top["es"] = new_es
    top["stage_params"] = tuple(sorted((k, v) for k, v in stages.items()
                                       if v != keys[k].default))
    return replace(settings, **top)


def budget_of(values: Mapping[str, Any], budget: Budget | None) -> Budget | None:
    """`budget` with the budget keys in `values` set (budget_ms in ms); None stays None
    when `values` sets none of them."""
    changes: dict[str, Any] = {}
    if "budget_ms" in values:
        changes["seconds"] = values["budget_ms"] / 1000.0
    for key in ("generations", "evaluations"):
        if key in values:
            changes[key] = values[key]
    if not changes:
        return budget
    return Budget(**changes) if budget is None else replace(budget, **changes)


def check_values(settings: PlannerSettings) -> None:
    """ValueError ("mu: must be an integer in [1, 100000], got 0") naming the first key
    whose value in `settings` is outside its declared range, or an unknown stage key."""
    keys = planner_keys()
    for key, _ in settings.stage_params:
        d = keys.get(key)
        if d is None or d.owner in _NOT_STAGES:
            raise ValueError(f"{key}: not a stage parameter (PlannerSettings.stage_params)")
    for key in keys:
        value = value_of(settings, key)
        if value is not None:
            try:
                keys[key].convert(value)
            except ValueError as exc:
                raise ValueError(f"{key}: {exc}") from None


def stage(cls: type[S], settings: PlannerSettings) -> S:
    """The stage parameters `cls` (one of STAGES) that `settings` gives: the declared
    defaults, with `settings.stage_params` set over them; ValueError naming an unknown key
    or a value out of its range."""
    check_values(settings)
    fields = {d.key: d.field for d in declared(cls)}
    return cls(**{fields[k]: v for k, v in settings.stage_params if k in fields})


def table_of(settings: PlannerSettings) -> dict[str, Any]:
    """The `[planner]` table that reads back as `settings`: every key but the unset budget
    keys and the stage parameters at their defaults (a stage key that is none written as
    given, for the reader to refuse)."""
    keys = planner_keys()
    table: dict[str, Any] = {}
    stage_keys = dict(settings.stage_params)
    for key, d in keys.items():
        value = value_of(settings, key)
        if value is None or (d.owner not in _NOT_STAGES and key not in stage_keys):
            continue
        table[key] = str(value) if d.choices else value
    table.update((k, v) for k, v in stage_keys.items() if k not in keys)
    return table


def key_table_source() -> str:
    """The text of `planners/key_table.py`: the declarations as data, for the command line
    to check `NAME:KEY=VALUE` without importing the numerical stack."""
    kinds = {int: "int", float: "float", bool: "bool"}
    rows = []
    for d in planner_keys().values():
        kind = kinds.get(d.kind, d.kind.__name__)
        default = f"{d.kind.__name__}.{d.default.name}" if d.choices else repr(d.default)
        rows.append(f"    Declared({d.key!r}, {d.owner!r}, {d.field!r}, {kind}, {default}, "
                    f"{d.low!r}, {d.high!r}, {d.low_open!r},\n             {d.doc!r}),")
    return KEY_TABLE_HEAD + "\n".join(rows) + "\n)\n"


KEY_TABLE_HEAD = '''"""The `[planner]` keys as data, generated from their declarations by
`eospp.planners.keys.key_table_source` (`PYTHONPATH=src python tests/planners/test_keys.py
--write`; that test fails when this file differs): the command line checks `NAME:KEY=VALUE`
with it before it imports the numerical stack. Not to be edited by hand."""

from __future__ import annotations

from eospp.params import Declared
from eospp.planners.names import Preset
from eospp.problem.collision import CollisionCheck

KEYS = (
'''


__all__ = ["STAGES", "StepBudget", "apply", "budget_of", "check_values", "key_table_source",
           "planner_keys", "stage", "table_of", "value_of"]
