"""How the hard constraints are measured over a step (a choice of the `[planner]` table)."""

from __future__ import annotations

from enum import StrEnum


class CollisionCheck(StrEnum):
    """How the hard constraints are measured over a step."""

    SWEPT = "swept"  # minimum distance over the whole straight-line motion
    ENDPOINT = "endpoint"  # predicted end points only, as in the paper's formulation
