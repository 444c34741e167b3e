"""A roundabout turn kept while its encounter lasts: the on-board form of the guide stage's
roundabout rule.

A decentralised UAV counts its neighbours where their words put them
(`eospp.comms.decentralised`), a guess 0.2-0.6 s old carried straight on; the rule's
head-on test (each within `yield_cone` of the other's way) then holds one step and fails
the next as the guess moves, and the UAV turns right, back, and right again. `KeptTurn`
keeps, for `steps` steps after the rule last fired for a UAV, at least the turn it took
then; while the rule fires the larger of the two is flown. The centralised planner, which
sees the pairs exactly, keeps no turn.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class KeptTurn:
    """The turns kept, per UAV of the planner: `turn` (N,) rad, for `left` (N,) steps
    more."""

    steps: int  # steps a turn is kept after the rule last fired
    turn: np.ndarray = field(default_factory=lambda: np.zeros(0))
    left: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def apply(self, turn: np.ndarray) -> np.ndarray:
        """(N,) rad: this step's turns given the rule's (`turn`, (N,) rad, 0: it does not
        fire), the kept ones taken into account; the memory moves on a step."""
        if len(self.turn) != len(turn):
            self.turn, self.left = np.zeros(len(turn)), np.zeros(len(turn), dtype=np.int64)
        fired = turn > 0.0
        out = np.maximum(turn, np.where(self.left > 0, self.turn, 0.0))
        self.turn = np.where(fired, out, self.turn)
        self.left = np.where(fired, self.steps, np.maximum(self.left - 1, 0))
        return out
