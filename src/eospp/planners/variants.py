"""Variants of a planner by name: a preset, a named ablation or parameter overrides after a
colon (`eospp:paper`, `eospp:no-es`, `eospp:horizon=3`, `eospp:paper:mu=10:lambda=20`).

A variant changes a planner's `[planner]` settings (`PlannerSettings`) and its step budget
when the planner is built; the parts after the name apply left to right, a later one
winning. A `KEY=VALUE` part is read and checked by the key's declaration, the one the
scenario reader uses (`eospp.planners.keys`), through its copy as data generated from it
(`planners/key_table.py`), so the command line validates a name with the standard library
alone, before it imports the numerical stack.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from eospp.params import Declared
from eospp.planners.key_table import KEYS
from eospp.planners.names import DEFAULT_HORIZON, DEFAULT_PRESET, MAX_HORIZON, Preset

#: Every key a variant can override (every `[planner]` key), by name.
PARAMETERS: Mapping[str, Declared] = {d.key: d for d in KEYS}

#: Named variants: the presets and the ablations of the default planner.
NAMED: Mapping[str, tuple[tuple[str, Any], ...]] = {
    **{str(p): (("preset", p),) for p in Preset},
    "no-es": (("generations", 0),),
    "h1": (("horizon", 1),),
    "no-fallback": (("fallback", False),),
    "no-observer": (("disturbance_observer", False),),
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
                                     f"from {', '.join(NAMED)}, or KEY=VALUE with a key "
                                     f"that `eospp planners show {planner}` lists)")
                pairs.extend(NAMED[part])
                continue
            key, _, value = part.partition("=")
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
        from eospp.planners.keys import apply

        return apply(settings, self.values())

    def budget(self, budget: Any) -> Any:
        """The step budget (a Budget) with the overrides applied."""
        from eospp.planners.keys import budget_of

        return budget_of(self.values(), budget)


__all__ = ["DEFAULT_HORIZON", "DEFAULT_PRESET", "MAX_HORIZON", "NAMED", "NAMED_DESCRIPTIONS",
           "PARAMETERS", "Preset", "Variant"]
