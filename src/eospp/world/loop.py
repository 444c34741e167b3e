"""The closed loop of paper Fig. 1: observe, plan, execute with wind, record.

The planner predicts with eq. (1); the world executes eq. (2), adding the unobserved wind,
through its plant (`eospp.world.plants`: eq. (2) itself, with the `[dynamics]` acceleration
limits when given, or simulated quadrotors). Every executed motion is checked for collisions
over the whole step (`eospp.world.checks`: swept; a physics plant's sampled path segment by
segment), and the run ends on success, collision or after `max_steps`. A show sequence
(`[[swarm.waypoints]]`) flies its formations one after the other: on arrival at one and
after its hold, the targets of the next are assigned afresh; the run succeeds at the end of
the last.

A mixed swarm (`[[swarm.classes]]`) is judged pair by pair: pair (i, j) must keep
`required_separation(r_i, r_j)`. Its recorded separations are then in the default class's
metres, d_ij · d_uav / required_separation(r_i, r_j), so that "below d_uav" stays a
violation and "below collision_distance" a collision for every pair (for one class the
factor is 1 and nothing is scaled).

In 3D (a workspace of three rows) positions, velocities, the wind and the sphere obstacles
have three columns, a plan's elevations set the vertical component (a 2D plan flies level),
and the static vertical cylinders (buildings) are checked over the step as the spheres are:
the executed clearance is the distance to the nearer of the two kinds' boundaries.

`World` is that loop stepped by hand (one run's state: `observe()`, then `step(plan)`);
`simulate` drives it with a planner, and the Gymnasium/PettingZoo environments
(`eospp.env`) drive it with a policy's actions: one world model for both.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from eospp.geometry.distance import cylinder_distance
from eospp.geometry.heading import level_elevations
from eospp.observation import Limits, Observation, Plan, required_separation
from eospp.optimizers.budget import Budget
from eospp.planners.base import Planner
from eospp.planners.hold import HOLD_SPEED
from eospp.problem.assignment import AssignmentRule, assign, assign_targets, travel_times
from eospp.scenario import Instance, Scenario
from eospp.world.checks import DENSE_CHECK_UP_TO as DENSE_CHECK_UP_TO
from eospp.world.checks import Cylinders, executed_checks
from eospp.world.checks import _obstacle_gaps as _obstacle_gaps
from eospp.world.checks import executed_clearance as executed_clearance
from eospp.world.checks import executed_separation as executed_separation
from eospp.world.checks import executed_separations as executed_separations
from eospp.world.plants import Plant, make_plant
from eospp.world.record import Outcome, RunResult, StepRecord, foreign_fields
from eospp.world.registry import lookup, make_planner

SPEED_TOLERANCE = 1e-6  # relative: a mixed swarm's commanded speed may exceed its UAV's top
# speed by this much (a QP solver's tolerance) before the plan is refused

AssignRule = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(positions (N, D) m, target points (K, D) m) -> (N,) int target index of each UAV."""



@dataclass(frozen=True, eq=False)
class StepOutcome:
    """What one executed step did. N UAVs of the start formation."""

    record: StepRecord  # the step's row of the run record (`RunResult` frame and step fields)
    separation: np.ndarray  # (N,) float, m, each UAV's min distance to another, swept
    clearance: np.ndarray  # (N,) float, m, each UAV's min distance to an obstacle boundary,
    # swept (inf: no obstacle)
    outcome: Outcome | None  # how the run ended at this step; None: it goes on
    collision: str = ""  # what collided, when outcome is "collision"

    @property
    def done(self) -> bool:
        return self.outcome is not None


