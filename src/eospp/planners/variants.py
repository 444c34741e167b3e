"""Variants of a planner by name: a preset, a named ablation or parameter overrides after a
colon (`eospp:paper`, `eospp:no-es`, `eospp:horizon=3`, `eospp:paper:mu=10:lambda=20`).

A variant changes a planner's `[planner]` settings (`PlannerSettings`) and its step budget
when the planner is built; the parts after the name apply left to right, a later one
winning. Names are parsed and checked here with the standard library alone, so the command
line validates one without importing the planner stack.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import Any

from eospp.problem.collision import CollisionCheck


class Preset(StrEnum):
    """The optimiser behind the `eospp` planner."""

    PAPER = "paper"  # the ES of docs/model.md, The ES, exactly as the paper states it
    FAST = "fast"  # eospp.optimizers.coevolution (ours)
    GUIDED = "guided"  # ours, the default: geodesic guidance, a multi-step horizon, the
    # optimiser picked by swarm size (eospp.planners.guided)


DEFAULT_PRESET = Preset.GUIDED
DEFAULT_HORIZON = 5  # steps each candidate is scored over (guided preset only)
MAX_HORIZON = 50  # steps
MAX_ES_SIZE = 100_000  # mu, lambda, tournament size: beyond this one generation exhausts memory

_BOOLEANS = {"true": True, "yes": True, "on": True, "1": True,
             "false": False, "no": False, "off": False, "0": False}


@dataclass(frozen=True)
class Parameter:
    """One parameter a variant can override: its kind, its range and what it sets."""

    name: str
    kind: type  # int, float, bool or str (str: one of `choices`)
    description: str
    where: str  # "settings" (a PlannerSettings field), "es" (an ESConfig field) or "budget"
    field: str  # the field it sets there
    low: float = -math.inf  # inclusive, for int and float
    high: float = math.inf  # inclusive
    low_open: bool = False  # low itself excluded (a float > low)
    choices: tuple[str, ...] = ()

    def range_text(self) -> str:
        """The values accepted, as `eospp planners show` prints them."""
        if self.kind is bool:
            return "true or false"
        if self.kind is str:
            return " | ".join(self.choices)
        lo = "(" if self.low_open else "["
        hi = "∞)" if math.isinf(self.high) else f"{_number(self.high)}]"
        return f"{'integer' if self.kind is int else 'number'} in {lo}{_number(self.low)}, {hi}"

    def parse(self, text: str) -> Any:
        """The value of `text`; ValueError (the range) when it is not one."""
        if self.kind is bool:
            if text.lower() not in _BOOLEANS:
                raise ValueError(f"{self.name} must be true or false, got {text!r}")
            return _BOOLEANS[text.lower()]
        if self.kind is str:
            if text not in self.choices:
                raise ValueError(f"{self.name} must be one of {', '.join(self.choices)}, "
                                 f"got {text!r}")
            return text
        try:  # digits as written: no "1_000" (two names, one value, one file name)
            value: float = math.nan if "_" in text else (
                int(text) if self.kind is int else float(text))
        except ValueError:
            value = math.nan
        below = value <= self.low if self.low_open else value < self.low
        if not math.isfinite(value) or below or value > self.high:
            raise ValueError(f"{self.name} must be an {self.range_text()}, got {text!r}")
        return value


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def _es(name: str, field: str, kind: type, description: str, **bounds: Any) -> Parameter:
    return Parameter(name, kind, description, "es", field, **bounds)


def _settings(name: str, kind: type, description: str, **bounds: Any) -> Parameter:
    return Parameter(name, kind, description, "settings", name, **bounds)


#: Every parameter a variant can override, by the name written after the colon.
PARAMETERS: Mapping[str, Parameter] = {p.name: p for p in (
    _settings("preset", str, "the optimiser (docs/model.md)", choices=tuple(Preset)),
    _settings("horizon", int, "steps each candidate is scored over (guided only)", low=1,
              high=MAX_HORIZON),
    Parameter("generations", int, "ES generations per step (0: the heuristics' seeds "
              "only; beside a time budget, whichever ends first)", "budget", "generations",
              low=0),
    _es("mu", "mu", int, "parents", low=1, high=MAX_ES_SIZE),
    _es("lambda", "lam", int, "offspring (>= mu)", low=1, high=MAX_ES_SIZE),
    _es("tournament_size", "tournament_size", int, "tournament size", low=1,
        high=MAX_ES_SIZE),
    _es("crossover_rate", "crossover_rate", float, "p_c", low=0.0, high=1.0),
    _es("mutation_rate", "mutation_rate", float, "p_m", low=0.0, high=1.0),
    _es("sigma0", "sigma0", float, "rad, initial heading step size", low=0.0, low_open=True),
    _es("zeta0", "zeta0", float, "initial speed-level step size", low=0.0, low_open=True),
    _settings("penalty_weight", float, "w_p, weight of the warning penalty", low=0.0),
    _settings("delta", float, "m, buffer margin of the warning penalty", low=0.0),
    _settings("fallback", bool, "try a fixed safe set when the ES ends infeasible"),
    _settings("disturbance_observer", bool, "the fallback predicts the drift seen last "
              "step"),
    _settings("collision_check", str, "how the hard constraints are measured over a step",
              choices=tuple(CollisionCheck)),
)}

#: Named variants: the presets and the ablations of the default planner.
NAMED: Mapping[str, tuple[tuple[str, str], ...]] = {
    **{str(p): (("preset", str(p)),) for p in Preset},
    "no-es": (("generations", "0"),),
    "h1": (("horizon", "1"),),
    "no-fallback": (("fallback", "false"),),
    "no-observer": (("disturbance_observer", "false"),),
}
NAMED_DESCRIPTIONS: Mapping[str, str] = {
    "guided": f"the default preset: guidance, a {DEFAULT_HORIZON}-step horizon, makespan-first "
              "assignment",
    "paper": "the paper's ES exactly (no guidance, one step deep)",
    "fast": "per-UAV coevolution (docs/performance.md)",
    "no-es": "generations=0: the heuristics' seeds only, no evolutionary search",
    "h1": "horizon=1: candidates scored over one step",
    "no-fallback": "fallback=false: no fixed safe set when the ES ends infeasible",
    "no-observer": "disturbance_observer=false: the fallback ignores the drift",
}


@dataclass(frozen=True)
class Variant:
    """A planner's overrides, in the order given: (parameter name, value) pairs."""

    overrides: tuple[tuple[str, Any], ...]

    @classmethod
    def parse(cls, planner: str, text: str) -> Variant:
        """The variant `text` (what follows `planner:`); ValueError, one line naming the
        bad part, for an unknown name, an unknown parameter or a value out of its range."""
        full = f"{planner}:{text}"
        pairs: list[tuple[str, Any]] = []
        for part in text.split(":"):
            if not part.strip():
                raise ValueError(f"planner {full!r}: an empty part between colons (give "
                                 f"{planner}:NAME or {planner}:KEY=VALUE)")
            if "=" not in part:
                if part not in NAMED:
                    raise ValueError(f"planner {full!r}: unknown variant {part!r} (choose "
                                     f"from {', '.join(NAMED)}, or KEY=VALUE with KEY one "
                                     f"of {', '.join(PARAMETERS)})")
                steps = NAMED[part]
            else:
                key, _, value = part.partition("=")
                steps = ((key, value),)
            for key, value in steps:
                if key not in PARAMETERS:
                    raise ValueError(f"planner {full!r}: unknown parameter {key!r} (choose "
                                     f"from {', '.join(PARAMETERS)})")
                try:
                    pairs.append((key, PARAMETERS[key].parse(value)))
                except ValueError as exc:
                    raise ValueError(f"planner {full!r}: {exc}") from None
        return cls(tuple(pairs))

    def values(self) -> dict[str, Any]:
        """Each overridden parameter's final value (a later override wins)."""
        return dict(self.overrides)

    def settings(self, settings: Any) -> Any:
        """`settings` (a PlannerSettings) with the overrides applied; ValueError when they
        contradict it (lambda below mu)."""
        top: dict[str, Any] = {}
        es: dict[str, Any] = {}
        for key, value in self.values().items():
            p = PARAMETERS[key]
            if p.where == "settings":
                top[p.field] = value
            elif p.where == "es":
                es[p.field] = value
        if es:
            top["es"] = replace(settings.es, **es)
        changed = replace(settings, **top) if top else settings
        if changed.es.lam < changed.es.mu:
            raise ValueError(f"lambda ({changed.es.lam}) must be >= mu ({changed.es.mu}): "
                             "(mu, lambda) survival")
        return changed

    def budget(self, budget: Any) -> Any:
        """The step budget (a Budget) with the overrides applied."""
        generations = self.values().get("generations")
        return budget if generations is None else replace(budget, generations=generations)


__all__ = ["DEFAULT_HORIZON", "DEFAULT_PRESET", "MAX_ES_SIZE", "MAX_HORIZON", "NAMED",
           "NAMED_DESCRIPTIONS", "PARAMETERS", "Parameter", "Preset", "Variant"]
