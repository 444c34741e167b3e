"""What the command line checks before it imports the numerical stack: the presets of the
`eospp` planner and the bounds of its horizon (the standard library alone)."""

from __future__ import annotations

from enum import StrEnum


class Preset(StrEnum):
    """The optimiser behind the `eospp` planner."""

    PAPER = "paper"  # the ES of docs/model.md, The ES, exactly as the paper states it
    FAST = "fast"  # eospp.optimizers.coevolution (ours)
    GUIDED = "guided"  # ours, the default: geodesic guidance, a multi-step horizon, the
    # optimiser picked by swarm size (eospp.planners.guided)


DEFAULT_PRESET = Preset.GUIDED
DEFAULT_HORIZON = 5  # steps each candidate is scored over (guided preset only)
MAX_HORIZON = 50  # steps

__all__ = ["DEFAULT_HORIZON", "DEFAULT_PRESET", "MAX_HORIZON", "Preset"]
