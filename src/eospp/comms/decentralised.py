"""The default planner flown decentrally: every UAV plans for itself, from its own state and
what it has heard of its neighbours, and flies only its own control.

Each step every UAV still flying runs its own instance of the default planner (the
`[planner]` preset) on its own observation: itself exactly as the world observes it, its
own target (the world's, unless a target exchange of `eospp.comms.swap` changed it), the
observed obstacles, and every neighbour as the set of places it can be this step, built
from the neighbour's newest message. A message says the sender flies its velocity v until
the end of its planning step (`next` at `until`) and nothing after; from then on the
neighbour can be anywhere within s_max · (t − until) of that point. The step's hard
constraints keep the UAV's swept motion d_uav clear of a disc moving with v that holds
all of those places (`reachable`; R = 0 when the message covers the step), and the
planner's horizon sees the neighbour predicted along v.

Safety (eq. 1, no wind): if i's step keeps clear of j's disc c_j(t), R_j, then for every t
of the step |p_i(t) − c_j(t)| ≥ R_j + d_uav ≥ |p_j(t) − c_j(t)| + d_uav, so |p_i(t) −
p_j(t)| ≥ d_uav, whatever j does. A UAV whose step is infeasible sidesteps when the
neighbours' true reach leaves it room (`eospp.comms.sidestep`: the disc is wider at the
step's start than the places a neighbour can be then), else hovers (nobody moves into a
space it cannot prove free). The priority rule: a UAV keeps clear of a lower-id
neighbour's reachable set, and of a higher-id one's place if it hovers (`staying`), since
that one either keeps clear of it or hovers there; when neither can, both stay where they
are, as far apart as they were. Two such UAVs would wait for each other for ever; the tie
rule breaks it: the one of higher id also commits to hover for `HOLD_STEPS` steps and says
so (its messages' `until` is the hold's end), so the one of lower id, once it hears that,
keeps clear of a point and moves on. A holding UAV does not move, so what its messages say
is true, unless a moving obstacle would run into it: a UAV that must hover or hold there
evades instead (`eospp.comms.evade`), and in a world whose obstacles move no UAV promises
its turn (`eospp.comms.promise`). The reachable set never shrinks without a message (but
where a hold is broken so: docs/decentralised.md, The safety argument), so two UAVs that
hear nothing of each other still each keep clear of the other's; what they know at the
start is the agreed start formation and the assignment (made by the world, for everyone),
and where the swarm starts crowded the first steps every UAV flies from them
(`eospp.comms.opening`); a tight target formation is filled from the inside out, in an
order agreed from the targets (`eospp.comms.fill`). Only a neighbour silent for `[comms]
forget` s is dropped, taken to be out of range: the argument then holds while every
neighbour within range is heard at least once in that time.

The network (`eospp.comms.network.Network`) is emulated in this process with its own
random stream, so a seed flies the same run every time; `comms_statistics()` is the run
record's `comms` object.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from scipy.spatial import cKDTree

from eospp import portable
from eospp.comms.evade import evade
from eospp.comms.fill import FillOrder
from eospp.comms.message import message_dtype
from eospp.comms.model import Comms
from eospp.comms.network import Histogram, Network
from eospp.comms.opening import STEPS as OPENING_STEPS
from eospp.comms.opening import Opening, opening
from eospp.comms.promise import bound, comply, keeps, place
from eospp.comms.sidestep import sidestep
from eospp.comms.swap import HYSTERESIS_STEPS, SwapProtocol
from eospp.observation import MAX_MAGNITUDE, Observation, Plan
from eospp.optimizers.budget import Budget
from eospp.planners.base import Planner, commanded_violation
from eospp.planners.keys import apply, value_of
from eospp.planners.presets import eospp_planner
from eospp.planners.settings import PlannerSettings
from eospp.planners.stages.roundabout import KeptTurn

HOLD_STEPS = 3  # steps a jammed UAV of higher id hovers, committed (0.6 s at τ = 0.2 s:
# three broadcasts, so one reaches the lower UAV through 30 % loss with probability
# 1 − 0.3³ ≈ 0.97; 5 steps kept scale-100's 10 × 10 grid waiting: 76 steps against 59)
STILL_NEAR = 10.0  # m: a neighbour standing still (hovering, holding, arrived) is posed
# this far, so the guidance field, which it enters as a static obstacle, does not change as
# the UAV moves (in and out of NEAR_STEPS it flipped the way round two arrived UAVs 4 m
# apart every step, and a crossing run circled there for 350 steps)
PEERS = 32  # the nearest neighbours (by where they are taken to be) a UAV's roundabout
# rule counts: circle-16's ring whole; a dense swarm's nearest, at a bounded cost a step
KEEP_TURN_STEPS = 5  # steps a UAV keeps its roundabout turn after the rule last fired on
# board (1 s: its neighbours' guessed places flip the rule's head-on test step to step)
DRIFT_STEPS = 10  # a UAV drops its arrival hold when the drift its planner measured,
# averaged over this many steps, would carry the hold off (0.05 m of position noise, one
# UAV's estimate: 0.35 m/s a step, 0.11 averaged; the wind scenario's 0.56 m/s)
ROOM = 2.0  # x d_uav added on board to the arc each UAV takes on a crossing's rim (the guide
# stage's `yield_spacing`): a UAV that plans alone among its neighbours' discs needs a wider
# roundabout, and the wider arc turns a ring from afar at fewer head-on partners. circle-16,
# runs 0-5: 136.0 steps at 2.5, 125.8 at 3.5, 126.2 at 4.0, 124.0 at 4.5 (lossy; 129.2 and
# 117.0 with every message at once; docs/decentralised.md, The roundabout on board is
# wider)
SPREAD = float(np.pi / 4)  # rad: on board the far turn only where the ways of those closing
# head-on spread this wide (the guide stage's `yield_spread`): a ring, not two facing groups
# at a door, which the wider arc had turned from afar into the wall
NEAR_STEPS = 2  # a neighbour's disc is posed when the UAV could touch it within this many
# steps, both closing at s_max (the hard constraint needs one; the horizon's rollout sees
# the next)
MOVING_ROOM = 1.0  # steps at s_max a UAV's own planner adds to the clearance it keeps from
# a moving obstacle: squeezed between it and a neighbour's disc, which may be wider than
# the neighbour's true reach, a UAV that plans alone hovers or evades late, and the room
# is what it spends then (lossy crossing, runs 0-29: 2 violation steps in run 21, 0.964 m
# of d_obs, without it; none at 0.5 or 1 step, 129.4 and 132.2 steps against 129.1; runs
# 0-59 at 1 step: none, 134.0; docs/decentralised.md, The safety argument)


class DecentralisedPlanner:
    """Every UAV its own default planner, on what it hears over the `[comms]` network."""

    name = "eospp-dec"
    dimensions = (2,)
    mixed_swarms = False

    def __init__(self, settings: PlannerSettings, budget: Budget, rng: np.random.Generator,
                 comms: Comms | None = None, opening_steps: int = OPENING_STEPS) -> None:
        self.settings = settings
        self._on_board = on_board(settings)  # each UAV's planner's
        self.opening_steps = opening_steps  # of the agreed opening, at most (0: none)
        self.budget = budget  # each UAV's, per step
        self.comms = comms if comms is not None else Comms()
        self._rng = rng
        self._agents: list[Planner] = []
        rule = getattr(eospp_planner(settings, budget, np.random.default_rng(0)), "assign",
                       None)
        if rule is not None:  # the preset's own rule, agreed by all at the start
            self.assign = rule
        self.network: Network | None = None
        self.ages = Histogram()  # s, the age of the newest word from each neighbour in range
        self.plan_times = Histogram()  # s, each UAV's plan() call
        self.plan_times_total = 0.0  # s, their sum
        self._seq: np.ndarray | None = None
        self.swap: SwapProtocol | None = None  # the target exchanges, when the world takes
        # the planner's assignment (observation.reassign)
        self._steps = 0
        self._tau = 0.0
        self._forget = math.inf  # s: a neighbour silent this long is out of range (`start`)
        self.fill: FillOrder | None = None  # the agreed order of tight clusters (`start`)

    # -- knowledge --------------------------------------------------------------------

    def start(self, observation: Observation) -> None:
        """What every UAV knows before the first message: the start formation, at rest."""
        n = int(observation.ids().max()) + 1
        d = observation.dimension
        self._size = n
        streams = self._rng.spawn(n + 1)
        self.network = Network(self.comms, n, d, streams[0])
        self._agents = [eospp_planner(self._on_board, self.budget, streams[1 + k])
                        for k in range(n)]
        for agent in self._agents:  # the guided preset's roundabout turns, kept on board
            if hasattr(getattr(agent, "stages", None), "kept_turn"):
                agent.stages.kept_turn = KeptTurn(KEEP_TURN_STEPS)  # type: ignore[attr-defined]
        start = np.zeros((n, d))
        start[observation.ids()] = observation.positions
        self.known = np.broadcast_to(start, (n, n, d)).copy()  # (receiver, sender, D) m
        self.velocity = np.zeros((n, n, d))  # (receiver, sender, D) m/s, flown until `until`
        self.until = np.zeros((n, n))  # s: sender's motion is known up to this time
        self.stamp = np.zeros((n, n))  # s: time stamp of the newest word
        aims = np.zeros((n, d))
        aims[observation.ids()] = observation.targets
        self.aim = np.broadcast_to(aims, (n, n, d)).copy()  # (receiver, sender, D) m, the
        # target each word says (the agreed assignment before any)
        self.bound = np.zeros((n, n))  # (receiver, sender) m/s, the newest word's promise
        self.promise = np.zeros((n, d))  # (N, D): each UAV's own promise for this step, the
        # heading v̂ its last word named (zero: none)
        self._seq = np.zeros(n, dtype=np.uint32)
        self.hold_end = np.zeros(n)  # s: each UAV hovers, committed, until then
        self._drifts = np.zeros((n, DRIFT_STEPS, d))  # m/s, each UAV's last estimates
        self._drift_count = np.zeros(n, dtype=np.int64)  # how many it has taken
        self.opening: Opening | None = opening(observation, self.opening_steps) \
            if self.opening_steps > 0 else None  # the first steps, agreed by all
        self._tau = observation.limits.tau
        self._forget = self.comms.silence(self._tau)  # s: silent this long, out of range
        self._limits = observation.limits
        self.fill = FillOrder.of(observation.targets, observation.limits.d_uav,
                                 observation.bounds)  # tight clusters, inside out
        if observation.reassign:
            lim = observation.limits
            self.swap = SwapProtocol(n, d, HYSTERESIS_STEPS * lim.s_max * lim.tau)
            self.swap.reset(observation.ids(), observation.targets)
            self._world_targets = self.swap.target.copy()  # (N, D) m, the world's

    def hear(self, now: float) -> tuple[np.ndarray, np.ndarray]:
        """Take in every copy the emulated network has delivered by `now`: (R,) receivers
        and (R,) messages."""
        assert self.network is not None
        receivers, msgs = self.network.receive(now)
        self.take(receivers, msgs)
        return receivers, msgs

    def take(self, receivers: np.ndarray, msgs: np.ndarray) -> None:
        """Keep the newest word of each link among `msgs` ((R,) messages, received by
        (R,) UAVs) and what was known before."""
        if len(msgs) == 0:
            return
        senders = msgs["sender"].astype(np.intp)
        # a word stamped at the start (the first step's, stamp 0) is newer than the agreed
        # start formation, which is known at the same time stamp but says nothing of the
        # first step's motion
        newer = msgs["stamp"] >= self.stamp[receivers, senders]
        receivers, senders, msgs = receivers[newer], senders[newer], msgs[newer]
        order = np.lexsort((msgs["stamp"], senders, receivers))  # the newest last per link
        receivers, senders, msgs = receivers[order], senders[order], msgs[order]
        last = np.ones(len(msgs), dtype=bool)
        last[:-1] = (receivers[1:] != receivers[:-1]) | (senders[1:] != senders[:-1])
        r, s, m = receivers[last], senders[last], msgs[last]
        self.stamp[r, s] = m["stamp"]
        self.until[r, s] = m["until"]
        self.known[r, s] = m["next"]
        self.velocity[r, s] = m["velocity"]
        self.aim[r, s] = m["target"]
        self.bound[r, s] = m["bound"]

    def heard(self, me: int, others: np.ndarray, now: float) -> np.ndarray:
        """Those of `others` ((J,) int ids) that UAV `me` heard within `forget` s of `now`
        (`Comms.silence`); the rest are taken to be out of range."""
        return others[now - self.stamp[me, others] <= self._forget]

    def reachable(self, me: int, others: np.ndarray, now: float, tau: float,
                  s_max: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where UAV `me` knows each of `others` ((J,) int) can be over [now, now + τ]: a
        disc moving with the neighbour's last velocity v, centres (J, D) m at `now`,
        velocities (J, D) m/s and radii (J,) m.

        The newest word says the neighbour flies v until `until`, where it is at `next`,
        and can be anywhere within s_max · (t − until) of `next` after that. The disc is
        centred on next − v · (T − t), T = max(until, now + τ), radius
        R = s_max · max(now + τ − until, 0): a fresh word (until >= now + τ) is the
        neighbour's predicted position itself (R = 0); a stale one reaches `next` at the
        step's end with the reach it has then, which holds the reach of every earlier
        instant since |v| <= s_max. Beyond the step (the horizon) it is the neighbour
        predicted along v.

        A spent word that promised (`eospp.comms.promise`) has the smaller reach of
        `place`: the disc ends the step on where the promise puts the neighbour then,
        moving with v, its radius the larger of the reach then and what holds the
        neighbour's places at `now` (equal, since |v| <= 2 b)."""
        velocities = self.velocity[me, others]
        until = self.until[me, others]
        lead = np.maximum(until, now + tau) - now  # s, T − now
        centers = self.known[me, others] - lead[:, None] * velocities
        radii = s_max * np.maximum(now + tau - until, 0.0)
        promised = (self.bound[me, others] > 0.0) & (until <= now + 1e-9)
        if promised.any():
            args = (self.known[me, others[promised]], velocities[promised],
                    self.bound[me, others[promised]], until[promised])
            at_now, reach_now = place(*args, now, tau, s_max)
            at_end, reach_end = place(*args, now + tau, tau, s_max)
            centers[promised] = at_end - tau * velocities[promised]
            radii[promised] = np.maximum(
                reach_end, np.linalg.norm(at_now - centers[promised], axis=1) + reach_now)
        return centers, velocities, radii

    def staying(self, me: int, others: np.ndarray, now: float, tau: float,
                s_max: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where UAV `me` knows each of `others` ((J,) int) stays over [now, now + τ] if it
        hovers: the disc of the places it can be at `now`, radius s_max · (now − until)
        around `next`, static (centres (J, D) m, velocities (J, D) m/s, radii (J,) m); a
        neighbour whose word covers the step (until > now) is committed to it: its moving
        disc of `reachable`; one whose spent word promised, the places of `place` at
        `now`."""
        centers, velocities, radii = self.reachable(me, others, now, tau, s_max)
        known = self.until[me, others] <= now + 1e-9
        centers[known] = self.known[me, others[known]]
        radii[known] = s_max * np.maximum(now - self.until[me, others[known]], 0.0)
        promised = known & (self.bound[me, others] > 0.0)
        if promised.any():
            centers[promised], radii[promised] = place(
                self.known[me, others[promised]], velocities[promised],
                self.bound[me, others[promised]], self.until[me, others[promised]], now, tau,
                s_max)
        velocities[known] = 0.0
        return centers, velocities, radii

    def neighbour_discs(self, observation: Observation, k: int, now: float,
                        others: np.ndarray | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Observed UAV k's neighbours as it keeps clear of them this step: their ids (J,)
        and discs (centres (J, D) m at now, velocities (J, D) m/s, radii (J,) m), those it
        could touch within `NEAR_STEPS` steps (or `STILL_NEAR` m, standing still) and heard
        within `forget` s; `others`: the ids of the other UAVs flying (None: the
        observation's others).

        The priority rule: a neighbour of lower id has the right of way, and is kept clear
        of where it can be (`reachable`); one of higher id yields (its own step keeps clear
        of this UAV's reachable set, or it hovers), so it is kept clear of where it stays
        if it hovers (`staying`)."""
        lim = observation.limits
        ids = observation.ids()
        me = ids[k]
        others = np.delete(ids, k) if others is None else others
        others = self.heard(me, others, now)  # only those heard can be posed: in a large
        # swarm the few within radio range
        centers, velocities, radii = self.reachable(me, others, now, lim.tau, lim.s_max)
        higher = others > me
        (centers[higher], velocities[higher], radii[higher]) = self.staying(
            me, others[higher], now, lim.tau, lim.s_max)
        gap = np.linalg.norm(centers - observation.positions[k], axis=1) - radii - lim.d_uav
        still = ~np.any(velocities != 0.0, axis=1)
        near = (gap <= NEAR_STEPS * 2.0 * lim.s_max * lim.tau) | (still & (gap <= STILL_NEAR))
        return others[near], centers[near], velocities[near], radii[near]

    def peers(self, observation: Observation, k: int, now: float,
              others: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Where observed UAV k takes its `PEERS` nearest neighbours to be now and the
        targets they said, positions and targets (M, 2) m, for its roundabout rule
        (`eospp.planners.stages.guide`); guidance only, no constraint. A word that covers
        now is its motion (`next` − v · (until − now)); after a spent word's `until` the
        neighbour is taken to fly straight to its target at s_max (so one heard only at
        the start is where the agreed start and assignment put it)."""
        me = int(observation.ids()[k])
        others = np.delete(observation.ids(), k) if others is None else others
        nxt, aim = self.known[me, others], self.aim[me, others]
        late = now - self.until[me, others]  # s, > 0: the word is spent
        way = aim - nxt
        far = np.linalg.norm(way, axis=1)
        flown = np.minimum(observation.limits.s_max * np.maximum(late, 0.0), far)
        ahead = nxt + (flown / np.maximum(far, 1e-12))[:, None] * way
        where = np.where((late < 0.0)[:, None],
                         nxt + late[:, None] * self.velocity[me, others], ahead)
        if len(others) > PEERS:
            near = np.argpartition(np.linalg.norm(where - observation.positions[k], axis=1),
                                   PEERS)[:PEERS]
            where, aim = where[near], aim[near]
        return where, aim

    def own_observation(self, observation: Observation, k: int, now: float,
                        others: np.ndarray | None = None) -> Observation:
        """Observed UAV k's own observation: itself, its target, the obstacles, and its
        neighbours' reachable sets as moving discs kept d_uav clear (`obstacle_uavs`: a
        still one enters the guidance field as a settled UAV does, so two arrived 4 m apart
        leave a lane between them)."""
        _, centers, velocities, radii = self.neighbour_discs(observation, k, now, others)
        return self._posed(observation, k, centers, velocities, radii)

    # -- the step ---------------------------------------------------------------------

    def plan(self, observation: Observation) -> Plan:
        if self.network is None:
            self.start(observation)
        assert self.network is not None and self._seq is not None
        tau = observation.limits.tau
        now = observation.step * tau
        heard = self.hear(now)
        self._record_ages(observation, now)
        if self.swap is not None:
            observation = self._exchange(observation, heard, now)
        n = len(observation.positions)
        levels = np.zeros(n, dtype=np.int64)
        headings = np.zeros(n)
        speeds = np.zeros(n)
        feasible = True
        generations = evaluations = 0
        times = np.zeros(n)
        for k in range(n):
            own, times[k] = self.plan_one(observation, k, now)
            generations += own.generations
            evaluations += own.evaluations
            levels[k], headings[k], speeds[k] = own.levels[0], own.headings[0], own.speeds[0]
            feasible &= own.feasible
        self.plan_times.add(times[times > 0.0])  # a holding UAV does not plan
        self.plan_times_total += float(times.sum())
        joint = Plan(levels=levels, headings=headings, speeds=speeds, feasible=feasible,
                     generations=generations, evaluations=evaluations,
                     message="" if feasible else "a UAV hovers: no feasible step",
                     assignment=None if self.swap is None else self._settled(observation))
        self.broadcast(observation, now, joint.velocities)
        self._steps += 1
        return joint

    def _exchange(self, observation: Observation, heard: tuple[np.ndarray, np.ndarray],
                  now: float) -> Observation:
        """The step's target exchanges (`eospp.comms.swap`): a new target set from the
        world ends them all; the words heard are taken in, idle UAVs propose; the
        observation with each UAV's own target."""
        assert self.swap is not None
        ids = observation.ids()
        if not np.array_equal(observation.targets, self._world_targets[ids]):
            self.swap.reset(ids, observation.targets)
            self._world_targets[ids] = observation.targets
        position = np.zeros_like(self.swap.target)
        position[ids] = observation.positions
        self.swap.receive(*heard, now, position)
        heard_recently = now - self.stamp[np.ix_(ids, ids)] <= self._forget
        self.swap.propose(ids, observation.positions, self.known[np.ix_(ids, ids)],
                          heard_recently, now)
        return dataclasses.replace(observation, targets=self.swap.target[ids])

    def _settled(self, observation: Observation) -> np.ndarray | None:
        """The world's new assignment once the UAVs' own targets are again one each of the
        world's (observation.targets are theirs): observed UAV i takes the world's target
        of observed UAV order[i]; None while an exchange is under way or none was made."""
        ids = observation.ids()
        world = self._world_targets[ids]
        if np.array_equal(world, observation.targets):
            return None
        where = {tuple(t): j for j, t in enumerate(world)}
        order = np.array([where.get(tuple(t), -1) for t in observation.targets])
        if (order < 0).any() or len(np.unique(order)) != len(order):
            return None
        self._world_targets[ids] = observation.targets
        return order

    def plan_one(self, observation: Observation, k: int, now: float,
                 others: np.ndarray | None = None) -> tuple[Plan, float]:
        """Observed UAV k's own plan for the step and its plan time, s (`_decide`), kept
        to the promise its last word made (`eospp.comms.promise.comply`); the promise its
        words make of this step's command is recorded."""
        uav = int(observation.ids()[k])
        plan, seconds, own, asked = self._decide(observation, k, now, others)
        lim = observation.limits
        direction = self.promise[uav]
        if asked is not None and direction.any() and not keeps(
                plan.velocities, direction, bound(lim.s_max))[0]:
            kept = comply(own, len(observation.obstacle_radii), plan, direction,
                          bound(lim.s_max))
            if kept.feasible or not self._clear_of_every_reach(observation, k, now, others,
                                                               plan):
                plan = kept  # else the break is harmless: flown (a moving obstacle)
        flown = getattr(self._agents[uav], "flown", None)
        if plan is not asked and flown is not None:
            # what flies is not what its planner answered (or it did not plan: a hold):
            # its disturbance observer must not read the difference as a drift (which the
            # step's constraints judge), and keeps its estimate through a hold
            flown(own, plan)
        v = plan.velocities[0]
        moving = np.linalg.norm(v) > 1e-9 and self.hold_end[uav] <= now + lim.tau + 1e-9
        # a world whose obstacles move gets no promise: one that never yields can force the
        # turn the promise rules out (`eospp.comms.promise`)
        promises = moving and not np.any(observation.obstacle_velocities != 0.0)
        self.promise[uav] = v / np.linalg.norm(v) if promises else 0.0
        return plan, seconds

    def _decide(self, observation: Observation, k: int, now: float,
                others: np.ndarray | None
                ) -> tuple[Plan, float, Observation, Plan | None]:
        """Observed UAV k's own plan for the step, its plan time, s, its own
        observation (of itself alone where it does not plan) and what its planner
        answered (None: it did not plan: the agreed opening, a hold).

        In the agreed opening (`eospp.comms.opening`) a UAV flies its line or hovers. A UAV
        holding (`hold_end`) hovers without planning, unless a moving obstacle runs into the
        hover and a step evades it (`evade`) with every neighbour's reachable disc strict
        (those that count on the hold may be anywhere they can reach): it then breaks the
        hold. Its own planner is told what flew (its observer's drift). One whose step is
        infeasible first sidesteps (`sidestep`: a step that keeps every constraint, with the
        neighbours' true reach) when it finds one; else it hovers (no move into a space it
        cannot prove free) unless the step keeps clear of every neighbour's disc (infeasible
        for an obstacle or a wall only); when a UAV of lower id is among those whose discs
        it stands in, it also commits to hold for `HOLD_STEPS` steps, so the lower one, once
        it hears that, keeps clear of a point instead of a disc and gets out of the jam (the
        tie rule: the lower id has the right of way). Where the hover itself would break the
        world's constraints (a moving obstacle runs into it), `evade` flies the step that
        breaks them least without coming nearer to any neighbour's disc. A UAV that hovers
        on its target (within its smallest step, `_settled`) commits to stay there for
        `HOLD_STEPS` steps, and renews that every step while its target stays; its
        neighbours then keep clear of a point, not of a disc that grows with the age of its
        word. Not in a drift that would carry it off in that time (`_drifts_off`): a hover
        does not stay there."""
        uav = int(observation.ids()[k])
        alone = _alone(observation, k)
        self._sample_drift(uav, alone)
        if self.opening is not None and now < self.opening.end - 1e-9:
            flying = np.sort(observation.ids() if others is None
                             else np.append(others, uav))
            if self.opening.holds(flying, observation):
                self._agree(uav, now, observation.positions[k])
                return self._opening_step(uav, now), 0.0, alone, None
            self._end_opening(now)  # the world is no longer the one agreed
        settled = _settled(observation, k)
        if now < self.hold_end[uav] - 1e-9:
            assert observation.velocities is not None  # zeros when not given
            hold = _hover(observation.velocities[k], "holds")
            if np.any(observation.obstacle_velocities != 0.0):  # a hold is run into
                # those that count on the hold may be anywhere they can reach: every
                # neighbour's reachable disc is strict
                lim = observation.limits
                ids = self.neighbour_discs(observation, k, now, others)[0]
                own = self._posed(observation, k, *self.reachable(uav, ids, now, lim.tau,
                                                                  lim.s_max))
                escape = evade(own, len(observation.obstacle_radii), hold,
                               np.ones(len(ids), dtype=bool))
                if escape is not None:
                    self.hold_end[uav] = now  # broken: the world never yields
                    return escape, 0.0, own, None
            if settled and not self._drifts_off(uav, alone):  # the promise to stay,
                # renewed while the target stays
                self.hold_end[uav] = now + HOLD_STEPS * observation.limits.tau
            return hold, 0.0, alone, None
        own = self.own_observation(observation, k, now, others)
        stages = getattr(self._agents[uav], "stages", None)
        if stages is not None and hasattr(stages, "peers"):  # the guided preset's
            # roundabout rule, on board
            stages.peers = self.peers(observation, k, now, others)
        t0 = time.perf_counter()
        plan = asked = self._agents[uav].plan(own)
        seconds = time.perf_counter() - t0
        if not plan.feasible:
            posed = self.neighbour_discs(observation, k, now, others)[0]
            spent = (posed < uav) & (self.until[uav, posed] <= now + 1e-9)
            spent &= (self.bound[uav, posed] == 0.0) | (self.until[uav, posed] < now - 1e-9)
            # (a word whose promised step is this one: its places are not the growing disc
            # about a fixed point the end-of-step test needs)
            step = sidestep(own, len(observation.obstacle_radii), plan, spent)
            if step is not None:
                return step, seconds, own, asked
            jammed = self._jammed_by(observation, k, now, others)
            if (jammed < uav).any():
                self.hold_end[uav] = now + HOLD_STEPS * observation.limits.tau
            if len(jammed) == 0 and _clear_of_neighbours(own, plan,
                                                         len(observation.obstacle_radii)):
                # infeasible for an obstacle or a wall only: flown as the centralised
                # planner flies it (a hover could be run into)
                return plan, seconds, own, asked
            hover = Plan(levels=np.zeros(1, dtype=np.int64), headings=plan.headings[:1],
                         speeds=np.zeros(1), feasible=False, generations=plan.generations,
                         evaluations=plan.evaluations, message=plan.message)
            plan = evade(own, len(observation.obstacle_radii), hover, posed < uav) or hover
        if settled and plan.speeds[0] == 0.0 and not self._drifts_off(uav, alone):
            self.hold_end[uav] = now + HOLD_STEPS * observation.limits.tau  # arrived: it
            # commits to stay
        return plan, seconds, own, asked

    def _agree(self, uav: int, now: float, position: np.ndarray) -> None:
        """What UAV `uav` (at `position`, (D,) m) knows of every other during the agreed
        opening: its motion, as a word stamped now (`Opening.word`), whatever the network
        delivered; shifted by how far its own place is off the agreed one (a uniform
        drift moves every UAV alike)."""
        assert self.opening is not None
        others = np.arange(self._size)
        nxt, velocity, until = self.opening.word(others, now)
        off = position - self.opening.place(uav, now)  # (D,) m
        self.known[uav], self.velocity[uav], self.until[uav] = nxt + off, velocity, until
        self.stamp[uav] = now
        self.bound[uav] = 0.0

    def _end_opening(self, now: float) -> None:
        """End the agreed opening at `now`, for every UAV that plans here: each word
        that said more than what is known now (its `until` past now) is cut back to
        where it puts the neighbour now, so the reach grows from there."""
        ahead = self.until > now
        self.known[ahead] -= (self.until[ahead] - now)[:, None] * self.velocity[ahead]
        self.until[ahead] = now
        self.opening = None

    def _opening_step(self, uav: int, now: float) -> Plan:
        """UAV `uav`'s command in the agreed opening's step from `now`: its line at the
        top level, or the hover after it."""
        assert self.opening is not None
        flies = self.opening.flies(uav, now)
        level = self.opening.level if flies else 0
        speed = float(np.asarray(self._limits.speed_levels)[level])
        return Plan(levels=np.array([level], dtype=np.int64),
                    headings=self.opening.heading[uav:uav + 1].copy(),
                    speeds=np.array([speed]), feasible=True,
                    message="flies the agreed opening")

    def _sample_drift(self, uav: int, alone: Observation) -> None:
        """Keep the drift UAV `uav`'s own planner measures this step (its disturbance
        observer; none measured: zero), the last `DRIFT_STEPS` of them."""
        drift = getattr(self._agents[uav], "drift", None) if self._agents else None
        w = None if drift is None else drift(alone)
        self._drifts[uav] = np.roll(self._drifts[uav], 1, axis=0)
        self._drifts[uav, 0] = 0.0 if w is None else w
        self._drift_count[uav] += 1

    def _drifts_off(self, uav: int, alone: Observation) -> bool:
        """Whether the drift UAV `uav`'s own planner measured, averaged over the last
        `DRIFT_STEPS` steps (one UAV's estimate carries its position noise), would carry a
        hover of `HOLD_STEPS` steps off its target by more than its smallest step
        (`_settled`): it then makes no promise to stay, and plans every step."""
        if self._drift_count[uav] < DRIFT_STEPS:
            return False
        w = self._drifts[uav].mean(axis=0)
        return bool(np.linalg.norm(w) * HOLD_STEPS * alone.limits.tau
                    > _smallest_step(alone))

    def _posed(self, observation: Observation, k: int, centers: np.ndarray,
               velocities: np.ndarray, radii: np.ndarray) -> Observation:
        """Observed UAV k's own observation with these neighbour discs
        (`own_observation`'s): `_alone`, the discs after the world's obstacles, the
        clearance of each moving one `MOVING_ROOM` steps at s_max wider than the world's;
        its target the one it flies to now (`eospp.comms.fill`: in a tight cluster, a
        staging point while a deeper point is not taken)."""
        lim = observation.limits
        world = len(observation.obstacle_radii)
        alone = _alone(observation, k)
        if self.fill is not None:  # a tight cluster's shallower point waits its turn
            me = int(observation.ids()[k])
            others = np.delete(np.arange(self._size), me)
            alone = dataclasses.replace(alone, targets=self.fill.aim(
                observation.targets[k], self.known[me, others], self.aim[me, others])[None])
        moving = np.any(observation.obstacle_velocities != 0.0, axis=1)
        kept = observation.obstacle_clearance + np.where(moving, MOVING_ROOM * lim.s_max
                                                         * lim.tau, 0.0)
        return dataclasses.replace(
            alone,
            obstacle_centers=np.vstack([observation.obstacle_centers, centers]),
            obstacle_radii=np.concatenate([observation.obstacle_radii, radii]),
            obstacle_velocities=np.vstack([observation.obstacle_velocities, velocities]),
            obstacle_clearance=np.concatenate([kept, np.full(len(radii), lim.d_uav)]),
            obstacle_uavs=np.arange(world + len(radii)) >= world)

    def _clear_of_every_reach(self, observation: Observation, k: int, now: float,
                              others: np.ndarray | None, plan: Plan) -> bool:
        """Whether observed UAV k's `plan` keeps d_uav clear, over the swept motion, of the
        reachable set (`reachable`, not `staying`) of every neighbour heard within
        `forget`: wherever those are, the step cannot meet them, whatever they believe of
        this UAV."""
        lim = observation.limits
        ids = observation.ids()
        me = int(ids[k])
        others = np.delete(ids, k) if others is None else others
        others = self.heard(me, others, now)
        centers, velocities, radii = self.reachable(me, others, now, lim.tau, lim.s_max)
        discs = Observation(
            step=observation.step, positions=observation.positions[k:k + 1],
            targets=observation.targets[k:k + 1], obstacle_centers=centers,
            obstacle_radii=radii, obstacle_velocities=velocities,
            obstacle_clearance=np.full(len(radii), lim.d_uav), limits=lim,
            bounds=np.array([[-MAX_MAGNITUDE, MAX_MAGNITUDE]] * observation.dimension))
        return commanded_violation(discs, plan.speeds, plan.headings) <= 0.0

    def _jammed_by(self, observation: Observation, k: int, now: float,
                   others: np.ndarray | None) -> np.ndarray:
        """The ids of the neighbours whose discs (plus d_uav) observed UAV k stands in."""
        lim = observation.limits
        ids = observation.ids()
        others = np.delete(ids, k) if others is None else others
        others = self.heard(int(ids[k]), others, now)
        centers, _, radii = self.reachable(int(ids[k]), others, now, lim.tau, lim.s_max)
        gap = np.linalg.norm(centers - observation.positions[k], axis=1) - radii - lim.d_uav
        return others[gap < 1e-9]

    def broadcast(self, observation: Observation, now: float, velocity: np.ndarray) -> None:
        """Every UAV's messages of this step onto the emulated network, at its send times
        in [now, now + τ) (`send_offsets`); velocity: (N, D) m/s, each one's command."""
        assert self.network is not None
        ids = observation.ids()
        listening = np.zeros(self._size, dtype=bool)
        listening[ids] = True
        for offset in self.send_offsets(now, observation.limits.tau):
            msgs = self.messages(observation, now, velocity, offset)
            everyone = np.zeros((self._size, observation.dimension))
            everyone[ids] = msgs["position"]
            self.network.send(msgs, everyone, listening)

    def send_offsets(self, now: float, tau: float) -> np.ndarray:
        """s after `now`: when the UAVs broadcast within the step (`[comms] rate`; once, at
        its start, without one)."""
        rate = self.comms.rate
        if rate is None:
            return np.zeros(1)
        first, end = np.ceil(now * rate - 1e-9), np.ceil((now + tau) * rate - 1e-9)
        return np.arange(first, end) / rate - now

    def messages(self, observation: Observation, now: float, velocity: np.ndarray,
                 offset: float) -> np.ndarray:
        """The observed UAVs' messages sent `offset` s into the step: where each is then by
        its commanded velocity ((N, D) m/s), and where its step ends; numbered on."""
        assert self._seq is not None
        tau = observation.limits.tau
        ids = observation.ids()
        msgs = np.zeros(len(ids), dtype=message_dtype(observation.dimension))
        msgs["sender"] = ids
        msgs["seq"] = self._seq[ids]
        msgs["stamp"] = now + offset
        msgs["position"] = observation.positions + offset * velocity
        msgs["velocity"] = velocity
        msgs["next"] = observation.positions + tau * velocity
        msgs["until"] = np.maximum(now + tau, self.hold_end[ids])  # a hold: known longer
        if self.opening is not None and now < self.opening.end - 1e-9:  # as agreed
            until = self.opening.word(ids, now)[2]
            msgs["until"] = until
            msgs["next"] = observation.positions + (until - now)[:, None] * velocity
        promised = ((np.linalg.norm(velocity, axis=1) > 1e-9)
                    & (self.hold_end[ids] <= now + tau + 1e-9)
                    & ~np.any(observation.obstacle_velocities != 0.0))  # as `plan_one`
        msgs["bound"] = np.where(promised, bound(observation.limits.s_max), 0.0)
        msgs["target"] = observation.targets
        msgs["peer"] = -1
        if self.swap is not None:
            self.swap.words(ids, msgs)
        self._seq[ids] += 1
        return msgs

    def _record_ages(self, observation: Observation, now: float) -> None:
        """The age of information: now − the stamp of the newest word each UAV has of each
        neighbour within radio range (the pairs that could hear each other)."""
        if now == 0.0 or len(observation.positions) < 2:
            return
        ids = observation.ids()
        rng = self.comms.range
        if np.isinf(rng):
            i, j = np.triu_indices(len(ids), k=1)
        else:
            pairs = cKDTree(observation.positions).query_pairs(rng, output_type="ndarray")
            i, j = pairs[:, 0], pairs[:, 1]
        a, b = ids[i], ids[j]
        self.ages.add(np.concatenate([now - self.stamp[a, b], now - self.stamp[b, a]]))

    def comms_statistics(self) -> dict[str, object]:
        """The run record's `comms` object: the network's configuration and counts, the age
        of information and each UAV's plan time."""
        assert self.network is not None
        net = self.network.statistics().to_dict()
        flight = max(self._steps * self._tau, 1e-12)
        out: dict[str, object] = {"config": self.comms.table(), **net}

        def ms(h: Histogram, q: float) -> float | None:
            value = h.percentile(q)
            return None if value is None else value * 1000.0

        out.update(age_ms_p50=ms(self.ages, 50), age_ms_p99=ms(self.ages, 99),
                   agent_plan_ms_p50=ms(self.plan_times, 50),
                   agent_plan_ms_p99=ms(self.plan_times, 99),
                   swaps=None if self.swap is None else self.swap.swaps,
                   messages_per_uav_s=self.network.sent / (self._size * flight),
                   bytes_per_uav_s=net["bytes_sent"] / (self._size * flight))  # type: ignore[operator]
        return out


def on_board(settings: PlannerSettings) -> PlannerSettings:
    """The `[planner]` settings each UAV's own planner runs: `settings` with `ROOM` more
    of `yield_spacing` (a user's value widened as the default is) and a `yield_spread` of
    `SPREAD` unless the user set one (0, the centralised default, is taken as unset: on
    board the spread is never off)."""
    return apply(settings, {"yield_spacing": value_of(settings, "yield_spacing") + ROOM,
                            "yield_spread": value_of(settings, "yield_spread") or SPREAD})


def _hover(velocity: np.ndarray, message: str) -> Plan:
    """A hover of one UAV, its heading kept (along `velocity`, (D,) m/s, when it moves)."""
    heading = float(portable.arctan2(velocity[1], velocity[0])) if np.any(velocity) else 0.0
    return Plan(levels=np.zeros(1, dtype=np.int64), headings=np.array([heading % (2 * np.pi)]),
                speeds=np.zeros(1), feasible=True, message=message)


def _alone(observation: Observation, k: int) -> Observation:
    """Observed UAV k by itself: what its planner's observer reads where it does not
    plan."""
    return Observation(
        step=observation.step, positions=observation.positions[k:k + 1],
        targets=observation.targets[k:k + 1], obstacle_centers=observation.obstacle_centers,
        obstacle_radii=observation.obstacle_radii,
        obstacle_velocities=observation.obstacle_velocities,
        obstacle_clearance=observation.obstacle_clearance, limits=observation.limits,
        bounds=observation.bounds, uav_ids=observation.ids()[k:k + 1],
        velocities=None if observation.velocities is None
        else observation.velocities[k:k + 1])


def _settled(observation: Observation, k: int) -> bool:
    """Whether observed UAV k is within its smallest step (τ · the slowest non-zero speed
    level) of its target."""
    return bool(np.linalg.norm(observation.positions[k] - observation.targets[k])
                <= _smallest_step(observation))


def _smallest_step(observation: Observation) -> float:
    """m: a UAV's smallest step, τ · the slowest non-zero speed level."""
    lim = observation.limits
    return lim.tau * min(v for v in lim.speed_levels if v > 0.0)


def _clear_of_neighbours(own: Observation, plan: Plan, world_obstacles: int) -> bool:
    """Whether `plan` keeps the UAV of `own` d_uav clear of every neighbour's disc (the
    obstacles of `own` after the first `world_obstacles`), whatever else it violates."""
    discs = Observation(
        step=own.step, positions=own.positions, targets=own.targets,
        obstacle_centers=own.obstacle_centers[world_obstacles:],
        obstacle_radii=own.obstacle_radii[world_obstacles:],
        obstacle_velocities=own.obstacle_velocities[world_obstacles:],
        obstacle_clearance=own.obstacle_clearance[world_obstacles:], limits=own.limits,
        bounds=np.array([[-MAX_MAGNITUDE, MAX_MAGNITUDE]] * own.dimension))
    return commanded_violation(discs, plan.speeds, plan.headings) <= 0.0
