"""The planners a run can fly, by name: the registry the simulator, the experiments, the
environments and the command line share.

Each planner is registered once, with a factory and what it declares it can fly (workspace
dimensions, mixed swarms, the optional package it needs), so asking whether a planner flies
a scenario builds nothing. Besides the built-ins, a name can be:

- a planner registered in this process with `register_planner(name, factory, ...)` (for
  `eospp.run`, `simulate` and the environments in this process; a sweep's worker processes
  do not see it: give them a plug-in or `module:Class`);
- a plug-in: an entry point of the group `eospp.planners` in any installed package, whose
  object is a planner class (or factory) as below; loaded the first time an unknown name is
  looked up or the planners are listed;
- a variant `NAME:VARIANT` of a planner whose parameters are the `[planner]` table (eospp,
  baseline): a preset, a named ablation or `KEY=VALUE` overrides after the colon, joined by
  colons (`eospp:paper`, `eospp:no-es`, `eospp:horizon=3:mu=10`; `eospp.planners.variants`);
- `module:Attribute`, a planner class (or factory) importable from `module`: a name with a
  colon whose part before the first colon is no planner's name.

A factory is called as `factory(scenario, rng, budget)` and returns a planner (an object
with `plan(observation) -> Plan`, `eospp.planners.base.Planner`). A planner class given as a
plug-in or as `module:Attribute` is its own factory; it declares what it flies with class
attributes `dimensions` (default `(2,)`) and `mixed_swarms` (default False), and the first
line of its docstring is its description.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from eospp.planners.errors import (
    PEER_EXTRA,
    NotApplicable,
    PlannerUnavailable,
    supports_mixed_swarms,
)
from eospp.planners.variants import Variant

if TYPE_CHECKING:
    import numpy as np

    from eospp.optimizers.budget import Budget
    from eospp.planners.base import Planner
    from eospp.scenario import Scenario

ENTRY_POINT_GROUP = "eospp.planners"

Factory = Callable[["Scenario", "np.random.Generator", "Budget"], "Planner"]

#: The `[planner]` table's dataclass, by name: the parameters of eospp and baseline, and what
#: a variant (`eospp:paper`, `eospp:horizon=3`) overrides. Imported only when it is read.
PLANNER_SETTINGS = "eospp.planners.settings:PlannerSettings"


@dataclass(frozen=True)
class PlannerEntry:
    """A planner the registry can build, and what it declares it can fly."""

    name: str
    factory: Factory
    description: str = ""
    dimensions: tuple[int, ...] = (2,)
    mixed_swarms: bool = False
    needs: tuple[str, ...] = ()  # modules of optional packages it imports
    extra: str = PEER_EXTRA  # how to install them
    source: str = "built-in"  # built-in, registered, a plug-in's distribution, or module:name
    parameters: type | str | None = None  # a dataclass whose fields are its scenario
    # parameters, or its "module:Class" (imported when read: `parameter_class`)
    variant: Variant | None = None  # the overrides of a variant (`eospp:paper`), else None
    kinematic: bool = False  # flies eq. (1) only: not a scenario with [dynamics]

    def parameter_class(self) -> type | None:
        """The dataclass of its parameters (imported now if given by name), else None."""
        if not isinstance(self.parameters, str):
            return self.parameters
        module, _, attribute = self.parameters.partition(":")
        return getattr(importlib.import_module(module), attribute)

    def takes_variants(self) -> bool:
        """Whether `NAME:VARIANT` names a variant of it: its parameters are the `[planner]`
        table (`PLANNER_SETTINGS`), which variants override."""
        p = self.parameters
        named = p if isinstance(p, str) else (
            f"{p.__module__}:{p.__qualname__}" if p is not None else "")
        return named == PLANNER_SETTINGS

    def check_settings(self, scenario: Scenario) -> None:
        """ValueError (one line, naming the planner) when the variant's overrides contradict
        the scenario's `[planner]` table (lambda below mu); nothing for a plain planner."""
        if self.variant is not None:
            try:
                self.variant.settings(scenario.planner)
            except ValueError as exc:
                raise ValueError(f"planner {self.name!r} on {scenario.name!r}: {exc}") from None

    def missing(self) -> str | None:
        """The first module of `needs` that cannot be found, else None (nothing imported)."""
        for module in self.needs:
            if importlib.util.find_spec(module) is None:
                return module
        return None

    def check_installed(self) -> None:
        """Raise PlannerUnavailable naming the extra when a needed package is missing."""
        module = self.missing()
        if module is not None:
            raise PlannerUnavailable(f"planner {self.name!r} needs the {module!r} package: "
                                     f"{self.extra}")

    def not_applicable(self, scenario: Scenario) -> str | None:
        """Why this planner cannot fly `scenario` (one line), else None."""
        if scenario.dimensions not in self.dimensions:
            only = " and ".join(f"{d}D" for d in self.dimensions) + " only"
            return (f"planner {self.name!r} is {only}: not applicable to the "
                    f"{scenario.dimensions}D scenario {scenario.name!r}")
        if scenario.classes and not self.mixed_swarms:
            return (f"planner {self.name!r} does not support mixed swarms (per-UAV speed "
                    "levels)")
        if self.kinematic and scenario.limits.dynamics is not None:
            return (f"planner {self.name!r} flies eq. (1) only (its safety argument needs a "
                    f"UAV that stops at once): not applicable to the [dynamics] of "
                    f"{scenario.name!r}")
        return None