class World:
    """One run of an `Instance`, stepped by hand: the state of paper Fig. 1's loop.

    `observe()` is O(t) as the planner sees it (faults applied, drawn from `rng` once per
    step, however often it is asked); `step(plan)` executes the plan with eq. (2), checks the
    executed motion and ends the run on collision, success or `max_steps`. Dropouts of a
    step take effect as it begins (reassigning the targets of the UAVs still flying); a UAV
    that dropped out hovers for good. `assign` is the planner's assignment rule, used under
    the scenario's default `[swarm] assignment = "auto"` (the planner's choice; the model's
    Hungarian unless the planner has its own), at the start, on dropouts and at each leg;
    there, with `planner_assigns` (`simulate` sets it; the environments do not), a plan may
    also re-assign online (`Plan.assignment`, a permutation of the observed targets, checked
    here and recorded). An explicit rule wins for every planner.
    """

    def __init__(self, instance: Instance, rng: np.random.Generator | None = None,
                 assign: AssignRule = assign_targets, plant: Plant | None = None, *,
                 planner_assigns: bool = False) -> None:
        sc = instance.scenario
        self.instance = instance
        self.rng = rng if rng is not None else np.random.default_rng()
        self._assign_rule = assign
        # a mixed swarm's radii (N,) m and top speeds (N,) m/s (None for one class)
        self._radii = sc.uav_radii() if sc.classes else None
        self._top_speed = sc.speed_table().max(axis=1) if sc.classes else None
        # and, in 3D, their limits on |v_z| (N,) m/s (None: one class, or no limit, as in
        # every 2D scenario: `scenario.rules`)
        self._climb = sc.vertical_speeds() if sc.classes else None
        self._planner_assigns = planner_assigns and sc.assignment == AssignmentRule.AUTO
        self.plant = plant if plant is not None else make_plant(instance)
        self.limits = self.plant.planning_limits(sc.limits)  # what the planner plans with
        n, dims = instance.start.shape
        self.dimension = dims  # 2 or 3
        self.cylinders = Cylinders.of(instance)
        self._dropouts: dict[int, list[int]] = {}
        for d in sc.faults.dropouts:
            self._dropouts.setdefault(d.step, []).append(d.uav)
        self.step_index = 0
        self.positions = instance.start.copy()  # (N, D) float, m, executed
        self.velocities = np.zeros((n, dims))  # (N, D) float, m/s, executed over the last step
        self.flown = np.zeros((n, dims))  # (N, D) float, m/s, the plant's velocity (without the
        # wind) after the last step: what the planner observes
        self.active = np.ones(n, dtype=bool)  # (N,) bool, still flying
        self.leg = 0  # the leg of the show sequence being flown (0 without waypoints)
        self._held: int | None = None  # steps since the leg's formation was reached
        self.assignment = self._assign(self.active)  # (N,) int, target index (−1: dropped)
        self.outcome: Outcome | None = None
        self.collision = ""
        self.initial = {"positions": self.positions.copy(),
                        "obstacle_centers": instance.obstacles_at(0),
                        "assignment": self.assignment.copy(), "active": self.active.copy()}
        self._observation: Observation | None = None
        self._begin_step()

    @property
    def done(self) -> bool:
        return self.outcome is not None

    @property
    def holding(self) -> bool:
        """Whether the step now beginning is flown in a hold: the leg's formation was
        reached and the leg holds it for some steps."""
        return self._held is not None and self.instance.hold_steps[self.leg] > 0

    def _settles(self) -> bool:
        """Whether the leg now flown is held once reached, and not yet."""
        return self._held is None and self.instance.hold_steps[self.leg] > 0

    def assigned_targets(self) -> np.ndarray:
        """(N, D) float, m: each UAV's assigned target (a dropped-out UAV: its own position)."""
        targets = self.instance.targets[np.maximum(self.assignment, 0)]
        return np.where(self.active[:, None], targets, self.positions)

    def observe(self) -> Observation:
        """O(t) and the swarm state as the planner sees them at the current step (after the
        run's end: the final state). Needs a UAV still flying (else ValueError)."""
        if self._observation is None:
            step = self.step_index
            self._observation = _observe(self.instance, step, self.positions, self.active,
                                         self.assignment, self.instance.obstacles_at(step),
                                         self.rng, self.limits, self.flown,
                                         reassign=self._planner_assigns
                                         and not self.instance.leg_fixed(self.leg),
                                         holding=self.holding,
                                         settle=self._settles())
        return self._observation

    def step(self, plan: Plan, plan_time: float = 0.0) -> StepOutcome:
        """Execute `plan` (for the UAVs still flying, in `observe().uav_ids` order) for one
        step of eq. (2); plan_time: s, recorded as the step's planning wall time."""
        if self.done:
            raise RuntimeError("the run has ended: reset the world to fly again")
        instance, run, step = self.instance, self.instance.scenario.run, self.step_index
        lim = instance.scenario.limits
        n, active, pos = len(self.positions), self.active, self.positions
        if self._top_speed is not None:
            self._check_speeds(plan)
        if plan.assignment is not None:
            self._reassign(plan.assignment)
        commanded = np.zeros((n, self.dimension))
        commanded[active] = plan.velocities_in(self.dimension)  # dropped-out UAVs hover
        wind = instance.wind_at(step)
        motion = self.plant.step(step, pos, self.flown, commanded, wind, active)  # eq. (2)
        new_pos = motion.positions
        centers, new_centers = instance.obstacles_at(step), instance.obstacles_at(step + 1)

        radii, cyl = instance.obstacle_radii, self.cylinders
        horizon = 2.0 * (lim.d_uav if self._radii is None
                         else float(required_separation(*(2 * [self._radii.max()]))))
        classes: dict[str, Any] = {"uav_radii": self._radii, "unit": lim.d_uav}
        separation, gap = executed_checks(pos, new_pos, motion.path, centers, new_centers,
                                          radii, horizon, cyl, **classes)
        sep = float(separation.min(initial=np.inf))
        if gap is not None:
            cu, co = map(int, np.unravel_index(int(np.argmin(gap)), gap.shape))
            clear, clearance = float(gap[cu, co]), gap.min(axis=1)
        else:
            clear, cu, co, clearance = float("inf"), -1, -1, np.full(n, np.inf)
        tracking = float(np.linalg.norm(motion.setpoints - motion.velocities, axis=1)[active]
                         .max(initial=0.0))
        sep_short = clear_short = 0.0
        if motion.path is not None:  # how far the flown path dips below the straight line
            straight = pos + lim.tau * np.where(active[:, None], motion.setpoints + wind, 0.0)
            s0, g0 = executed_checks(pos, straight, None, centers, new_centers, radii, horizon,
                                     cyl, **classes)
            sep_short = max(float(s0.min(initial=np.inf)) - sep, 0.0) if np.isfinite(sep) \
                else 0.0
            clear_short = max(float(g0.min(initial=np.inf)) - clear, 0.0) \
                if g0 is not None and np.isfinite(clear) else 0.0
        levels = np.full(n, -1)
        levels[active] = plan.levels
        headings = np.full(n, np.nan)
        headings[active] = plan.headings
        flown = level_elevations(plan.elevations, int(active.sum()), self.dimension)
        elevations = None  # a 2D world records none
        if flown is not None:
            elevations = np.full(n, np.nan)
            elevations[active] = flown

        self.positions, self.velocities, self.flown = new_pos, motion.velocities, motion.flown
        goal = np.where(active, np.linalg.norm(new_pos - instance.targets[self.assignment],
                                               axis=1), 0.0)
        record = StepRecord(
            levels=levels, headings=headings, wind=wind, sum_distance=float(goal.sum()),
            generations=plan.generations, evaluations=plan.evaluations,
            plan_time=plan_time, feasible=plan.feasible, min_separation=sep,
            min_clearance=clear, positions=new_pos.copy(), obstacle_centers=new_centers,
            assignment=self.assignment.copy(), active=active.copy(), leg=self.leg,
            holding=self.holding,
            tracking_error=tracking, separation_shortfall=sep_short,
            clearance_shortfall=clear_short, elevations=elevations)

        if sep < run.collision_distance:
            self.outcome = Outcome.COLLISION
            self.collision = (f"two UAVs came {sep:.3f} m apart at step {step}"
                              if self._radii is None else
                              f"two UAVs came within {sep / lim.d_uav:.3f} of their "
                              f"separation at step {step}")
        elif clear < 0.0:
            self.outcome = Outcome.COLLISION
            what = f"obstacle {co}" if co < len(radii) else f"cylinder {co - len(radii)}"
            self.collision = f"UAV {cu} entered {what} at step {step}"
        else:
            arrived = bool(np.all(goal[active] <= run.arrival_tolerance))
            if arrived and self._settles() and self.limits.dynamics is not None \
                    and self.plant.name == "kinematic":
                # a hold under acceleration limits begins at rest (planners.hold); a
                # physics plant's measured velocity never settles that low, so there the
                # hold begins on arrival, as without limits
                flown = np.linalg.norm(self.flown[active], axis=1)
                arrived = bool(np.all(flown <= HOLD_SPEED))
            self._arrive(arrived)
        self.step_index = step + 1
        self._observation = None
        if self.outcome is None:
            self._begin_step()
        return StepOutcome(record=record, separation=separation, clearance=clearance,
                           outcome=self.outcome, collision=self.collision)

    def _check_speeds(self, plan: Plan) -> None:
        """A mixed swarm: every commanded speed within its UAV's top speed and, in 3D, every
        vertical speed within its class's max_vertical_speed (ValueError)."""
        assert self._top_speed is not None  # a mixed swarm only
        top = self._top_speed[self.active]
        speeds = np.asarray(plan.speeds, dtype=float)
        if speeds.shape != top.shape:
            raise ValueError(f"plan.speeds: {speeds.shape[0]} speeds for {len(top)} UAVs")
        over = np.flatnonzero(speeds > top * (1.0 + SPEED_TOLERANCE))
        if len(over):
            k = int(over[0])
            uav = int(np.flatnonzero(self.active)[k])
            raise ValueError(f"plan.speeds: UAV {uav} commands {speeds[k]:g} m/s, above its "
                             f"class's top speed {top[k]:g} m/s")
        if self._climb is None:
            return
        climb = self._climb[self.active]
        vertical = np.abs(plan.velocities_in(3)[:, 2])
        over = np.flatnonzero(vertical > climb * (1.0 + SPEED_TOLERANCE))
        if len(over):
            k = int(over[0])
            uav = int(np.flatnonzero(self.active)[k])
            raise ValueError(f"plan.elevations: UAV {uav} climbs or sinks at "
                             f"{vertical[k]:g} m/s, above its class's max_vertical_speed "
                             f"{climb[k]:g} m/s")

    def _arrive(self, arrived: bool) -> None:
        """Count the hold once the leg's formation is reached; after it, success on the last
        leg, else the next leg's targets assigned from where the swarm is."""
        if self._held is not None:
            self._held += 1
        elif arrived:
            self._held = 0
        if self._held is None or self._held < self.instance.hold_steps[self.leg]:
            return
        if self.leg + 1 >= self.instance.legs:
            self.outcome = Outcome.SUCCESS
            return
        self.leg += 1
        self._held = None
        self.assignment = np.full(len(self.active), -1)
        self.assignment[self.active] = self._assign(self.active)

    def close(self) -> None:
        """Release the plant (a physics client); the world can no longer step."""
        self.plant.close()

    def _begin_step(self) -> None:
        """Dropouts of the step now beginning; the run times out at `max_steps`, or when
        every UAV has dropped out (nothing left to fly)."""
        step = self.step_index
        if step >= self.instance.scenario.run.max_steps:
            self.outcome = Outcome.TIMEOUT
            return
        if step in self._dropouts:
            self.active = self.active.copy()
            self.active[self._dropouts[step]] = False
            self.assignment = np.full(len(self.active), -1)
            if self.active.any():
                self.assignment[self.active] = self._assign(self.active)
        if not self.active.any():
            self.outcome = Outcome.TIMEOUT

    def _reassign(self, order: np.ndarray) -> None:
        """A plan's new assignment: observed UAV i takes the target of observed UAV
        order[i]; only under "auto" and only a permutation of the UAVs still flying."""
        order = np.asarray(order)
        flying = np.flatnonzero(self.active)
        if not self._planner_assigns:
            raise ValueError("plan.assignment: this world takes no planner's assignment "
                             "(the scenario's [swarm] assignment is "
                             f"{str(self.instance.scenario.assignment)!r})")
        if self.instance.leg_fixed(self.leg):
            raise ValueError("plan.assignment: the landing back on the homes is flown by "
                             "index (each drone to the home it took off from), not assigned")
        if (order.shape != flying.shape or not np.issubdtype(order.dtype, np.integer)
                or not np.array_equal(np.sort(order), np.arange(len(flying)))):
            raise ValueError(f"plan.assignment: must be a permutation of 0..{len(flying) - 1}"
                             " (one per UAV still flying)")
        self.assignment = self.assignment.copy()
        self.assignment[flying] = self.assignment[flying][order]

    def _assign(self, active: np.ndarray) -> np.ndarray:
        """Target index of each active UAV among the current leg's target points, by the
        scenario's `[swarm] assignment` rule: "fixed" by index; under its default "auto" the
        planner's own rule (the model's Hungarian unless it has one)."""
        rule = self.instance.scenario.assignment
        first = self.instance.leg_starts[self.leg]  # the leg's rows of the target points
        if rule == AssignmentRule.FIXED or self.instance.leg_fixed(self.leg):
            return first + np.flatnonzero(active)
        targets = self.instance.leg_targets(self.leg)
        if self._top_speed is not None:  # a mixed swarm: time at each UAV's top speed
            time = travel_times(self.positions[active], targets, self._top_speed[active],
                                None if self._climb is None else self._climb[active])
            by_time = AssignmentRule.HUNGARIAN if rule == AssignmentRule.AUTO else rule
            chosen = assign(by_time, self.positions[active], targets, cost=time)
            return chosen if first == 0 else first + chosen
        if rule == AssignmentRule.AUTO:
            chosen = self._assign_rule(self.positions[active], targets)
        else:
            chosen = assign(rule, self.positions[active], targets)
        return chosen if first == 0 else first + chosen


