"""eospp's planners as policies inside the environments: the scores a learning agent is
compared against, earned in the environment's own reward.

`planner_policy("eospp")(env)` asks the planner for the current step, from the world's own
observation O(t) (the planner's view: faults applied, wind unobserved), and returns the plan
as the environment's action. A fresh planner is made whenever the environment has begun a
new episode, with that episode seed's planner stream, so an episode of `reset(seed=S)` with
the "eospp" policy flies exactly `eospp run --seed S` with the same budget.

What differs from `eospp run` (documented, not hidden):
- the velocity peers ("orca", "cbf", "capt") command continuous speeds; an action is a speed
  level, so the policy acts with the plan's levels (the nearest level to each speed, as
  their Plans give them) and headings: a level-quantised version of the peer;
- target assignment is the environment's (the scenario's rule: the model's Hungarian, or
  "fixed"); CAPT's own squared-distance assignment is not used, as the reward measures
  progress to the environment's targets.
"""

from __future__ import annotations

from typing import Any

from eospp.optimizers.budget import Budget
from eospp.planners.base import Planner
from eospp.world.registry import lookup, make_planner


class PlannerPolicy:
    """A planner of the registry (`eospp.world.registry`) acting in an eospp environment
    (`SwarmEnv` or the parallel one, wrapped or not)."""

    def __init__(self, name: str, budget: Budget | None = None) -> None:
        try:
            lookup(name)
        except ValueError as exc:
            raise ValueError(f"planner: {exc}") from None
        self.name = name
        self.budget = budget
        self._planner: Planner | None = None
        self._episode: tuple[int, int] | None = None

    def __call__(self, env: Any) -> Any:
        """The action of the current step for `env` (its action type: a dict for
        `SwarmEnv`, a dict of per-agent actions for the parallel environment)."""
        env = getattr(env, "unwrapped", env)
        core = env.core
        episode = (id(core), core.episode)
        if self._planner is None or self._episode != episode:
            self._planner = make_planner(self.name, core.scenario, core.planner_rng(),
                                         self.budget)
            self._episode = episode
        plan = self._planner.plan(core.live_world().observe())
        return env.action_from_plan(plan)


def planner_policy(name: str, budget: Budget | None = None) -> PlannerPolicy:
    """The planner `name` ("eospp", "baseline", "orca", "orca-levels", "cbf", "capt") as a
    policy: `action = policy(env)` at every step. budget: per planning step (default: the
    scenario's `[planner]` budget, else one τ of wall clock; a counted budget such as
    `Budget(generations=20)` makes episodes reproducible)."""
    return PlannerPolicy(name, budget)