_REGISTRY: dict[str, PlannerEntry] = {}
_PLUGINS_LOADED = False


def register_planner(name: str, factory: Factory, *, description: str = "",
                     dimensions: tuple[int, ...] = (2,), mixed_swarms: bool = False,
                     needs: tuple[str, ...] = (), extra: str = PEER_EXTRA,
                     source: str = "registered", parameters: type | str | None = None,
                     kinematic: bool = False) -> PlannerEntry:
    """Make `name` a planner of this process (`eospp.run`, `simulate`, the environments;
    not a sweep's worker processes: those need a plug-in or `module:Class`); returns its
    entry. A name of the built-ins or one
    already registered is refused (ValueError), as is one with a colon (reserved for
    variants, `NAME:VARIANT`, and `module:Attribute`)."""
    if not name or ":" in name or name != name.strip():
        raise ValueError(f"planner name {name!r}: must be non-empty, without ':' or spaces "
                         "around it")
    if name in _REGISTRY:
        raise ValueError(f"planner name {name!r} is already registered "
                         f"({_REGISTRY[name].source})")
    entry = PlannerEntry(name=name, factory=factory, description=description,
                         dimensions=_dimensions(name, dimensions), mixed_swarms=bool(mixed_swarms),
                         needs=tuple(needs), extra=extra, source=source,
                         parameters=parameters, kinematic=kinematic)
    _REGISTRY[name] = entry
    return entry


def _dimensions(name: str, dimensions: object) -> tuple[int, ...]:
    """A planner's declared dimensions, checked: a non-empty tuple of 2 and/or 3."""
    try:
        dims = tuple(int(d) for d in dimensions)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        dims = ()
    if not dims or any(d not in (2, 3) for d in dims):
        raise ValueError(f"planner {name!r}: dimensions must be 2 and/or 3, got {dimensions!r}")
    return dims


def _entry_of_object(name: str, obj: object, source: str) -> PlannerEntry:
    """The entry of a plug-in's or a module's object: a PlannerEntry as it is, or a planner
    class or factory declaring itself through its attributes."""
    if isinstance(obj, PlannerEntry):
        return obj
    if not callable(obj):
        raise PlannerUnavailable(f"planner {name!r}: {source} is not a planner class or "
                                 "factory")
    doc = (getattr(obj, "__doc__", None) or "").strip().splitlines()
    return PlannerEntry(name=name, factory=obj, description=doc[0] if doc else "",
                        dimensions=_dimensions(name, getattr(obj, "dimensions", (2,))),
                        mixed_swarms=supports_mixed_swarms(obj),
                        needs=tuple(getattr(obj, "needs", ())), source=source,
                        parameters=getattr(obj, "parameters", None))


def _load_plugins() -> None:
    """Register every entry point of the group `eospp.planners` once; one that cannot be
    loaded stays listed, and fails with one line when it is used."""
    global _PLUGINS_LOADED
    if _PLUGINS_LOADED:
        return
    _PLUGINS_LOADED = True
    from importlib import metadata  # 0.1-0.2 s: only when a name is no built-in's

    for point in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if point.name in _REGISTRY:
            continue
        dist = getattr(point.dist, "name", None) or point.value
        try:
            entry = _entry_of_object(point.name, point.load(), f"plug-in {dist}")
        except Exception as exc:  # a broken plug-in must not break every other planner
            entry = PlannerEntry(name=point.name, factory=_broken(point.name, dist, exc),
                                 description=f"(cannot be loaded: {exc})",
                                 dimensions=(2, 3), mixed_swarms=True,
                                 source=f"plug-in {dist}")
        _REGISTRY[point.name] = replace(entry, name=point.name)


def _broken(name: str, dist: str, exc: Exception) -> Factory:
    def factory(scenario: Scenario, rng: np.random.Generator, budget: Budget) -> Planner:
        raise PlannerUnavailable(f"planner {name!r} (plug-in {dist}) cannot be loaded: {exc}")
    return factory


