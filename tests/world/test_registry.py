"""The planner registry: built-ins declare what their classes fly, asking builds nothing,
and a planner of one's own flies by registration, by module:Class, and as an installed
plug-in through `eospp compare` (the example package under examples/plugin)."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import eospp
from eospp.optimizers.budget import Budget
from eospp.planners.base import NotApplicable, supports_mixed_swarms
from eospp.scenario import builtin_scenario
from eospp.world import registry

ROOT = Path(__file__).resolve().parents[2]
PLUGIN = ROOT / "examples" / "plugin"


def _built(name: str):
    entry = registry.lookup(name)
    if entry.missing():
        pytest.skip(f"{name} needs {entry.missing()} ({entry.extra}), not installed")
    return registry.make_planner(name, builtin_scenario("calm"), np.random.default_rng(0),
                                 Budget(generations=1))


@pytest.mark.parametrize("name", registry.PLANNER_NAMES)
def test_a_builtin_declares_what_its_planner_flies(name: str) -> None:
    planner = _built(name)
    entry = registry.lookup(name)
    assert entry.dimensions == registry.planner_dimensions(planner)
    assert entry.mixed_swarms == supports_mixed_swarms(planner)


def test_asking_whether_a_planner_flies_a_scenario_builds_nothing(monkeypatch) -> None:
    def refuse(*args):
        raise AssertionError("built")

    entry = registry.lookup("orca")
    monkeypatch.setitem(registry._REGISTRY, "orca", registry.replace(entry, factory=refuse,
                                                                       needs=()))
    assert not registry.applicable("orca", builtin_scenario("3d-calm"))
    assert registry.applicable("orca", builtin_scenario("calm"))
    with pytest.raises(NotApplicable, match="2D only"):
        registry.make_planner("orca", builtin_scenario("3d-calm"), np.random.default_rng(0))


class Hover:
    """Every UAV hovers (a planner for the tests)."""

    dimensions = (2, 3)

    def __init__(self, scenario, rng, budget) -> None:
        self.name = "hover"

    def plan(self, observation):
        from eospp.planners.velocity import velocity_plan

        return velocity_plan(np.zeros_like(observation.positions), observation)


def test_a_registered_planner_flies_and_a_taken_name_is_refused(monkeypatch) -> None:
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    registry.register_planner("hover", Hover, description="hovers", dimensions=(2, 3))
    calm = builtin_scenario("calm")
    calm = dataclasses.replace(calm, run=dataclasses.replace(calm.run, max_steps=3))
    result = eospp.run(calm, "hover", seed=0)
    assert result.steps == 3 and np.array_equal(result.positions[0], result.positions[-1])
    assert "hover" in registry.planner_names()
    for bad in ("hover", "eospp", "a:b", " x", ""):
        with pytest.raises(ValueError, match="planner name"):
            registry.register_planner(bad, Hover)
    with pytest.raises(ValueError, match="dimensions"):
        registry.register_planner("flat", Hover, dimensions=(4,))


def _eospp(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", "import sys; from eospp.cli import main; "
                           "sys.exit(main(sys.argv[1:]))", *args], capture_output=True,
                          text=True, timeout=600, env={**os.environ, **(env or {})})


def test_module_colon_class_flies_from_the_command_line(tmp_path: Path) -> None:
    done = _eospp("run", "--scenario", "calm", "--planner", "test_registry:Hover",
                  "--generations", "1", "--json",
                  env={"PYTHONPATH": str(Path(__file__).parent)})
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["planner"] == "hover"  # the planner's own name
    here = {"PYTHONPATH": str(Path(__file__).parent)}
    bad = _eospp("run", "--scenario", "calm", "--planner", "test_registry:Nothing", env=here)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "--planner: planner 'test_registry:Nothing': module" in bad.stderr
    missing = _eospp("run", "--scenario", "calm", "--planner", "no_such_module:X")
    assert missing.returncode == 2 and "cannot import module 'no_such_module'" in missing.stderr


@pytest.fixture(scope="module")
def installed_plugin(tmp_path_factory) -> Path:
    """The example plug-in package built and installed into a folder of its own (offline:
    the build backend, setuptools, comes with the test extra)."""
    target = tmp_path_factory.mktemp("plugin")
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                           "--no-build-isolation", "--no-index", "--target", str(target),
                           str(PLUGIN)], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path_factory.mktemp("build"))
    assert done.returncode == 0, done.stderr
    return target


def test_the_example_plugin_is_listed_and_flies_through_compare(installed_plugin: Path,
                                                                 tmp_path: Path) -> None:
    env = {"PYTHONPATH": str(installed_plugin)}
    listed = _eospp("planners", env=env)
    assert listed.returncode == 0, listed.stderr
    line = next(x for x in listed.stdout.splitlines() if x.startswith("straight "))
    assert "2D/3D" in line and "straight at its target" in line
    shown = _eospp("planners", "show", "straight", env=env)
    assert "plug-in eospp-example-planner" in shown.stdout
    out = tmp_path / "cmp"
    done = _eospp("compare", "--planners", "eospp,straight", "--scenarios", "calm,3d-calm",
                  "--runs", "1", "--generations", "2", "--workers", "1", "--out", str(out),
                  env=env)
    assert done.returncode == 0, done.stderr
    rows = (out / "runs.csv").read_text().splitlines()
    planners = {row.split(",")[1] for row in rows[1:]}
    assert planners == {"eospp", "straight"} and len(rows) == 1 + 4


class FlatLand:
    """Declares a dimension it cannot have."""

    dimensions = 2  # not a tuple

    def __init__(self, scenario, rng, budget) -> None:
        pass


def test_a_module_class_that_cannot_be_a_planner_is_one_value_error(tmp_path: Path,
                                                                    monkeypatch) -> None:
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    (tmp_path / "broken_on_import.py").write_text("raise RuntimeError('boom')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for name, message in (("..x:y", "absolute module:Class"), (":x", "absolute module:Class"),
                          ("broken_on_import:P", "RuntimeError: boom"),
                          ("test_registry:FlatLand", "dimensions must be 2 and/or 3")):
        with pytest.raises(ValueError, match=message):
            registry.lookup(name)