def simulate(instance: Instance, planner: Planner, *, rng: np.random.Generator | None = None,
             seed: int | None = None, on_step: Callable[[StepOutcome], None] | None = None,
             name: str | None = None) -> RunResult:
    """Fly one run of `instance` with `planner`; `rng` drives the observation faults;
    `on_step` is called with every completed step (a progress line, say). The instance's
    scenario is checked first (`Scenario.validate`: a ValueError names the field). The
    record names the planner by its `name` attribute (the eospp presets say theirs:
    `eospp-guided`, ...), else `name` (the registry's name it was built by), else its class.

    A KeyboardInterrupt ends the run early with outcome "interrupted" and everything
    recorded up to the last completed step.
    """
    instance.scenario.validate()
    return fly(instance, planner, rng=rng, seed=seed, on_step=on_step, name=name)


def fly(instance: Instance, planner: Planner, *, rng: np.random.Generator | None,
        seed: int | None, on_step: Callable[[StepOutcome], None] | None,
        name: str | None = None, label: str | None = None) -> RunResult:
    """`simulate` of an instance whose scenario is valid; the record names the planner
    `label`, else its `name` attribute, else `name`. The one step loop: the process flight
    (`eospp.world.processes`) runs it too, its agent processes standing in for the planner.

    Beside `plan`, a planner may have `assign` (the world's assignment rule), `prepare`
    (called with the first observation before the first step, e.g. to load or to wait for
    what it plans with), `comms_statistics` and `escalation_statistics` (their objects go
    into the record)."""
    world = World(instance, rng, assign=getattr(planner, "assign", assign_targets),
                  planner_assigns=True)
    # One record per completed step, appended in a single call: a Ctrl-C between two steps
    # or in the middle of one leaves a consistent record of the completed steps.
    records: list[StepRecord] = []
    prepare = getattr(planner, "prepare", None)  # optional: loading before the first step
    try:
        if prepare is not None and not world.done:
            prepare(world.observe())
        while not world.done:
            obs = world.observe()
            t0 = time.perf_counter()
            plan = planner.plan(obs)
            elapsed = time.perf_counter() - t0
            done = world.step(plan, plan_time=elapsed)
            records.append(done.record)
            if on_step is not None:
                on_step(done)
        outcome = world.outcome
    except KeyboardInterrupt:
        outcome = Outcome.INTERRUPTED
    finally:
        world.close()
    label = label or getattr(planner, "name", None) or name or type(planner).__name__
    statistics = getattr(planner, "comms_statistics", None)
    comms = json.dumps(statistics()) if callable(statistics) and records else None
    counted = getattr(planner, "escalation_statistics", None)
    escalation = json.dumps(counted()) if callable(counted) and records else None
    return run_result(world, records, planner=label, seed=seed, outcome=outcome, comms=comms,
                      escalation=escalation)