_VARIANTS: dict[str, PlannerEntry] = {}


def lookup(name: str) -> PlannerEntry:
    """The entry of a planner name (built-in, registered, plug-in, a variant `NAME:VARIANT`
    or `module:Attribute`); ValueError, one line naming the choices, for an unknown one.

    A name with a colon is a variant when what precedes the first colon is a planner's
    name (`eospp:paper`, `eospp:horizon=3`), else `module:Attribute`. Checking a name
    imports nothing of the planners (a plug-in's or a module's name imports that)."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    if name in _VARIANTS:
        return _VARIANTS[name]
    if ":" in name:
        prefix, _, rest = name.partition(":")
        if prefix not in _REGISTRY:
            _load_plugins()
        if prefix in _REGISTRY:
            return _variant(_REGISTRY[prefix], name, rest)
        return _from_module(name)
    _load_plugins()
    if name in _REGISTRY:
        return _REGISTRY[name]
    raise ValueError(f"unknown planner {name!r} (choose from {', '.join(planner_names())}, "
                     "a variant such as eospp:paper, or module:Class)")


def _variant(base: PlannerEntry, name: str, text: str) -> PlannerEntry:
    """The entry of `base`'s variant `text` (after the colon of `name`)."""
    if not base.takes_variants():
        raise ValueError(f"planner {name!r}: {base.name!r} has no [planner] parameters to "
                         f"override (variants are of {', '.join(variant_bases())})")
    variant = Variant.parse(base.name, text)
    overrides = ", ".join(f"{k}={_shown(v)}" for k, v in variant.values().items())
    entry = replace(base, name=name, factory=_variant_factory(base.factory, variant),
                    description=f"{base.name} with {overrides}",
                    source=f"variant of {base.name}", variant=variant)
    _VARIANTS[name] = entry
    return entry


def _shown(value: object) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


def _variant_factory(factory: Factory, variant: Variant) -> Factory:
    def build(scenario: Scenario, rng: np.random.Generator, budget: Budget) -> Planner:
        changed = replace(scenario, planner=variant.settings(scenario.planner))
        return factory(changed, rng, variant.budget(budget))
    return build


def variant_bases() -> tuple[str, ...]:
    """The planners that take variants (`NAME:VARIANT`): those of the `[planner]` table."""
    return tuple(n for n, e in _REGISTRY.items() if e.takes_variants())


def _from_module(name: str) -> PlannerEntry:
    module_name, _, attribute = name.partition(":")
    if not module_name or not attribute or module_name.startswith("."):
        raise ValueError(f"planner {name!r}: give an absolute module:Class")
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # ImportError, or the module failing as it runs
        raise ValueError(f"planner {name!r}: cannot import module {module_name!r} "
                         f"({type(exc).__name__}: {exc})") from None
    obj: Any = module
    for part in attribute.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise ValueError(f"planner {name!r}: module {module_name!r} has no "
                             f"{attribute!r}")
    _REGISTRY[name] = replace(_entry_of_object(name, obj, name), name=name)
    return _REGISTRY[name]


def planner_names() -> tuple[str, ...]:
    """Every planner name: the built-ins first, then registered and plug-in ones."""
    _load_plugins()
    return tuple(_REGISTRY)


def planner_dimensions(planner: Planner) -> tuple[int, ...]:
    """The workspace dimensions a built planner flies: its `dimensions` attribute, else (2,)."""
    return tuple(getattr(planner, "dimensions", (2,)))


def default_budget(scenario: Scenario) -> Budget:
    """The scenario's `[planner]` budget; offline (`[run] offline`), its preset's counted
    stopping rule (`offline_budget`); else one planning interval of wall clock."""
    from eospp.optimizers.budget import Budget
    from eospp.planners.settings import offline_budget

    if scenario.run.offline:
        return offline_budget(scenario.planner.preset)
    return scenario.planner.budget or Budget(seconds=scenario.limits.tau)


def make_planner(name: str, scenario: Scenario, rng: np.random.Generator,
                 budget: Budget | None = None) -> Planner:
    """A fresh planner for one run of `scenario` (holding the formation in a show's holds,
    `eospp.planners.hold`); raises ValueError for an unknown name,
    PlannerUnavailable when its optional dependency is missing and NotApplicable when it
    cannot fly the scenario (another dimension, or a mixed swarm for a planner without
    `mixed_swarms`), each before building it."""
    entry = lookup(name)
    entry.check_installed()
    reason = entry.not_applicable(scenario)
    if reason:
        raise NotApplicable(reason)
    entry.check_settings(scenario)
    planner = entry.factory(scenario, rng, budget or default_budget(scenario))
    if any(scenario.hold_steps()):  # a show's holds: every UAV stays put (planners.hold)
        from eospp.planners.hold import HoldingPlanner

        return HoldingPlanner(planner)
    return planner


