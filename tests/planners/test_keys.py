"""The `[planner]` table's keys come from one place, their declarations: the scenario file,
`NAME:KEY=VALUE` and `eospp planners show` read the same default, range and description,
and a stage's parameter set in either reaches the stage."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from eospp import builtin_scenario, cli
from eospp.optimizers.budget import Budget
from eospp.optimizers.es import ESConfig
from eospp.params import declared
from eospp.planners.guided import GuidedPlanner
from eospp.planners.key_table import KEYS
from eospp.planners.keys import STAGES, StepBudget, apply, key_table_source, planner_keys
from eospp.planners.settings import PlannerSettings
from eospp.planners.stages.escape import Escapes
from eospp.planners.stages.guide import Guidance
from eospp.planners.stages.search import Search
from eospp.scenario import ScenarioError, parse_scenario
from eospp.scenario.reader import scenario_from_dict, scenario_tables
from eospp.world.loop import run
from eospp.world.registry import lookup, make_planner

KEY_TABLE = Path(__file__).resolve().parents[2] / "src" / "eospp" / "planners" / "key_table.py"


def test_every_declared_field_is_one_key_and_every_key_a_declared_field() -> None:
    keys = planner_keys()
    owners = (ESConfig, PlannerSettings, StepBudget, *STAGES)
    fields = [(d.owner, d.field) for cls in owners for d in declared(cls)]
    assert len(fields) == len(keys) == len(set(keys))
    assert sorted((d.owner, d.field) for d in keys.values()) == sorted(fields)
    assert keys["lambda"].field == "lam" and keys["stall_steps"].owner == "Escapes"
    for d in keys.values():  # each default is a value its own range accepts
        assert d.doc and (d.default is None or d.convert(d.default) == d.default)


def test_the_command_lines_table_is_the_declarations() -> None:
    """planners/key_table.py (numpy-free, for NAME:KEY=VALUE) is generated from the
    declarations; rewrite it with `PYTHONPATH=src python tests/planners/test_keys.py
    --write` after changing one."""
    assert tuple(planner_keys().values()) == KEYS
    assert KEY_TABLE.read_text(encoding="utf-8") == key_table_source()


def _planner_of(scenario, name: str = "eospp"):
    return make_planner(name, scenario, np.random.default_rng(0), Budget(generations=1))


def test_a_stage_parameter_in_the_planner_table_reaches_the_stage() -> None:
    scenario = parse_scenario("[planner]\nstall_steps = 3\nyield_angle = 0.5\nmu = 10\n"
                              "lambda = 20")
    assert scenario.planner.stage_params == (("stall_steps", 3), ("yield_angle", 0.5))
    stages = _planner_of(scenario).stages
    assert stages.escapes == Escapes(stall_steps=3)
    assert stages.guidance == Guidance(yield_angle=0.5)
    assert scenario.planner.es == ESConfig(mu=10, lam=20)


def test_the_guided_planner_built_directly_takes_the_stage_parameters() -> None:
    settings = apply(PlannerSettings(), {"stall_steps": 3, "es_up_to": 4})
    planner = GuidedPlanner(settings, Budget(generations=1), np.random.default_rng(0))
    assert planner.stages.escapes == Escapes(stall_steps=3)
    assert planner.stages.search == Search(es_up_to=4)


def test_a_stage_parameter_as_a_variant_reaches_the_stage() -> None:
    entry = lookup("eospp:stall_steps=3:escape_reach=2.5")
    assert entry.description == "eospp with stall_steps=3, escape_reach=2.5"
    stages = _planner_of(builtin_scenario("swap"), entry.name).stages
    assert stages.escapes == Escapes(stall_steps=3, escape_reach=2.5)


def test_a_stage_parameter_at_its_default_is_the_default_planner() -> None:
    """Written out or not, a default leaves the settings (and so the flight) as they are."""
    assert parse_scenario("[planner]\nstall_steps = 8\nes_up_to = 32").planner == \
        PlannerSettings()
    assert _planner_of(builtin_scenario("swap")).stages.escapes == Escapes()


def test_a_changed_stage_parameter_changes_the_flight() -> None:
    """es_up_to = 0 sends the 9-UAV swap to the coevolution instead of the joint ES."""
    base = builtin_scenario("swap")
    a = run(base, "eospp", seed=1, budget=Budget(generations=2))
    b = run(base, "eospp:es_up_to=0", seed=1, budget=Budget(generations=2))
    assert not np.array_equal(a.positions, b.positions)


@pytest.mark.parametrize("text, key", [
    ("stall_steps = 0", "stall_steps"),
    ("stall_steps = 2.5", "stall_steps"),
    ("yield_angle = 4.0", "yield_angle"),
    ("settled_slack = -0.1", "settled_slack"),
    ("es_up_to = true", "es_up_to"),
    ("horizon = 51", "horizon"),
    ("mu = 0", "mu"),
    ("sigma0 = 0", "sigma0"),
    ("fallback = 1", "fallback"),
    ("preset = \"slow\"", "preset"),
])
def test_a_bad_value_in_the_file_is_one_line_naming_the_key_and_its_range(text, key) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(f"[planner]\n{text}")
    message = str(info.value)
    d = planner_keys()[key]
    assert "\n" not in message and message.startswith(f"planner.{key}: must be ")
    assert (d.range_text() if not d.choices else ", ".join(d.choices)) in message


@pytest.mark.parametrize("name, key", [
    ("eospp:stall_steps=0", "stall_steps"),
    ("eospp:yield_angle=4", "yield_angle"),
    ("eospp:defer_limit=x", "defer_limit"),
    ("eospp:horizon=51", "horizon"),
])
def test_a_bad_stage_variant_is_one_line_naming_the_key_and_its_range(name, key) -> None:
    with pytest.raises(ValueError) as info:
        lookup(name)
    message = str(info.value)
    assert "\n" not in message and f"{key} must be " in message
    assert planner_keys()[key].range_text() in message


def test_a_number_key_is_named_a_number_and_an_integer_key_an_integer() -> None:
    with pytest.raises(ValueError, match=r"sigma0 must be a number in \(0, ∞\), got '0'"):
        lookup("eospp:sigma0=0")
    with pytest.raises(ValueError, match=r"defer_limit must be an integer in \[1, ∞\)"):
        lookup("eospp:defer_limit=0")
    with pytest.raises(ScenarioError, match=r"planner\.zeta0: must be a number in \(0, ∞\)"):
        parse_scenario("[planner]\nzeta0 = -1")


def test_the_horizon_bound_is_the_declared_one_in_every_path() -> None:
    """One declaration (1 to MAX_HORIZON): the settings, the file and the variant agree."""
    horizon = planner_keys()["horizon"]
    top = int(horizon.high)
    assert PlannerSettings(horizon=top).horizon == top
    with pytest.raises(ValueError, match=r"PlannerSettings\.horizon: must be in \[1, 50\]"):
        PlannerSettings(horizon=top + 1)
    assert parse_scenario(f"[planner]\nhorizon = {top}").planner.horizon == top
    with pytest.raises(ScenarioError, match=r"integer in \[1, 50\]"):
        parse_scenario(f"[planner]\nhorizon = {top + 1}")
    assert lookup(f"eospp:horizon={top}").variant.values() == {"horizon": top}


def test_a_file_with_stage_parameters_reads_back_as_written() -> None:
    scenario = builtin_scenario("swap").with_planner(
        stage_params=(("defer_limit", 5), ("right_of_way", 2.0)),
        budget=Budget(seconds=0.05, generations=7))
    tables = scenario_tables(scenario)
    assert tables["planner"]["defer_limit"] == 5 and "stall_steps" not in tables["planner"]
    assert tables["planner"]["budget_ms"] == 50.0
    assert scenario_from_dict(tables) == scenario


def test_a_bad_stage_parameter_set_in_code_is_refused_naming_it() -> None:
    settings = dataclasses.replace(PlannerSettings(), stage_params=(("stall_steps", 0),))
    with pytest.raises(ValueError, match=r"stall_steps: must be an integer in \[1, ∞\)"):
        _planner_of(builtin_scenario("swap").with_planner(stage_params=settings.stage_params))
    with pytest.raises(ScenarioError, match=r"planner\.horizo: unknown key"):
        builtin_scenario("swap").with_planner(stage_params=(("horizo", 3),)).validate()


def test_planners_show_lists_every_key_from_its_declaration(capsys) -> None:
    assert cli.main(["planners", "show", "eospp"]) == 0
    lines = capsys.readouterr().out.splitlines()
    for d in planner_keys().values():
        line = next(x for x in lines if x.split()[:1] == [d.key])
        assert d.range_text() in line and d.doc in line


@pytest.mark.parametrize("argv, words", [
    (["run", "--planner", "eospp:stall_steps=0", "--scenario", "swap"],
     ["--planner", "stall_steps", "integer in [1, ∞)"]),
    (["run", "FILE", "--generations", "1"],
     ["planner.yield_cone", "number in [-1, 1]", "got 2"]),
])
def test_a_bad_stage_key_on_the_command_line_is_one_line_and_exit_2(tmp_path, capsys, argv,
                                                                    words) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('[planner]\nyield_cone = 2\n')
    argv = [str(path) if a == "FILE" else a for a in argv]
    assert cli.main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("eospp: error: ")
    for word in words:
        assert word in err
    assert not (tmp_path / "out").exists()


def main(argv: list[str]) -> int:
    """Check planners/key_table.py against the declarations, or rewrite it (--write)."""
    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument("--write", action="store_true", help="rewrite key_table.py")
    args = p.parse_args(argv)
    same = KEY_TABLE.read_text(encoding="utf-8") == key_table_source()
    if args.write and not same:
        KEY_TABLE.write_text(key_table_source(), encoding="utf-8")
    print("key_table.py", "matches" if same else "rewritten" if args.write else "differs")
    return 0 if same or args.write else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