def run_result(world: World, records: list[StepRecord], planner: str, seed: int | None,
               outcome: Outcome | None = None, comms: str | None = None,
               escalation: str | None = None) -> RunResult:
    """The run record of `world` from its completed steps' records (outcome: the world's
    unless given, e.g. "interrupted")."""
    instance = world.instance
    sc = instance.scenario
    lim, (n, d) = sc.limits, instance.start.shape
    outcome = outcome or world.outcome or Outcome.INTERRUPTED
    shapes: dict[str, tuple[int, ...]] = {"levels": (n,), "headings": (n,), "wind": (d,),
                                          "elevations": (n,)}
    # The record's schema differs by dimension (each field's `dimension`): a 3D one adds
    # the elevations, the buildings and the vertical limits, a 2D one the height it flies at.
    absent = foreign_fields(d)
    by_dimension = {name: value for name, value in {
        "cylinder_centers": instance.cylinder_centers,
        "cylinder_radii": instance.cylinder_radii, "cylinder_z": instance.cylinder_z,
        "max_vertical_speed": lim.max_vertical_speed, "vertical_speeds": world._climb,
        "altitude": sc.plant.altitude}.items()
        if name not in absent}
    return RunResult.from_steps(
        world.initial, records, shapes=shapes, absent=absent,
        **by_dimension,
        scenario=sc.name,
        planner=planner,
        seed=seed,
        outcome=outcome,
        tau=lim.tau,
        obstacle_radii=instance.obstacle_radii,
        target_points=instance.targets,
        bounds=np.asarray(sc.bounds, dtype=float),
        wind_onset=instance.wind_onset,
        collision=world.collision if outcome == Outcome.COLLISION else "",
        d_uav=lim.d_uav,
        d_obs=lim.d_obs,
        s_max=lim.s_max if not sc.classes else float(sc.speed_table().max()),
        top_speeds=world._top_speed,
        uav_radii=world._radii,
        arrival_tolerance=sc.run.arrival_tolerance,
        assignment_rule=str(sc.assignment),
        plant=world.plant.name,
        max_acceleration=(None if world.limits.dynamics is None
                          else world.limits.dynamics.max_acceleration),
        comms=comms,
        escalation=escalation,
    )


