"""What the registry needs to know of planners without building one: the errors of a planner
that is not installed or does not fly a scenario, and its declared capabilities. Imports
nothing beyond the standard library, so a name is checked at once."""

from __future__ import annotations

PEER_EXTRA = 'pip install "eospp[peers]"'


class PlannerUnavailable(RuntimeError):
    """A planner whose optional dependency is not installed (one line, CLI exit status 2)."""


class NotApplicable(PlannerUnavailable):
    """A planner that cannot fly a scenario as posed (a 2D-only planner on a 3D scenario, a
    mixed swarm for a planner without per-UAV speed levels and radii): one line naming
    both, CLI exit status 2; `eospp compare` reports the cell as "n/a"."""


def supports_mixed_swarms(planner: object) -> bool:
    """Whether a planner (class or instance) plans with each UAV's own speed levels and
    radius: its class attribute `mixed_swarms` (absent: False)."""
    return bool(getattr(planner, "mixed_swarms", False))


__all__ = ["PEER_EXTRA", "NotApplicable", "PlannerUnavailable", "supports_mixed_swarms"]
