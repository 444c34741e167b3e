"""The roundabout turn a decentralised UAV keeps while its encounter lasts."""

from __future__ import annotations

import numpy as np

from eospp.planners.stages.roundabout import KeptTurn


def test_a_turn_is_kept_for_its_steps_after_the_rule_last_fired() -> None:
    """The rule fires at steps 0 and 2 only (the head-on test flipping): the turn is flown
    at every step up to 3 steps after step 2, then dropped; a larger turn of the rule wins,
    and is the one kept."""
    kept = KeptTurn(3)
    rule = [0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.8, 0.0]
    flown = [float(kept.apply(np.array([r]))[0]) for r in rule]
    assert flown == [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.0, 0.8, 0.8]


def test_no_turn_is_kept_that_the_rule_never_took() -> None:
    kept = KeptTurn(5)
    assert not kept.apply(np.zeros(3)).any()
    out = kept.apply(np.array([0.0, 0.3, 0.0]))
    assert np.array_equal(out, [0.0, 0.3, 0.0])
    assert np.array_equal(kept.apply(np.zeros(3)), [0.0, 0.3, 0.0])  # per UAV
