"""The seed stage: the whole-swarm candidates no search should have to find.

Hover, every UAV straight along its guidance heading at each speed level, every UAV at the
level that lands closest to its target (a UAV that has arrived stays); in a drift the
headings crab against it and a UAV with time to spare paces itself (`paced_levels`); under
acceleration limits two plant-aware candidates (`plant_candidates`); and the previous
step's controls. The search starts from them (`seeded`), the cheap layer flies the row of
each UAV's own level.
"""

from __future__ import annotations

import numpy as np

from eospp import portable
from eospp.geometry.heading import wrap_heading
from eospp.optimizers.es import MixedIntegerES, Population
from eospp.problem.horizon import Guide, arrival_speed
from eospp.problem.step import StepProblem

PACE_MARGIN = 2.0  # steps: in a drift a UAV paces itself to arrive this long before the last


def seeded(es: MixedIntegerES, problem: StepProblem, guide: Guide, heading: np.ndarray,
           rng: np.random.Generator, drift: np.ndarray | None = None,
           pace: np.ndarray | None = None,
           warm: tuple[np.ndarray, np.ndarray] | None = None,
           cheap: tuple[np.ndarray, np.ndarray] | None = None) -> Population:
    """The ES's initial population: the obvious candidates first (the plant's two under
    acceleration limits before them, the previous step's levels and headings `warm` (N,)
    each after them, then the cheap layer's feasible plan `cheap` (N,) each, so that the
    search refines it rather than loses it), then uniform ones drawn from rng."""
    population = es.initial_population(problem.size, rng)
    seeds_l, seeds_h = obvious_candidates(problem, guide, heading, drift, pace)
    if problem.dynamics is not None:
        plant_l, plant_h = plant_candidates(problem, guide, heading)
        seeds_l, seeds_h = np.vstack([plant_l, seeds_l]), np.vstack([plant_h, seeds_h])
    if warm is not None and len(warm[0]) == problem.size:
        seeds_l = np.vstack([seeds_l, warm[0][None, :]])
        seeds_h = np.vstack([seeds_h, warm[1][None, :]])
    if cheap is not None and len(cheap[0]) == problem.size:
        seeds_l = np.vstack([seeds_l, cheap[0][None, :]])
        seeds_h = np.vstack([seeds_h, cheap[1][None, :]])
    k = min(len(seeds_l), len(population))
    population.levels[:k] = seeds_l[:k]
    population.headings[:k] = seeds_h[:k]
    return population


