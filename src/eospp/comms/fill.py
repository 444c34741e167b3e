"""A tight target formation filled from the inside out, on board.

Targets closer than the filling's tight gap (`eospp.planners.filling.tight_gap`: 2 d_uav)
can shut a point in: once its neighbours have arrived, no UAV passes between two of them.
The centralised planner expands and contracts such a cluster, or fills it in order
(`eospp.planners.filling`); a decentralised UAV knows its own target and what it hears, so
the order is agreed at the start instead, from what every UAV knows then: the targets and
the assignment.

`FillOrder.of` peels each tight cluster's convex hull into layers: layer 0 the points on
its hull, layer 1 those on the hull of the rest, and so on; the deepest layer is filled
first. A UAV whose target lies on a shallower layer waits at its staging point, the target
scaled about the cluster's centroid until the cluster's least gap is `EXPANDED` (every two
staging points, of any layers, are then that far apart, room to pass between), until it
has heard every deeper point of its cluster within `NEAR` tight gaps of its own taken: a
neighbour's newest word puts a UAV aiming at it within `TAKEN` of it (`FillOrder.aim`). A
point is shut in by its nearest neighbours, and those are what wait for it; a deeper point
across a large cluster may be out of radio range of a staging point (the doorway's 5 × 5:
a corner's staging point is 17.7 m from the far side of the inner ring, beyond lossy's
15 m, and its UAV waited there for good). Then it flies in, straight along the
ray from the centroid, and no UAV has to pass between two that are settled. Nothing but
the UAV's own aim changes: what it keeps clear of is the same (docs/decentralised.md, The
safety argument).

Not agreed: a target that changes (an exchange, `eospp.comms.swap`) keeps the order of the
point it is, and a point outside the agreed set is flown to directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from eospp.planners.filling import tight_clusters_of, tight_gap

EXPANDED = 2.0  # x d_uav + 2 m: the staging points' least gap (the filling's expanded
# formation: 2 (d_uav + δ/2) + its ROOM, δ = 1 m)
TAKEN = 0.5  # m: a deeper point is taken when a word puts the UAV aiming at it this near
NEAR = 2.0  # x the tight gap: the deeper points a UAV waits for lie this near its target
# (a grid's diagonal neighbours are within 1.5)
SAME = 1e-6  # m: a target this near an agreed point is that point
ON_HULL = 1e-9  # m: a point this near a hull facet's line is on the hull


@dataclass(frozen=True)
class FillOrder:
    """The agreed order: points (T, D) m, the targets at the start; cluster (T,) int, each
    point's tight cluster (-1: none); layer (T,) int, its hull layer (0: the outermost);
    stage (T, D) m, where a UAV aiming at it waits while a deeper point of its cluster
    within `near` m of it is not taken."""

    points: np.ndarray
    cluster: np.ndarray
    layer: np.ndarray
    stage: np.ndarray
    near: float

    @classmethod
    def of(cls, targets: np.ndarray, d_uav: float, bounds: np.ndarray) -> FillOrder | None:
        """The order of the target set `targets` (T, D) m in a workspace `bounds` (D, 2) m,
        or None when no cluster has a deeper layer (nothing waits)."""
        targets = np.asarray(targets, dtype=float)
        cluster = np.full(len(targets), -1)
        layer = np.zeros(len(targets), dtype=np.int64)
        stage = targets.copy()
        lo, hi = bounds[:, 0] + d_uav, bounds[:, 1] - d_uav
        for c, members in enumerate(tight_clusters_of(targets, d_uav)):
            cluster[members] = c
            layer[members] = _layers(targets[members])
            if layer[members].max() == 0:
                continue
            pts = targets[members]
            centre = pts.mean(axis=0)
            least = float(cKDTree(pts).query(pts, k=2)[0][:, 1].min())  # O(k log k)
            scale = max(1.0, (EXPANDED * d_uav + 2.0) / max(least, 1e-9))
            stage[members] = np.clip(centre + scale * (pts - centre), lo, hi)
        if not (layer > 0).any():
            return None
        return cls(points=targets, cluster=cluster, layer=layer, stage=stage,
                   near=NEAR * tight_gap(d_uav, targets.shape[1]))

    def aim(self, target: np.ndarray, positions: np.ndarray, aims: np.ndarray
            ) -> np.ndarray:
        """Where a UAV whose target is `target` (D,) m flies now, given where its heard
        neighbours are (`positions`, (J, D) m, their newest words' `next`) and the targets
        those words say (`aims`, (J, D) m): its staging point while a deeper point of its
        cluster within `near` of its target is not taken, else its target."""
        off = np.linalg.norm(self.points - target, axis=1)  # (T,) m
        index = np.flatnonzero(off <= SAME)
        if len(index) == 0 or self.cluster[index[0]] < 0:
            return target
        t = int(index[0])
        deeper = np.flatnonzero((self.cluster == self.cluster[t])
                                & (self.layer > self.layer[t]) & (off <= self.near))
        for q in self.points[deeper]:
            at = np.linalg.norm(aims - q, axis=1) <= SAME
            if not (np.linalg.norm(positions[at] - q, axis=1) <= TAKEN).any():
                return self.stage[t]
        return target


def _layers(points: np.ndarray) -> np.ndarray:
    """(k,) int: each point's convex-hull layer, 0 on the hull of all, 1 on the hull of the
    rest, ...; points on a hull's edges count as on it, and a rest that spans no area (a
    line, a point) is one layer."""
    layer = np.zeros(len(points), dtype=np.int64)
    left = np.arange(len(points))
    depth = 0
    while len(left):
        try:
            hull = ConvexHull(points[left])
        except QhullError:  # collinear or too few: one layer
            layer[left] = depth
            break
        # every facet's outward normal n and offset b: n · p + b = 0 on it, < 0 inside
        signed = points[left] @ hull.equations[:, :-1].T + hull.equations[:, -1]
        on = (np.abs(signed) <= ON_HULL + 1e-9 * np.abs(points[left]).max()).any(axis=1)
        layer[left[on]] = depth
        left = left[~on]
        depth += 1
    return layer
