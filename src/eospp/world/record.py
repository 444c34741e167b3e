"""The run record: one schema for what the simulator records, what `trajectory.npz` holds
and what `load_result` reads back.

`RunResult` is a frozen dataclass whose fields say, in their metadata, what they are: a
*frame* array has one row per state (T + 1: the start and after every step), a *step* array
one row per executed step (T), a *fixed* array does not change over the run, and a
*scalar* is one value. The simulator appends one `StepRecord` per completed step and
`RunResult.from_steps` builds the arrays from the records by those kinds; storage writes and
reads every field by the same list, so a new field is added in one place.

D = 2 or 3 columns: a 3D run (a workspace of three rows) records positions, obstacle
centres, wind, target points and bounds with three, each step's commanded `elevations`,
the static cylinders (`cylinder_centers`, `cylinder_radii`, `cylinder_z`) and the vertical
speed limits (the swarm's and, in a mixed swarm, each UAV's); a 2D run the altitude it flies
at. A field's `dimension` (metadata) says which records hold it; the other dimension's hold
None (`foreign_fields`), so a 2D record's trajectory.npz has no 3D key and a 3D one no
altitude.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np


class Outcome(StrEnum):
    """How a run ended (docs/model.md, A run); `interrupted` when a signal stopped it early."""

    SUCCESS = "success"
    COLLISION = "collision"
    TIMEOUT = "timeout"
    INTERRUPTED = "interrupted"


class Kind(StrEnum):
    FRAME = "frame"  # (T + 1, ...): the start, then the state after each step
    STEP = "step"  # (T, ...): one row per executed step
    FIXED = "fixed"  # an array that does not change during the run
    SCALAR = "scalar"  # one value (None stored as the field's `none` sentinel)


def _frame(dtype: Any) -> Any:
    return field(metadata={"kind": Kind.FRAME, "dtype": dtype})


def _step(dtype: Any, optional: bool = False, dimension: int | None = None) -> Any:
    """A step array; `optional`: absent (None) in records written before it existed;
    `dimension`: held by records of that dimension only (None in the other's)."""
    meta = {"kind": Kind.STEP, "dtype": dtype, "dimension": dimension}
    if optional:
        return field(default=None, metadata=meta)
    return field(metadata=meta)


def _fixed(dtype: Any, optional: bool = False, dimension: int | None = None) -> Any:
    """A fixed array; `optional`: absent (None) in records that have no use for it;
    `dimension`: as in `_step`."""
    meta = {"kind": Kind.FIXED, "dtype": dtype, "dimension": dimension}
    if optional:
        return field(default=None, metadata=meta)
    return field(metadata=meta)


def _scalar(type_: type, default: Any = dataclasses.MISSING, none: Any = None,
            optional: bool = False, dimension: int | None = None) -> Any:
    """A scalar; `optional`: left out of the file when None (a 3D-only value);
    `dimension`: as in `_step`."""
    return field(default=default, metadata={"kind": Kind.SCALAR, "type": type_, "none": none,
                                            "optional": optional, "dimension": dimension})


class StepRecord:
    """What one completed step adds to the record: each `RunResult` frame and step field,
    by name (attributes set from keyword arguments; `STEP_FIELDS` lists them)."""

    __slots__ = ("_values",)

    def __init__(self, **values: Any) -> None:
        missing = set(STEP_FIELDS) - set(values)
        unknown = set(values) - set(STEP_FIELDS)
        if missing or unknown:
            raise TypeError(f"StepRecord: missing {sorted(missing)}, unknown {sorted(unknown)}")
        self._values = values

    def __getitem__(self, name: str) -> Any:
        return self._values[name]


@dataclass(frozen=True, eq=False)
class RunResult:
    """Everything one run recorded. T = steps executed, N UAVs, M obstacles (discs in 2D,
    spheres in 3D), C cylinders (3D), D = 2 or 3 columns."""

    scenario: str = _scalar(str)
    planner: str = _scalar(str)
    seed: int | None = _scalar(int, none=-1)
    outcome: Outcome = _scalar(Outcome)
    tau: float = _scalar(float)  # s
    # frames: the start, then the state after each step
    positions: np.ndarray = _frame(float)  # (T+1, N, D) float, m, executed
    obstacle_centers: np.ndarray = _frame(float)  # (T+1, M, D) float, m
    assignment: np.ndarray = _frame(np.int64)  # (T+1, N) int, target index (−1: dropped out)
    active: np.ndarray = _frame(bool)  # (T+1, N) bool, still flying
    # steps
    levels: np.ndarray = _step(np.int64)  # (T, N) int, commanded speed levels (−1: inactive)
    headings: np.ndarray = _step(float)  # (T, N) float, rad (NaN: inactive)
    wind: np.ndarray = _step(float)  # (T, D) float, m/s, executed wind
    sum_distance: np.ndarray = _step(float)  # (T,) float, m, after each step (Figs. 3-4)
    generations: np.ndarray = _step(np.int64)  # (T,) int
    evaluations: np.ndarray = _step(np.int64)  # (T,) int
    plan_time: np.ndarray = _step(float)  # (T,) float, s, wall time of each plan() call
    feasible: np.ndarray = _step(bool)  # (T,) bool
    min_separation: np.ndarray = _step(float)  # (T,) float, m, over the executed motion
    min_clearance: np.ndarray = _step(float)  # (T,) float, m, to obstacle boundaries (inf:
    # no obstacle)
    # fixed
    obstacle_radii: np.ndarray = _fixed(float)  # (M,) float, m
    target_points: np.ndarray = _fixed(float)  # (K·N, D) float, m, the target formation(s)
    bounds: np.ndarray = _fixed(float)  # (D, 2) float, m, the workspace
    # scalars with defaults
    wind_onset: int | None = _scalar(int, None, none=-1)
    collision: str = _scalar(str, "")  # what collided, when outcome is "collision"
    d_uav: float = _scalar(float, 1.5)  # m
    d_obs: float = _scalar(float, 1.0)  # m
    s_max: float = _scalar(float, 2.0)  # m/s
    arrival_tolerance: float = _scalar(float, 0.25)  # m
    assignment_rule: str = _scalar(str, "hungarian")  # the scenario's [swarm] assignment
    # the plant, its acceleration limit, show legs (optional in older records)
    plant: str = _scalar(str, "kinematic")  # what flew the commands ("kinematic", "pyflyt")
    max_acceleration: float | None = _scalar(float, None, none=-1.0)  # m/s², None: no limit
    leg: np.ndarray | None = _step(np.int64, optional=True)  # (T,) int, the leg of the show
    # sequence each step flew (0 without waypoints); leg k's targets are target_points rows
    holding: np.ndarray | None = _step(bool, optional=True)  # (T,) bool, the step is flown in
    # a hold of its leg's formation (a show's `hold`; all False without holds)
    tracking_error: np.ndarray | None = _step(float, optional=True)  # (T,) float, m/s, max
    # over the UAVs flying of |velocity set-point − flown velocity (displacement / τ)|; on the
    # kinematic plant this is the wind (eq. 2)
    separation_shortfall: np.ndarray | None = _step(float, optional=True)  # (T,) float, m,
    # how far the flown motion's min separation fell below that of the straight-line motion
    # eq. (2) gives for the same set-points (0 on the kinematic plant)
    clearance_shortfall: np.ndarray | None = _step(float, optional=True)  # (T,) float, m, the
    # same for the min clearance
    # a mixed swarm (min_separation is then in the default class's metres,
    # d_ij · d_uav / required separation of the pair: see eospp.world.loop)
    top_speeds: np.ndarray | None = _fixed(float, optional=True)  # (N,) float, m/s, each
    # UAV's top speed (None: s_max for every UAV)
    uav_radii: np.ndarray | None = _fixed(float, optional=True)  # (N,) float, m (None: d_uav
    # / 2 for every UAV)
    # 3D records only (None in 2D)
    vertical_speeds: np.ndarray | None = _fixed(float, optional=True, dimension=3)  # (N,)
    # float, m/s, a 3D mixed swarm: each UAV's limit on |v_z| (None: max_vertical_speed for
    # every UAV)
    elevations: np.ndarray | None = _step(float, optional=True, dimension=3)  # (T, N) float,
    # rad, commanded elevation φ (0: a level command; NaN: inactive)
    cylinder_centers: np.ndarray | None = _fixed(float, optional=True, dimension=3)  # (C, 2)
    # float, m, the axes of the static vertical cylinders
    cylinder_radii: np.ndarray | None = _fixed(float, optional=True, dimension=3)  # (C,) m
    cylinder_z: np.ndarray | None = _fixed(float, optional=True, dimension=3)  # (C, 2) float,
    # m, [bottom, top]
    max_vertical_speed: float | None = _scalar(float, None, none=-1.0, optional=True,
                                               dimension=3)  # m/s, the scenario's limit on
    # |v_z| (None: none)
    # 2D records only (None in 3D)
    altitude: float | None = _scalar(float, None, none=-1.0, optional=True,
                                     dimension=2)  # m, the height a 2D run flies at
    # (`[plant] altitude`; None: a 3D run, whose z is its own, or an older record)
    comms: str | None = _scalar(str, None, none="", optional=True)  # a decentralised run:
    # the network's statistics as a JSON object (None: planned centrally)
    escalation: str | None = _scalar(str, None, none="", optional=True)  # the default
    # planner's stalls and escalations as a JSON object (None: another planner)

    @property
    def steps(self) -> int:
        return len(self.levels)

    @property
    def dimension(self) -> int:
        """2 or 3: the workspace's dimension (the rows of `bounds`)."""
        return len(self.bounds)

    def legs(self) -> np.ndarray:
        """(T,) int: the leg each step flew (zeros for a record without legs)."""
        return np.zeros(self.steps, dtype=np.int64) if self.leg is None else self.leg

    @property
    def success(self) -> bool:
        return self.outcome == Outcome.SUCCESS

    @property
    def interrupted(self) -> bool:
        return self.outcome == Outcome.INTERRUPTED

    @classmethod
    def from_steps(cls, initial: dict[str, Any], records: Sequence[StepRecord],
                   shapes: dict[str, tuple[int, ...]], absent: Sequence[str] = (),
                   **fixed: Any) -> RunResult:
        """Arrays from the per-step records. initial: each frame field's value at the start;
        shapes: the trailing shape of each step field (for a run with no step); fixed: every
        fixed and scalar field (an optional fixed one may be left out: None); absent: the
        optional step fields this record does not hold (None, whatever the records say:
        `elevations` in 2D, `foreign_fields`)."""
        values = dict(fixed)
        for f in fields_of(Kind.FRAME):
            rows = [initial[f.name], *(r[f.name] for r in records)]
            values[f.name] = np.array(rows, dtype=f.metadata["dtype"]).reshape(
                len(rows), *np.shape(initial[f.name]))
        for f in fields_of(Kind.STEP):
            if f.name in absent:
                values[f.name] = None
                continue
            values[f.name] = np.array([r[f.name] for r in records],
                                      dtype=f.metadata["dtype"]).reshape(
                len(records), *shapes.get(f.name, ()))
        for f in fields_of(Kind.FIXED):
            if values.get(f.name) is not None or f.default is dataclasses.MISSING:
                values[f.name] = np.asarray(values[f.name], dtype=f.metadata["dtype"])
        return cls(**values)


def fields_of(*kinds: Kind) -> list[dataclasses.Field]:
    """The RunResult fields of the given kinds (all when none given), in schema order."""
    return [f for f in dataclasses.fields(RunResult)
            if not kinds or f.metadata["kind"] in kinds]


def foreign_fields(dimension: int) -> tuple[str, ...]:
    """The fields of the other dimension's records, which a `dimension`-D record does not
    hold (None): in 2D the elevations, the cylinders and the vertical speed limits (the
    swarm's and each UAV's); in 3D
    the altitude a 2D run flies at (the fields' `dimension`)."""
    return tuple(f.name for f in fields_of()
                 if f.metadata.get("dimension") not in (None, dimension))


STEP_FIELDS = tuple(f.name for f in fields_of(Kind.FRAME, Kind.STEP))