def _observe(instance: Instance, step: int, pos: np.ndarray, active: np.ndarray,
             assignment: np.ndarray, centers: np.ndarray, rng: np.random.Generator,
             limits: Limits | None = None, flown: np.ndarray | None = None, *,
             reassign: bool = False, holding: bool = False, settle: bool = False
             ) -> Observation:
    """O(t) and the swarm state as the planner sees them (faults applied), with the limits
    the plant has the planner plan with (the scenario's when None), each UAV's flown
    velocity ((N, D) m/s, zeros when None) and whether the planner may re-assign. In 3D the
    static cylinders ride along (kept clear by limits.d_obs), hidden beyond the sensing
    range as the spheres are."""
    sc = instance.scenario
    faults = sc.faults
    limits = sc.limits if limits is None else limits
    flown = np.zeros_like(pos) if flown is None else flown
    seen = pos[active]
    if faults.position_noise > 0.0:
        seen = seen + rng.normal(0.0, faults.position_noise, size=seen.shape)
    radii = instance.obstacle_radii
    velocities = instance.obstacle_velocities
    clearance = np.full(len(radii), limits.d_obs)
    if faults.sensing_range is not None and len(radii):
        gap = np.linalg.norm(pos[active][:, None, :] - centers[None, :, :], axis=2) - radii
        visible = (gap <= faults.sensing_range).any(axis=0)
        centers, radii = centers[visible], radii[visible]
        velocities, clearance = velocities[visible], clearance[visible]
    cylinders = Cylinders.of(instance)  # buildings: none in a 2D instance (empty arrays)
    if faults.sensing_range is not None and len(cylinders):
        axis = np.column_stack([cylinders.centers, np.zeros(len(cylinders))])
        gap = cylinder_distance(pos[active][:, None, :] - axis[None, :, :], cylinders.radii,
                                cylinders.z[:, 0], cylinders.z[:, 1])
        seen_cyl = (gap <= faults.sensing_range).any(axis=0)
        cylinders = Cylinders(cylinders.centers[seen_cyl], cylinders.radii[seen_cyl],
                              cylinders.z[seen_cyl])
    hovering = pos[~active]
    mixed = class_fields(sc, active, limits)
    if len(hovering):
        centers = np.vstack([centers, hovering])
        radii = np.concatenate([radii, np.zeros(len(hovering))])
        velocities = np.vstack([velocities, np.zeros(hovering.shape)])
        if mixed:  # the separation of the widest UAV still flying from the hovering one
            keep = required_separation(sc.uav_radii()[~active],
                                       float(mixed["uav_radii"].max()))
        else:
            keep = np.full(len(hovering), limits.d_uav)
        clearance = np.concatenate([clearance, keep])
    return Observation(
        step=step,
        positions=seen,
        targets=instance.targets[assignment[active]],
        obstacle_centers=centers,
        obstacle_radii=radii,
        obstacle_velocities=velocities,
        obstacle_clearance=clearance,
        limits=limits,
        bounds=np.asarray(sc.bounds, dtype=float),
        uav_ids=np.flatnonzero(active),
        velocities=flown[active],
        cylinder_centers=cylinders.centers,
        cylinder_radii=cylinders.radii,
        cylinder_z=cylinders.z,
        **mixed,
        reassign=reassign,
        holding=holding,
        settle=settle,
    )


