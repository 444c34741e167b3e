"""The fallback under acceleration limits among moving discs: when no candidate is
feasible, it keeps the swarm's own invariant (every margin over the step, the braking
manoeuvre clear of the other UAVs) before it weighs the discs' braking shortfall."""

from __future__ import annotations

import dataclasses

import numpy as np

from eospp.planners import fallback
from eospp.problem.dynamics import Dynamics
from eospp.problem.step import StepProblem

# crowd-2-dynamics (`eospp scenarios generate crowd --count 3 --seed 0 --dynamics`) at step
# 73 of the default planner's run at 20 generations, seed 4334430513956379144, on a31bb5a:
# disc 1 closes on UAV 4, which cannot brake clear of it, so no candidate is feasible
POSITIONS = np.array([
    [25.430280190592352, 31.708033525848133], [28.732328679801206, 29.62301497860199],
    [36.5361534322441, 28.177851535944832], [26.86635222098265, 32.476460798821556],
    [28.379539401357352, 31.885042409594952], [36.55572836203308, 30.93108599242549],
    [24.233200265531273, 32.93446416552158], [27.35847676115486, 30.741339373510282],
    [35.32599141425977, 35.533897693220915]])
TARGETS = np.array([[27.5, 49.5], [30.0, 49.5], [32.5, 49.5], [30.0, 54.5], [30.0, 52.0],
                    [32.5, 52.0], [27.5, 54.5], [27.5, 52.0], [32.5, 54.5]])
VELOCITIES = np.array([
    [-0.4559253106767499, 1.5208518002485518], [0.8699336869468637, 1.585494120767028],
    [-0.3719820619505522, 1.9651028842243898], [0.0, 0.0],
    [0.01879894765308393, 0.09229262243514419], [1.3694807708526324, 1.1532095099143227],
    [-1.2794791528995413, -0.7829004389419335], [-0.14002740788963736, 0.640188390336795],
    [0.5035743710633838, 1.8484650963291582]])
CENTERS = np.array([[30.571400000000004, 32.823], [30.9028, 33.658],
                    [38.138600000000004, 18.141], [26.9296, 35.449], [32.2334, 37.173],
                    [30.9436, 35.782], [32.7426, 31.776]])
RADII = np.array([1.246, 1.341, 1.851, 1.968, 1.399, 1.929, 1.822])
DISC_VELOCITIES = np.array([[0.584, 0.0], [-0.987, 0.0], [0.786, 0.0], [-1.444, 0.0],
                            [0.789, 0.0], [-0.524, 0.0], [1.221, 0.0]])
# what that run flew at step 73 (the fallback's repair of the ES's answer)
FLOWN_LEVELS = np.array([2, 3, 3, 1, 2, 3, 3, 1, 3])
FLOWN_HEADINGS = np.array([1.45498794828157, 0.8875729946738122, 1.7578767231437458,
                           0.02729385986604793, 4.714353540088867, 6.058152219832783,
                           2.3440842563073843, 3.0112526415281375, 1.0726598603215107])


def step_73() -> StepProblem:
    return StepProblem.build(POSITIONS, TARGETS, speed_levels=np.array([0.0, 0.75, 1.5, 2.0]),
                             tau=0.2, d_uav=1.5, bounds=np.array([[0.0, 60.0], [0.0, 60.0]]),
                             obstacle_centers=CENTERS, obstacle_radii=RADII,
                             obstacle_velocities=DISC_VELOCITIES, obstacle_clearance=1.0,
                             velocities=VELOCITIES, dynamics=Dynamics(max_acceleration=1.979),
                             way_out_steps=10)


def invariant(problem: StepProblem, levels: np.ndarray, headings: np.ndarray) -> float:
    """m: the violation of every margin over the step and of the braking manoeuvre against
    the other UAVs and static obstacles (no moving disc's braking term, no way out)."""
    own = dataclasses.replace(problem, way_out=None, brake_for_moving=False)
    return float(own.evaluate(levels[None], headings[None]).violation[0])


def test_no_candidate_is_feasible_and_the_flown_step_broke_the_invariant():
    problem = step_73()
    assert problem.way_out is not None
    assert problem.evaluate(FLOWN_LEVELS[None], FLOWN_HEADINGS[None]).violation[0] > 0.1
    # UAVs 4 and 7 braking after it came within d_uav + BRAKING_MARGIN: at step 74 they
    # were 1.5000 m apart and closing, and 1.497 m after it
    assert invariant(problem, FLOWN_LEVELS, FLOWN_HEADINGS) > 1e-6
    hover = np.zeros(9, dtype=np.int64), np.zeros(9)
    assert invariant(problem, *hover) == 0.0  # hovering keeps it (the discs aside)


def test_the_fallback_keeps_the_swarms_invariant_before_the_discs_braking_shortfall():
    problem = step_73()
    chosen = fallback.choose(problem, FLOWN_LEVELS, FLOWN_HEADINGS)
    assert chosen.violation > 0.0  # still infeasible: disc 1 closes on braking UAV 4
    assert invariant(problem, chosen.levels, chosen.headings) == 0.0
    core = fallback._core_check(problem).evaluate(chosen.levels[None], chosen.headings[None])
    assert core.violation[0] == 0.0  # and no collision predicted
