"""Scenario families: deterministic per seed, every instance a valid scenario file that
reads back as the same scenario, and `eospp scenarios generate` writing them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from eospp.scenario import load_scenario
from eospp.scenario.families import CROWD_JITTER, FAMILIES, generate, to_toml
from eospp.scenario.reader import parse_scenario


@pytest.mark.parametrize("family", sorted(FAMILIES))
@pytest.mark.parametrize("variant", [{}, {"dynamics": True, "wind": True}],
                         ids=["plain", "dynamics-wind"])
def test_every_instance_validates_and_reads_back_the_same(family: str, variant: dict) -> None:
    instances = list(generate(family, 6, seed=3, **variant))
    assert len({s.name for _, s in instances}) == 6
    for data, scenario in instances:
        assert parse_scenario(to_toml(data)) == scenario
        if variant:
            assert scenario.limits.dynamics is not None and scenario.wind is not None


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_a_family_is_deterministic_per_seed(family: str) -> None:
    first = [to_toml(d) for d, _ in generate(family, 3, seed=11)]
    assert first == [to_toml(d) for d, _ in generate(family, 3, seed=11)]
    assert first != [to_toml(d) for d, _ in generate(family, 3, seed=12)]
    # instance k does not depend on how many are asked for
    assert first[:2] == [to_toml(d) for d, _ in generate(family, 2, seed=11)]


def test_the_3d_families_are_3d_and_the_counterflow_is_fixed() -> None:
    first = {name: next(generate(name, 1))[1] for name in FAMILIES}
    assert first["wall-over"].dimensions == 3 and first["antipodal-sphere"].dimensions == 3
    assert first["counterflow"].assignment == "fixed" and first["mixed-gap"].classes


def test_the_crowd_crosses_the_swarms_way_as_it_passes() -> None:
    # Each disc is at the swarm's column (x = 30) within CROWD_JITTER s of the time the
    # swarm, straight at top speed from y = 8, reaches the disc's line. (Started 20 m off
    # the sides, untimed, the discs never came within 9 m of the swarm.)
    for _, scenario in generate("crowd", 10, 0):
        for disc in scenario.obstacles:
            c, v = disc.center, disc.velocity
            assert v[1] == 0.0 and abs(v[0]) >= 0.5
            passes = (c[1] - 8.0) / 2.0  # s, the swarm at the disc's line
            at_column = (30.0 - c[0]) / v[0]  # s, the disc at the swarm's column
            assert abs(at_column - passes) <= CROWD_JITTER + 1e-2  # the centre is rounded


def test_bad_arguments_are_value_errors() -> None:
    with pytest.raises(ValueError, match="unknown family"):
        generate("nope", 1)
    for count in (0, 10**9):
        with pytest.raises(ValueError, match="count"):
            generate("maze", count)


def _eospp(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", "import sys; from eospp.cli import main; "
                           "sys.exit(main(sys.argv[1:]))", *args], capture_output=True,
                          text=True, timeout=300)


def test_generate_writes_files_that_load_and_lists_the_families(tmp_path: Path) -> None:
    listed = _eospp("scenarios", "generate", "--list")
    assert listed.returncode == 0
    assert [line.split()[0] for line in listed.stdout.splitlines()] == list(FAMILIES)
    done = _eospp("scenarios", "generate", "zigzag", "--count", "3", "--seed", "4",
                  "--out", str(tmp_path), "--wind")
    assert done.returncode == 0, done.stderr
    files = sorted(tmp_path.glob("*.toml"))
    assert [f.name for f in files] == [f"zigzag-{k}-wind.toml" for k in range(3)]
    assert [load_scenario(f) for f in files] == [s for _, s in generate("zigzag", 3, 4,
                                                                          wind=True)]
    for bad in (["generate", "nope", "--out", str(tmp_path)], ["generate", "maze"],
                ["generate", "maze", "--count", "0", "--out", str(tmp_path)],
                ["generate", "maze", "--count", "1000000000", "--out", str(tmp_path)]):
        wrong = _eospp("scenarios", *bad)
        assert wrong.returncode == 2 and "Traceback" not in wrong.stderr
        assert len(wrong.stderr.strip().splitlines()) == 1