def class_fields(scenario: Scenario, active: np.ndarray, limits: Limits) -> dict:
    """A mixed swarm's Observation fields for the UAVs still flying: `uav_radii` (plus
    half the plant's separation margin each, as d_uav gets it whole) and
    `uav_speed_levels` (N, L_max), and in 3D `uav_vertical_speeds` (N,) when a class has
    a limit; none for a single class."""
    if not scenario.classes:
        return {}
    margin = 0.5 * (limits.d_uav - scenario.limits.d_uav)
    fields = {"uav_radii": scenario.uav_radii()[active] + margin,
              "uav_speed_levels": scenario.speed_table()[active]}
    climb = scenario.vertical_speeds()
    if climb is not None:  # 3D only (`scenario.rules`)
        fields["uav_vertical_speeds"] = climb[active]
    return fields


def run(scenario: Scenario, planner: str = "eospp", seed: int = 0,
        budget: Budget | None = None, on_step: Callable[[StepOutcome], None] | None = None
        ) -> RunResult:
    """One run by name: the world, the planner and the faults each get their own stream
    spawned from `seed`, so the same seed gives the same world for every planner. An
    offline scenario (`[run] offline`) plans with its preset's counted stopping rule
    (`eospp.planners.settings.offline_budget`) and refuses a time budget. A 3D
    scenario or a mixed swarm needs a planner that flies it (`make_planner` raises
    `NotApplicable` otherwise). The scenario is checked first (`Scenario.validate`: a
    ValueError names the field)."""
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario: must be an eospp Scenario, got {type(scenario).__name__}")
    scenario.validate()
    if scenario.run.offline and budget is not None and budget.seconds is not None:
        raise ValueError("budget: an offline scenario ([run] offline) plans each step to a "
                         f"counted stopping rule, not {budget.seconds:g} s of clock")
    world_ss, planner_ss, fault_ss = np.random.SeedSequence(seed).spawn(3)
    instance = scenario.instantiate(np.random.default_rng(world_ss))
    p = make_planner(planner, scenario, np.random.default_rng(planner_ss), budget)
    variant = lookup(planner).variant is not None  # recorded by the name it was asked by
    return fly(instance, p, rng=np.random.default_rng(fault_ss), seed=seed, on_step=on_step,
                name=planner, label=planner if variant else None)
