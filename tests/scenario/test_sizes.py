"""A scenario at another swarm size (`eospp compare --sizes`)."""

from __future__ import annotations

import numpy as np
import pytest

from eospp import builtin_scenario
from eospp.scenario import ScenarioError
from eospp.scenario.sizes import grid_shape, with_size


@pytest.mark.parametrize("n, shape", [(100, (10, 10)), (400, (20, 20)), (1000, (25, 40)),
                                      (7, (1, 7)), (12, (3, 4))])
def test_a_grid_takes_the_most_nearly_square_shape(n, shape) -> None:
    assert grid_shape(n) == shape


def test_scale_100_at_400_and_1000_is_the_scale_built_ins_grids() -> None:
    base = builtin_scenario("scale-100")
    for n in (400, 1000):
        sized, built = with_size(base, n), builtin_scenario(f"scale-{n}")
        assert sized.name == f"scale-100@{n}" and sized.size == n
        # the built-in's formations, up to where the workspace puts their centre
        for a, b in ((sized.start_positions(), built.start_positions()),
                     (sized.target_positions(), built.target_positions())):
            assert np.allclose(a - a.mean(axis=0), b - b.mean(axis=0))
        lo, hi = np.array(sized.bounds).T
        assert np.all(sized.target_positions() > lo) and np.all(sized.target_positions() < hi)


def test_a_ring_keeps_its_arc_and_a_layered_grid_its_layers() -> None:
    calm = builtin_scenario("calm")  # a 3 x 3 grid to a ring of radius 25 m
    big = with_size(calm, 36)
    assert big.size == 36 and big.target.radius == pytest.approx(25.0 * 4)
    cube = with_size(builtin_scenario("3d-calm"), 18)  # 3 layers
    assert cube.size == 18 and (cube.start.rows, cube.start.cols, cube.start.layers) == (2, 3, 3)


@pytest.mark.parametrize("scenario, n, words", [
    ("3d-calm", 10, "do not fill the start grid's 3 layers"),
    ("mixed", 20, "mixed swarm"),
    ("calm", 0, "[1, 10000]"),
])
def test_a_size_without_a_rule_is_one_scenario_error(scenario, n, words) -> None:
    with pytest.raises(ScenarioError) as info:
        with_size(builtin_scenario(scenario), n)
    assert str(info.value).startswith("--sizes: ") and words in str(info.value)
