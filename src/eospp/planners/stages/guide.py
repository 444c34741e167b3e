"""The guide stage: each UAV's cost-to-go, guidance heading and anchor for the step.

**Global guidance.** The distance to the target becomes the cost-to-go around the static
obstacles known so far (`eospp.problem.guidance.GuidanceField`, a geodesic distance), so no
arrangement of obstacles is a local minimum. The field is built from the observed obstacles
with zero velocity (clearance discs, inflated by δ/2 so a path keeps off the hard boundary)
and rebuilt only when they change (limited sensing brings new ones) or the targets do;
per-target shortest paths are solved lazily, so only targets that some UAV cannot see pay
for them. Per step the field is queried once per UAV, for its cost-to-go and first-leg
heading, which give the local model `Guide` (anchor `anchor_ahead` along the first leg);
candidates are never queried one by one, which keeps 1,000 UAVs in a forest within budget.

**Head-on encounters: the roundabout rule** (`yield_angles`): a UAV closing head-on on
another yields to its right: its guidance heading and its anchor turn `yield_angle`
clockwise for the step. Both of a pair yield, so they pass left side to left side
(docs/decisions.md: circle-16 147 → 105 steps, circle-64 400 → 247). From farther off, in
sight of their targets, they turn just enough to pass a disc at the crossing sized for
every UAV closing on it, so a dense ring enters a wide roundabout instead of packing at its
centre first.

**The field's cache** (`GuideState`): the field in use and one being solved over steps.
Within a time budget a rebuild that does not fit keeps the last field (a sorted one only if
it holds the step's target points; else straight lines) and is built, and its targets'
shortest paths solved as many as fit a step, over later steps; it replaces the last one
only once every target is solved. **Why a stale field is safe**: the field only ranks
candidates and seeds the search; the hard constraints are the step problem's, built fresh
every step from the observation. A stale or missing field can make a step slower, never
unsafe.

In 3D the field is 2D, on the buildings' footprints (`anchors_3d`); a UAV flies over the
buildings on its straight way instead where that is sooner (`eospp.planners.stages.climb`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from eospp import portable
from eospp.geometry.distance import pair_differences
from eospp.geometry.heading import wrap_signed
from eospp.optimizers.budget import Deadline
from eospp.planners.params import check, param
from eospp.planners.schedule import SetupSchedule
from eospp.planners.stages.climb import lifts, over_anchors, over_or_around
from eospp.planners.stages.roundabout import KeptTurn
from eospp.problem.guidance import GuidanceField
from eospp.problem.horizon import Guide
from eospp.problem.step import StepProblem

VISIBLE = 1e-6  # m: a cost-to-go within this of the straight distance means "in sight"


@dataclass(frozen=True)
class GuideState:
    """The guide stage's cache, carried from step to step: `field`, the guidance field in
    use (2D: the step's targets and static obstacles; 3D: the buildings' footprints),
    `pending`, a planning field whose targets are being solved over steps (None: none),
    and in 3D `over`, (N,) bool, the UAVs flying over buildings (None: none yet), and
    `lift`, (N,) m, each one's height above its column's lowest, taken as it began to
    fly over and kept while it does (`stages.climb.lifts`; None: none yet)."""

    field: GuidanceField | None = None
    pending: GuidanceField | None = None
    over: np.ndarray | None = None
    lift: np.ndarray | None = None


@dataclass(frozen=True)
class Guidance:
    """The guide stage's parameters."""

    anchor_ahead: float = param(4.0, 0.0, None, "m, how far along the first leg of its path "
                                "a blocked UAV's anchor is")
    settled_slack: float = param(0.5, 0.0, 1.0, "x the inflation, off a settled UAV's disc "
                                 "in the field: a lane between two settled UAVs stays open")
    yield_range: float = param(6.0, 0.0, None, "x d_uav: a UAV closing head-on on another "
                               "this near yields to its right")
    yield_cone: float = param(float(portable.cos(np.pi / 3)), -1.0, 1.0, "cos: head-on "
                              "when each is within this of the other's way to its target")
    yield_angle: float = param(float(np.pi / 4), 0.0, float(np.pi), "rad, clockwise off "
                               "the guidance heading while a UAV yields")
    yield_ahead: float = param(20.0, 0.0, None, "x d_uav: a UAV closing head-on on another "
                               "this near (beyond yield_range) turns right just enough to "
                               "pass the crossing's disc (0: only the near rule)")
    yield_spacing: float = param(2.5, 0.0, None, "x d_uav: the arc each UAV closing on a "
                                 "crossing takes on the rim of its disc")
    yield_spread: float = param(0.0, 0.0, float(np.pi), "rad: the far turn only where the "
                                "ways of those closing on a UAV head-on spread this wide "
                                "(a ring, not two facing groups; 0: always)")
    yield_ahead_up_to: int = param(256, 0, None, "UAVs: the far yielding up to here, the "
                                   "near rule alone above (its pairs grow as N squared)")

    def __post_init__(self) -> None:
        check(self)

    def field(self, problem: StepProblem, state: GuideState, deadline: Deadline,
              schedule: SetupSchedule, settled_discs: bool,
              assignment: GuidanceField | None = None
              ) -> tuple[GuidanceField | None, GuideState]:
        """The guidance field for the step's targets and static obstacles (rebuilt only
        when those change), and the cache's next state; None when it cannot be built (a
        target outside the bounds). settled_discs: UAVs that have arrived are discs (the
        field is kept in the UAVs' order), else the field depends on the set of targets
        only (kept in sorted order). deadline: the search's; a rebuild that does not fit
        keeps the last field (a sorted one only if it holds the same target points; else
        straight lines: None) for this step and is built, and its targets solved, over
        later ones. assignment: the assign stage's field, whose graph this one shares
        when their discs are the same, and which is this one when its targets are too."""
        static = ~np.any(problem.obstacle_velocities != 0.0, axis=1)
        centers = problem.obstacle_centers[static]
        radii = problem.obstacle_radii + problem.obstacle_clearance
        inflation = 0.5 * problem.delta
        if problem.obstacle_uavs is not None:  # other UAVs standing still: as settled ones
            radii = radii - self.settled_slack * inflation * problem.obstacle_uavs
        radii = radii[static]
        if settled_discs:
            # UAVs that have arrived hover at their targets: discs of radius d_uav there
            # (less `settled_slack` of the inflation: no lane so narrow that only its centre
            # line keeps d_uav, none closed between targets 4 m apart), so the others route
            # around them; the field changes only when one arrives or leaves.
            reach = float(problem.speed_levels.max()) * problem.tau
            settled = np.hypot(*(problem.targets - problem.positions).T) <= reach
            centers = np.vstack([centers, problem.targets[settled]])
            radii = np.concatenate([radii, np.full(int(settled.sum()), problem.d_uav
                                                   - self.settled_slack * inflation)])
            targets = problem.targets
        else:
            # Without settled discs the field depends on the set of targets only: it is kept
            # in their sorted order, so a swap of targets between UAVs (every few steps at
            # 1,000 UAVs) does not rebuild it and solve its lazy Dijkstras again (that took
            # 0.3-0.45 s CPU a time on scale-1000-obstacles); `step` queries it by index.
            targets = problem.targets[np.lexsort(problem.targets.T[::-1])]
        f = state.field
        if built_for(f, targets, centers, radii):
            return f, state
        # the last field, while a rebuild waits (`step` queries it by UAV, or by target
        # point when it holds this step's in another order); a sorted one only if it holds
        # this step's target points: for another target set its k-th target is no UAV's
        # (straight lines then, None)
        sorted_field = targets is not problem.targets
        stale = f if f is not None and len(f.targets) == problem.size and (
            not sorted_field or target_index(f.targets, problem.targets) is not None) \
            else None
        new = state.pending if built_for(state.pending, targets, centers, radii) else None
        if new is None and built_for(assignment, targets, centers, radii) and \
                assignment is not None and assignment.shares_graph(centers, radii,
                                                                   problem.bounds, inflation):
            # the assignment's field is this one (same discs, same sorted targets): one set
            # of shortest paths, solved once (solved twice, the assignment's first,
            # scale-1000-obstacles on 30 ms of CPU steered by straight lines for 270 steps)
            new = assignment
        if new is None:
            like = sharing(centers, radii, problem.bounds, inflation, f, assignment,
                           state.pending)
            try:
                new = schedule.build_field(deadline, targets, centers, radii,
                                           problem.bounds, inflation, like, schedule.floor_es)
            except ValueError:
                return None, GuideState()
            if new is None:  # its graph goes on over the next steps
                return stale, state
        # its targets' shortest paths now, or over the next steps (cut between slices)
        if deadline.end < math.inf and not schedule.solve_within(new, deadline,
                                                                 schedule.floor_es):
            return stale, dataclasses.replace(state, pending=new)
        return new, GuideState(field=new)

    def step(self, problem: StepProblem, field: GuidanceField | None,
             formation: np.ndarray | None = None,
             peers: tuple[np.ndarray, np.ndarray] | None = None,
             kept: KeptTurn | None = None) -> tuple[Guide, np.ndarray, np.ndarray]:
        """The step's local cost-to-go model on `field` (None: straight lines), each UAV's
        cost-to-go (N,) m and guidance heading (N,) rad (not wrapped; yielding UAVs turned
        `yield_angle` clockwise). formation: (N,) bool, UAVs guided by the straight
        distance (`eospp.planners.filling`). peers: other UAVs the problem does not hold,
        positions (M, 2) m and targets (M, 2) m, taken to be in sight of their targets,
        whose head-on encounters the roundabout rule counts too (a decentralised UAV's
        neighbours, `eospp.comms.decentralised`). kept: the turns kept while an encounter
        lasts (`eospp.planners.stages.roundabout`; None: none, the rule's alone)."""
        pos, tgt = problem.positions, problem.targets
        straight = np.hypot(*(tgt - pos).T)
        direct = portable.arctan2(tgt[:, 1] - pos[:, 1], tgt[:, 0] - pos[:, 0])
        if field is None:
            cost, heading = straight, direct
        else:
            index = None if np.array_equal(field.targets, tgt) else target_index(
                field.targets, tgt)
            if index is not None:  # sorted, or a stale field after a swap
                cost, heading = field.cost_and_direction_one(pos, index)
            else:  # this step's field, or a stale one for an older target set (`field`)
                cost, heading = field.cost_and_direction(pos)
            if formation is not None:
                cost, heading = np.where(formation, straight, cost), np.where(formation,
                                                                              direct, heading)
        visible = cost <= straight + VISIBLE
        ahead = np.minimum(self.anchor_ahead, cost)
        unit = np.column_stack([portable.cos(heading), portable.sin(heading)])
        anchors = np.where(visible[:, None], tgt, pos + ahead[:, None] * unit)
        offsets = np.where(visible, 0.0, cost - ahead)
        final = visible.copy()
        if peers is None:
            turn = self.yield_angles(pos, tgt, problem.d_uav, visible)
        else:
            turn = self.yield_angles(np.vstack([pos, peers[0]]), np.vstack([tgt, peers[1]]),
                                     problem.d_uav, np.concatenate(
                                         [visible, np.ones(len(peers[0]), dtype=bool)])
                                     )[:len(pos)]
        if kept is not None:
            turn = kept.apply(turn)
        if turn.any():
            y = np.flatnonzero(turn)
            heading = heading.copy()
            heading[y] = heading[y] - turn[y]
            side = np.column_stack([portable.cos(heading[y]), portable.sin(heading[y])])
            anchors[y] = pos[y] + ahead[y, None] * side
            offsets[y] = cost[y] - ahead[y]
            final[y] = False
        return Guide(anchors, offsets, final), cost, heading

    def yield_right(self, positions: np.ndarray, targets: np.ndarray, d_uav: float
                    ) -> np.ndarray:
        """(N,) bool: the UAVs that yield to their right this step (`yield_angles` > 0)."""
        return self.yield_angles(positions, targets, d_uav) > 0.0

    def yield_angles(self, positions: np.ndarray, targets: np.ndarray, d_uav: float,
                     visible: np.ndarray | None = None) -> np.ndarray:
        """(N,) rad: how far each UAV turns right off its guidance heading this step (the
        roundabout rule; 0: it does not yield).

        UAV i yields when another UAV j closes on it head-on: each lies within the
        `yield_cone` of the other's straight line to its target, nearer than that target
        (a UAV that has arrived is in no one's way). Within `yield_range` d_uav it turns
        `yield_angle`. Farther, up to `yield_ahead` d_uav, and only when both are in sight
        of their targets (`visible` (N,) bool, None: all), it turns just enough to pass
        tangent to a disc at the pair's midpoint, asin(R / (gap / 2)), at most
        `yield_angle` (the largest such turn over its partners): R gives each of the k UAVs
        closing on i head-on (counted within twice `yield_ahead` d_uav: those closing on
        the same crossing from its far side) an arc of `yield_spacing` d_uav on the disc's
        rim, R = max(d_uav, k `yield_spacing` d_uav / 2π), and only where that disc is wider
        than the roundabout the near rule makes on its own, by half a separation
        (R > (`yield_range` + 1) d_uav / 2, k > 8: the two facing groups of 8 of a
        counterflow through a door keep the near rule) and, with `yield_spread`, where the
        ways of i's head-on partners spread that wide (a ring; two facing groups fly
        parallel); above `yield_ahead_up_to` UAVs only the near
        rule (the far one's pairs grow as N²). Both of a pair yield, so they pass
        left side to left side, and a ring of UAVs crossing at its centre turns, from afar,
        into a roundabout wide enough for all of them instead of a jam at the centre.
        Round obstacles the straight lines do not say where two UAVs meet, and a turn off a
        way through a gap is a turn into its wall: hence the far turn only in sight. The
        straight lines, not the guidance headings, tell head-on: next to an obstacle the
        guidance heading points along its rim (or out of its inflated disc), and UAVs that
        fly the same way through a forest would seem to close on each other. positions,
        targets: (N, 2) m."""
        n = len(positions)
        out = np.zeros(n)
        if n < 2:
            return out
        near_range = self.yield_range * d_uav
        ahead_range = self.yield_ahead * d_uav if n <= self.yield_ahead_up_to else 0.0
        # the far turn's partners are counted twice as far: those closing on the same
        # crossing from its far side
        pairs = cKDTree(positions).query_pairs(max(near_range, 2.0 * ahead_range),
                                               output_type="ndarray")
        if not len(pairs):
            return out
        i, j = pairs[:, 0], pairs[:, 1]
        rx, ry = pair_differences(positions, j, i)  # from i to j, (K,) m each
        gap = np.maximum(np.hypot(rx, ry), 1e-12)
        way = targets - positions  # (N, 2) m
        wx, wy = way[:, 0].copy(), way[:, 1].copy()
        far = np.maximum(np.hypot(wx, wy), 1e-12)  # (N,) m
        ahead_i = (wx[i] * rx + wy[i] * ry) / (far[i] * gap)  # cos of j off i's way
        # the pairs whose j is ahead of i, and only those then for i ahead of j (a third of
        # them, at 1,000 UAVs the near rule's 20,000-30,000 pairs; the same pairs)
        keep = np.flatnonzero((ahead_i > self.yield_cone) & (gap < far[i]))
        i, j, rx, ry, gap = i[keep], j[keep], rx[keep], ry[keep], gap[keep]
        ahead_j = -(wx[j] * rx + wy[j] * ry) / (far[j] * gap)
        head_on = (ahead_j > self.yield_cone) & (gap < far[j])
        near = head_on & (gap < near_range)
        out[i[near]] = out[j[near]] = self.yield_angle
        ahead = head_on & ~near & (gap < ahead_range)
        if visible is not None:
            ahead &= visible[i] & visible[j]
        if ahead.any():
            k = (np.bincount(i[head_on], minlength=n)
                 + np.bincount(j[head_on], minlength=n))  # (N,) head-on partners
            radius = np.maximum(d_uav, k * self.yield_spacing * d_uav / (2.0 * np.pi))  # (N,) m
            wide = radius > 0.5 * near_range + 0.5 * d_uav
            if self.yield_spread > 0.0:
                wide &= _spread(way, i[head_on], j[head_on]) >= self.yield_spread
            half = 0.5 * gap[ahead]  # (K,) m, to the pair's midpoint
            for a in (i[ahead], j[ahead]):
                turn = np.where(wide[a], portable.arcsin(np.minimum(radius[a] / half, 1.0)),
                                0.0)
                np.maximum.at(out, a, np.minimum(turn, self.yield_angle))
        return out

    def anchors_3d(self, problem: StepProblem, state: GuideState,
                   deadline: Deadline | None = None, schedule: SetupSchedule | None = None
                   ) -> tuple[np.ndarray, np.ndarray, GuideState]:
        """What each UAV aims at in a 3D step, (N, 3) float, m, its cost-to-go (N,) m (the
        horizontal path length and the climb, combined as the sides of a right triangle;
        the straight distance without buildings), and the cache's next state. The target
        itself when no building stands between; else a point `anchor_ahead` along the
        first leg of the horizontal path around the buildings (a 2D `GuidanceField` of the
        cylinders' footprints, radius plus clearance, rebuilt only when the targets
        change), at the height the straight climb or descent to the target reaches there;
        or, where flying over the buildings on the straight line is sooner, a point
        `anchor_ahead` along that line at their crossing height, the cost-to-go then the
        top speed times the time of the way flown (`eospp.planners.stages.climb`).
        deadline, schedule: the step's and the planner's (None: untimed); a rebuilt field's
        shortest paths are solved as many as the deadline leaves (`solve_within`), the rest
        over later steps, the last field (for the same targets) or straight lines steering
        meanwhile."""
        targets = problem.targets
        centers = problem.cylinder_centers
        straight_3d = np.linalg.norm(targets - problem.positions, axis=1)
        if centers is None or not len(centers):
            return targets, straight_3d, state
        assert problem.cylinder_radii is not None
        radii = problem.cylinder_radii + problem.cylinder_clearance
        f = state.field
        if not built_for(f, targets[:, :2], centers, radii):
            inflation, bounds = 0.5 * problem.delta, problem.bounds[:2]
            new = state.pending if built_for(state.pending, targets[:, :2], centers, radii) \
                else None
            if new is None:
                # New targets over the same buildings keep the old field's tangent graph
                # (the build's larger part: 60 ms of 100 at 400 buildings).
                like = sharing(centers, radii, bounds, inflation, f, state.pending)
                try:
                    new = GuidanceField.build(
                        targets[:, :2], centers, radii, bounds, inflation=inflation,
                        eager=False, like=like) if deadline is None or schedule is None \
                        else schedule.build_field(deadline, targets[:, :2], centers, radii,
                                                  bounds, inflation, like, schedule.floor_es)
                except ValueError:  # a target inside a footprint: no field, straight lines
                    return targets, straight_3d, GuideState(over=state.over)
                if new is None:  # its graph goes on over the next steps: straight meanwhile
                    return targets, straight_3d, state
            if (deadline is not None and schedule is not None and deadline.end < math.inf
                    and not schedule.solve_within(new, deadline, schedule.floor_es)):
                state = dataclasses.replace(state, pending=new)
                f = f if f is not None and len(f.targets) == problem.size and np.array_equal(
                    f.targets, targets[:, :2]) else None  # the last field, for these targets
            else:
                f = new
                state = dataclasses.replace(state, field=new, pending=None)
        if f is None:
            return targets, straight_3d, state
        pos = problem.positions
        cost, heading = f.cost_and_direction(pos[:, :2])
        straight = np.hypot(*(targets[:, :2] - pos[:, :2]).T)
        around = np.isfinite(cost) & (cost > straight + VISIBLE)
        ahead = np.minimum(self.anchor_ahead, cost)
        rise = np.divide(ahead, cost, out=np.zeros_like(cost), where=around)
        anchors = np.column_stack([pos[:, :2] + ahead[:, None] * np.column_stack(
            [portable.cos(heading), portable.sin(heading)]),
            pos[:, 2] + rise * (targets[:, 2] - pos[:, 2])])
        anchors = np.where(around[:, None], anchors, targets)
        rows = np.flatnonzero(around)  # or over, where that is sooner
        was = state.over if state.over is not None and len(state.over) == problem.size \
            else np.zeros(problem.size, dtype=bool)
        lift = np.zeros(problem.size)
        lift[rows] = lifts(pos, rows, problem.d_uav)
        if state.lift is not None and len(state.lift) == problem.size:
            lift = np.where(was, state.lift, lift)
        climb = over_or_around(problem, rows, cost[rows], 0.5 * problem.delta, was[rows],
                               lift[rows])
        cost = np.where(around, np.hypot(cost, targets[:, 2] - pos[:, 2]), straight_3d)
        able = np.isfinite(climb.cost)
        cost[climb.rows[able]] = climb.cost[able]
        anchors[climb.rows[climb.over]] = over_anchors(problem, climb, self.anchor_ahead)
        over = np.zeros(problem.size, dtype=bool)
        over[climb.rows[climb.over]] = True
        return anchors, cost, dataclasses.replace(state, over=over,
                                                  lift=np.where(over, lift, 0.0))