def obvious_candidates(problem: StepProblem, guide: Guide, heading: np.ndarray,
                       drift: np.ndarray | None = None, pace: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Whole-swarm candidates no search should have to find: (K, N) levels and headings.

    Hover; every UAV along its guidance heading at each speed level; every UAV at its own
    best level along it (the level whose step lands closest to the target when the target
    is in sight and within a step, else the top level): a UAV that has arrived stays.
    heading: (N,) rad, the guidance heading of each UAV. drift: (2,) float, m/s, the
    disturbance observer's estimate (None: calm): each heading is then the one whose
    ground track, drift added, runs along the guidance heading fastest (`crab_headings`),
    and a UAV near its target aims at the target less the drift, so it keeps station
    instead of being blown off it between two steps. pace: (N,) int, the highest level
    each UAV needs (`paced_levels`), None: the top level.
    """
    n = problem.size
    table = level_table(problem) * problem.tau  # (N, L) m, each UAV's step per level
    top = table.shape[1] - 1
    shift = np.zeros(2) if drift is None else problem.tau * np.asarray(drift, dtype=float)
    aim = guide.anchors - problem.positions - shift  # (N, 2) m, the commanded step to land
    gap = np.hypot(*aim.T)
    landing = np.argmin(np.abs(gap[:, None] - table), axis=1)
    near = guide.final & (gap < table[:, top])
    own = np.where(near, landing, top).astype(np.int64)
    if pace is not None:
        own = np.minimum(own, pace)
    rows = np.arange(n)
    levels = np.array([np.zeros(n, dtype=np.int64), own]
                      + [np.minimum(np.full(n, level, dtype=np.int64), own)
                         for level in range(1, top + 1)])
    if drift is None:
        return levels, np.repeat(heading[None, :], len(levels), axis=0)
    landing_heading = portable.arctan2(aim[:, 1], aim[:, 0])
    headings = np.array([np.where(near & (row == own), landing_heading,
                                  crab_headings(heading, table[rows, row], shift))
                         for row in levels])
    return levels, wrap_heading(headings)


def paced_levels(problem: StepProblem, guide: Guide, cost: np.ndarray, heading: np.ndarray,
                 shift: np.ndarray) -> np.ndarray:
    """(N,) int: in a drift, the lowest level with which each UAV still arrives PACE_MARGIN
    steps before the swarm's last (the top level for the last ones and for a UAV within a
    step of its target).

    Why: in a drift a UAV that has arrived keeps station with a new heading every step
    (the drift takes it off, it flies back), while one on its way flies a straight crab;
    arriving with the swarm instead of early is as fast and far smoother. Each UAV's time
    to go is its cost-to-go over its fastest ground progress along its guidance heading
    (s_top crabbing against the drift). cost: (N,) m; heading: (N,) rad; shift: (2,) m,
    the drift's displacement over a step.
    """
    lengths = level_table(problem) * problem.tau  # (N, L) m, each UAV's own steps
    top = lengths.shape[1] - 1
    g = np.column_stack([portable.cos(heading), portable.sin(heading)])
    along = g @ shift
    cross2 = float(shift @ shift) - along * along
    progress = along[:, None] + np.sqrt(np.maximum(lengths ** 2 - cross2[:, None],
                                                   0.0))  # (N, L) m a step along the track
    progress[:, 0] = along  # hover: the drift alone
    fastest = np.maximum(progress[:, top], 1e-9)
    steps = cost / fastest  # (N,) time to go
    allowed = steps.max() - PACE_MARGIN
    if allowed <= 0.0:
        return np.full(problem.size, top, dtype=np.int64)
    need = cost / allowed  # m a step to arrive by then
    enough = progress >= need[:, None]
    enough[:, 0] = False  # hover never paces: it is blown off the track
    enough[:, top] = True
    pace = np.argmax(enough, axis=1).astype(np.int64)
    near = np.hypot(*(guide.anchors - problem.positions).T) <= lengths[:, top]
    return np.where(near | ~guide.final, top, pace)


def crab_headings(track: np.ndarray, step: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """(N,) rad: the heading whose step, with the drift added, runs along `track` fastest.

    track: (N,) rad, the wanted ground direction ĝ; step: (N,) m, the step's length s;
    shift: (2,) m, the drift's displacement w over the step. s h = λ ĝ − w with |h| = 1 gives
    λ = w·ĝ + sqrt(s² − |w|² + (w·ĝ)²); when the cross-drift exceeds s no heading holds the
    track and the one straight against the cross-drift is taken. A zero step keeps `track`.
    """
    g = np.column_stack([portable.cos(track), portable.sin(track)])
    along = g @ shift
    cross2 = float(shift @ shift) - along * along
    room = step * step - cross2
    lam = along + np.sqrt(np.maximum(room, 0.0))
    command = lam[:, None] * g - shift[None, :]
    out = portable.arctan2(command[:, 1], command[:, 0])
    return np.where(step > 0.0, out, track)


def level_table(problem: StepProblem) -> np.ndarray:
    """(N, L) float, m/s: each UAV's speed at each level (a mixed swarm's own rows)."""
    every = np.broadcast_to(np.arange(len(problem.speed_levels))[:, None],
                            (len(problem.speed_levels), problem.size))
    return problem.speeds(every).T


def plant_candidates(problem: StepProblem, guide: Guide, heading: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Whole-swarm candidates under acceleration limits: (2, N) levels and headings.

    Every UAV along its guidance heading at the level nearest the speed from which it can
    still stop on its target (`arrival_speed`; the top level when its anchor is not its
    target): the plant-aware rollout's own first step. And every UAV holding its current
    velocity (the level nearest its speed, its heading; hover when at rest).
    heading: (N,) rad, the guidance heading of each UAV.
    """
    dyn = problem.dynamics
    assert dyn is not None
    speeds = level_table(problem)  # (N, L) m/s, each UAV's own levels
    gap = np.hypot(*(guide.anchors - problem.positions).T)
    want = np.where(guide.final, arrival_speed(gap, dyn, problem.tau), speeds[:, -1])
    arrive = np.argmin(np.abs(want[:, None] - speeds), axis=1)
    velocity = np.zeros((problem.size, 2)) if problem.velocities is None else problem.velocities
    current = np.hypot(*velocity.T)
    keep = np.argmin(np.abs(current[:, None] - speeds), axis=1)
    own = np.where(current > 0.0, portable.arctan2(velocity[:, 1], velocity[:, 0]), heading)
    return (np.array([arrive, keep], dtype=np.int64),
            np.array([heading, wrap_heading(own)]))

