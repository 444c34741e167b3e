"""Variants as planners: `eospp:paper`, `eospp:no-es`, `eospp:horizon=3`, side by side with
`module:Class`; checked without importing the planner stack."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from eospp import builtin_scenario
from eospp.optimizers.budget import Budget
from eospp.planners.settings import PlannerSettings, Preset
from eospp.planners.variants import NAMED, PARAMETERS, Variant
from eospp.problem.step import CollisionCheck
from eospp.world.loop import run
from eospp.world.registry import lookup, make_planner


@pytest.mark.parametrize("name, preset, horizon", [
    ("eospp:paper", Preset.PAPER, 5),
    ("eospp:fast", Preset.FAST, 5),
    ("eospp:h1", Preset.GUIDED, 1),
    ("eospp:horizon=3", Preset.GUIDED, 3),
    ("eospp:paper:horizon=2", Preset.PAPER, 2),
    ("eospp:horizon=2:h1", Preset.GUIDED, 1),  # a later part wins
])
def test_a_variant_builds_the_planner_with_its_overrides(name, preset, horizon) -> None:
    scenario = builtin_scenario("swap")
    planner = make_planner(name, scenario, np.random.default_rng(0), Budget(generations=3))
    assert planner.settings.preset == preset and planner.settings.horizon == horizon
    assert lookup(name).source == "variant of eospp"
    assert lookup(name).dimensions == lookup("eospp").dimensions


def test_es_overrides_reach_the_es_and_generations_the_budget() -> None:
    scenario = builtin_scenario("swap")
    v = lookup("eospp:mu=10:lambda=20:no-es").variant
    settings = v.settings(scenario.planner)
    assert (settings.es.mu, settings.es.lam) == (10, 20)
    assert v.budget(Budget(seconds=0.2)) == Budget(seconds=0.2, generations=0)
    assert v.budget(Budget(generations=60)) == Budget(generations=0)
    planner = make_planner("baseline:mu=10:lambda=20", scenario, np.random.default_rng(0),
                           Budget(generations=2))
    assert (planner._once.settings.es.mu, planner._once.settings.es.lam) == (10, 20)


def test_a_variant_that_changes_nothing_flies_as_the_planner_itself() -> None:
    """`eospp:guided` is the default planner: the same seed gives the same flight."""
    scenario = builtin_scenario("swap")
    a = run(scenario, "eospp", seed=3, budget=Budget(generations=2))
    b = run(scenario, "eospp:guided", seed=3, budget=Budget(generations=2))
    assert b.planner == "eospp:guided" and a.planner == "eospp-guided"
    assert np.array_equal(a.positions, b.positions)


def test_no_es_runs_no_generation_and_differs_from_the_full_search() -> None:
    scenario = builtin_scenario("u-trap")
    full = run(scenario, "eospp", seed=0, budget=Budget(generations=10))
    none = run(scenario, "eospp:no-es", seed=0, budget=Budget(generations=10))
    assert none.planner == "eospp:no-es"
    assert float(np.max(none.generations)) == 0.0 < float(np.mean(full.generations))


@pytest.mark.parametrize("name, words", [
    ("eospp:horizon=0", ["horizon", "[1, 50]", "'0'"]),
    ("eospp:horizon=x", ["horizon", "'x'"]),
    ("eospp:mu=1.5", ["mu", "integer"]),
    ("eospp:mu=1_0", ["mu", "integer in [1, 100000]", "'1_0'"]),
    ("eospp:crossover_rate=2", ["crossover_rate", "[0, 1]"]),
    ("eospp:sigma0=0", ["sigma0", "(0, ∞)"]),
    ("eospp:generations=-1", ["generations"]),
    ("eospp:fallback=maybe", ["fallback", "true or false"]),
    ("eospp:preset=slow", ["preset", "guided"]),
    ("eospp:bogus", ["unknown variant 'bogus'", "no-es", "KEY=VALUE"]),
    ("eospp:colour=red", ["unknown parameter 'colour'", "horizon"]),
    ("eospp:", ["empty part"]),
    ("eospp:paper::h1", ["empty part"]),
    ("orca:paper", ["'orca' has no [planner] parameters", "eospp, eospp-dec, baseline"]),
])
def test_a_bad_variant_is_one_value_error_naming_it(name, words) -> None:
    with pytest.raises(ValueError) as info:
        lookup(name)
    text = str(info.value)
    assert "\n" not in text and name in text
    for word in words:
        assert word in text


def test_lambda_below_mu_is_refused_against_the_scenario() -> None:
    scenario = builtin_scenario("swap")
    entry = lookup("eospp:mu=80")  # the name is fine; the scenario's lambda is 60
    with pytest.raises(ValueError, match=r"lambda \(60\) must be >= mu \(80\)"):
        entry.check_settings(scenario)
    with pytest.raises(ValueError, match="lambda"):
        make_planner("eospp:mu=80", scenario, np.random.default_rng(0), Budget(generations=1))
    entry.check_settings(scenario.with_planner(es=replace(scenario.planner.es, lam=90)))


def test_a_prefix_that_is_no_planner_is_module_class() -> None:
    entry = lookup("eospp.planners.capt:CAPTPlanner")
    assert entry.variant is None and entry.source == "eospp.planners.capt:CAPTPlanner"
    with pytest.raises(ValueError, match="cannot import module 'nosuch'"):
        lookup("nosuch:Planner")


def test_every_named_variant_and_parameter_is_one_the_settings_take() -> None:
    """The light table agrees with PlannerSettings: each named variant applies, each
    parameter's range ends are accepted and just past them refused by the settings too."""
    base = PlannerSettings()
    for name in NAMED:
        Variant.parse("eospp", name).settings(base)
    assert PARAMETERS["preset"].choices == tuple(Preset)
    assert PARAMETERS["collision_check"].choices == tuple(CollisionCheck)
    h = PARAMETERS["horizon"]
    assert replace(base, horizon=int(h.high)).horizon == h.high
    with pytest.raises(ValueError):
        replace(base, horizon=int(h.high) + 1)


def test_checking_a_name_imports_no_numerical_package() -> None:
    code = ("import sys; from eospp.world.registry import lookup; lookup('eospp:paper:h1');"
            "lookup('orca'); from eospp.cli import main\n"
            "try:\n    lookup('bogus')\nexcept ValueError:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('numpy', 'scipy', 'numba', 'matplotlib')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