def _spread(way: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(N,) rad: how wide the ways ((N, 2) m) of each UAV's partners (pairs i, j (K,) int)
    spread, each measured off the UAV's own way reversed (head-on partners lie within
    the cone of it, so the range does not wrap past ±π for a cone narrower than 90°); 0
    with fewer than two."""
    n = len(way)
    me, them = np.concatenate([i, j]), np.concatenate([j, i])
    angle = portable.arctan2(way[:, 1], way[:, 0])  # (N,) rad
    off = wrap_signed(angle[them] - angle[me] - np.pi)  # (2K,) rad, in (-π, π]
    low, high = np.full(n, np.inf), np.full(n, -np.inf)
    np.minimum.at(low, me, off)
    np.maximum.at(high, me, off)
    return np.where(high >= low, high - low, 0.0)


def target_index(held: np.ndarray, targets: np.ndarray) -> np.ndarray | None:
    """(N,) int: for each UAV's target (N, 2) m, the index of the same point among a
    field's targets `held` (N, 2) m (any order); None when they are not the same points."""
    if len(held) != len(targets):
        return None
    mine, theirs = np.lexsort(targets.T[::-1]), np.lexsort(held.T[::-1])
    if not np.array_equal(held[theirs], targets[mine]):
        return None
    index = np.empty(len(targets), dtype=np.int64)
    index[mine] = theirs
    return index


def built_for(field: GuidanceField | None, targets: np.ndarray, centers: np.ndarray,
              radii: np.ndarray) -> bool:
    """Whether `field` is the one for these targets (N, 2) m and discs (M, 2), (M,) m."""
    return (field is not None and len(field.targets) == len(targets)
            and np.array_equal(field.targets, targets) and not field.changed(centers, radii))


def sharing(centers: np.ndarray, radii: np.ndarray, bounds: np.ndarray, inflation: float,
            *fields: GuidanceField | None) -> GuidanceField | None:
    """The first of `fields` whose shared graph a field on these obstacles takes over
    (`GuidanceField.build(like=)`): the assignment field and the planning field share one
    whenever no UAV has settled."""
    return next((f for f in fields if f is not None
                 and f.shares_graph(centers, radii, bounds, inflation)), None)
