"""The animation's obstacles keep their style: a grey disc (alpha 0.6) under the swarm and
its clearance as a dashed, unfilled ring."""

from __future__ import annotations

import matplotlib.colors as mcolors
import pytest

import eospp
from eospp.results.animation import _Scene

ONE_OBSTACLE = """
name = "one-obstacle"
[swarm]
start = { kind = "points", points = [[10.0, 30.0], [10.0, 20.0]] }
target = { kind = "points", points = [[40.0, 30.0], [40.0, 20.0]] }
[run]
max_steps = 3
[[obstacles]]
center = [25.0, 45.0]
radius = 2.0
"""


def test_an_obstacle_is_a_grey_disc_and_its_clearance_a_dashed_ring() -> None:
    result = eospp.run(eospp.parse_scenario(ONE_OBSTACLE), "eospp", seed=1,
                       budget=eospp.Budget(generations=1))
    scene = _Scene(result)
    disc, ring = scene.obstacles[0], scene.rings[0]
    assert disc.get_fill() and disc.get_alpha() == 0.6 and disc.get_zorder() == 1
    assert mcolors.to_hex(disc.get_facecolor()) == mcolors.to_hex("0.5")
    assert disc.get_label() == "obstacle"
    assert not ring.get_fill() and ring.get_linestyle() == "--"
    assert ring.get_linewidth() == pytest.approx(0.6)
    assert mcolors.to_hex(ring.get_edgecolor()) == mcolors.to_hex("0.4")
    assert ring.get_label() == "clearance"
