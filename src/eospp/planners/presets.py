"""The `eospp` planner for a `[planner] preset`: a preset is the stages the one planner
class (`EOSPPPlanner`) runs each step, and this is the one place a preset picks them.

    paper   PaperStages: the world's assignment, the mixed-integer ES on the step problem
    fast    FastStages: as paper, the coevolution warm-started from the last step
    guided  GuidedStages: assign (swaps) → fill → guide → escape → escalate → seed →
            search (cheap layer, then the joint ES on the horizon or the coevolution; a
            stalled swarm's escalation plans instead from its first level), with one set-up
            schedule; each stage's parameters at their declared defaults unless the
            `[planner]` table sets them (`eospp.planners.keys`)

The fallback (the safety stage) and the command contract are the planner's, the same for
every preset.
"""

from __future__ import annotations

import numpy as np

from eospp.optimizers.budget import Budget
from eospp.planners.eospp import EOSPPPlanner, warm_up
from eospp.planners.fast import FastPlanner
from eospp.planners.guided import GuidedPlanner, GuidedStages
from eospp.planners.keys import stage
from eospp.planners.settings import PlannerSettings, Preset
from eospp.planners.stages.assign import Assign
from eospp.planners.stages.escalate import Escalation
from eospp.planners.stages.escape import Escapes
from eospp.planners.stages.guide import Guidance
from eospp.planners.stages.search import Search
from eospp.planners.stages.straight import Straight


def eospp_planner(settings: PlannerSettings, budget: Budget, rng: np.random.Generator
                  ) -> EOSPPPlanner:
    """A fresh EOSPP planner running the stages of `settings.preset`."""
    warm_up()  # once per process, before the guided stages time their set-up pieces
    if settings.preset == Preset.FAST:
        return FastPlanner(settings, budget, rng)
    if settings.preset == Preset.GUIDED:
        return GuidedPlanner(settings, budget, rng, GuidedStages(
            settings, budget, rng, assigner=stage(Assign, settings),
            guidance=stage(Guidance, settings), escapes=stage(Escapes, settings),
            search=stage(Search, settings), escalation=stage(Escalation, settings),
            straight=stage(Straight, settings)))
    return EOSPPPlanner(settings, budget, rng)