def applicable(name: str, scenario: Scenario) -> bool:
    """Whether planner `name` flies `scenario` (its dimension and its classes), from what
    it declares, building nothing; PlannerUnavailable for a missing extra and ValueError for
    an unknown name, as `make_planner`."""
    entry = lookup(name)
    entry.check_installed()
    return entry.not_applicable(scenario) is None


# -- the built-ins ---------------------------------------------------------------------


def _eospp(scenario: Scenario, rng: np.random.Generator, budget: Budget) -> Planner:
    from eospp.planners.presets import eospp_planner

    return eospp_planner(scenario.planner, budget, rng)


def _eospp_dec(scenario: Scenario, rng: np.random.Generator, budget: Budget) -> Planner:
    from eospp.comms.decentralised import DecentralisedPlanner

    return DecentralisedPlanner(scenario.planner, budget, rng, scenario.comms)


def _baseline(scenario: Scenario, rng: np.random.Generator, budget: Budget) -> Planner:
    from eospp.planners.baseline import BaselinePlanner

    return BaselinePlanner(scenario.planner, budget, rng,
                           arrival_tolerance=scenario.run.arrival_tolerance)


def _orca(quantize: bool) -> Factory:
    def factory(scenario: Scenario, rng: np.random.Generator, budget: Budget) -> Planner:
        from eospp.planners.orca import ORCAPlanner

        return ORCAPlanner(rng, quantize=quantize)
    return factory


def _cbf(scenario: Scenario, rng: np.random.Generator, budget: Budget) -> Planner:
    from eospp.planners.cbf import CBFPlanner

    return CBFPlanner()


def _capt(scenario: Scenario, rng: np.random.Generator, budget: Budget) -> Planner:
    from eospp.planners.capt import CAPTPlanner

    return CAPTPlanner()


def _navground(name: str) -> Factory:
    def factory(scenario: Scenario, rng: np.random.Generator, budget: Budget) -> Planner:
        from eospp.planners.navground import NavgroundPlanner

        return NavgroundPlanner(name)
    return factory


_BOTH = (2, 3)
for _name, _factory, _description, _dims, _mixed, _needs in (
    ("eospp", _eospp, "EOSPP: the mixed-integer ES each step (preset guided, paper or fast)",
     _BOTH, True, ()),
    ("eospp-dec", _eospp_dec, "EOSPP flown decentrally: each UAV plans on what it hears "
     "over the [comms] network", (2,), False, ()),
    ("baseline", _baseline, "the paper's baseline: one ES plan at t = 0, held", _BOTH,
     True, ()),
    ("orca", _orca(False), "ORCA (RVO2 through pyrvo), continuous speeds", (2,), False,
     ("pyrvo",)),
    ("orca-levels", _orca(True), "ORCA with its velocities snapped to the speed levels",
     (2,), False, ("pyrvo",)),
    ("cbf", _cbf, "a control-barrier-function safety filter, one QP a step (Clarabel)",
     _BOTH, True, ("qpsolvers",)),
    ("capt", _capt, "CAPT: squared-distance assignment, synchronised straight lines", _BOTH,
     False, ()),
    ("nav-hl", _navground("nav-hl"), "navground's HL behaviour", (2,), False,
     ("navground",)),
    ("nav-hrvo", _navground("nav-hrvo"), "navground's HRVO behaviour", (2,), False,
     ("navground",)),
    ("nav-sf", _navground("nav-sf"), "navground's social-force behaviour", (2,), False,
     ("navground",)),
    ("nav-orca", _navground("nav-orca"), "navground's ORCA behaviour", (2,), False,
     ("navground",)),
):
    register_planner(_name, _factory, description=_description, dimensions=_dims,
                     mixed_swarms=_mixed, needs=_needs, source="built-in",
                     parameters=(PLANNER_SETTINGS if _name in ("eospp", "eospp-dec", "baseline")
                                 else None),
                     kinematic=_name == "eospp-dec")

PLANNER_NAMES = tuple(_REGISTRY)  # the built-ins

__all__ = ["ENTRY_POINT_GROUP", "PLANNER_NAMES", "NotApplicable", "PlannerEntry",
           "PlannerUnavailable", "applicable", "default_budget", "lookup", "make_planner",
           "planner_dimensions", "planner_names", "register_planner", "variant_bases"]
