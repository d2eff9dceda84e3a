"""What each edge of a plan is: a wall the cameras saw, an opening into the next space, or an occlusion.

A view's layout is the part of the room its camera saw. Where a nearer wall hides what lies behind it, the
outline runs from the near wall's end to where the far wall comes back into sight, along a camera ray: an
edge that no camera saw as a wall. Drawing and dimensioning it as a wall puts walls in a plan that are not
in the room (a kitchen seen past a hallway's corner gets diagonal "walls" metres long).

- One view (:func:`layout_edge_kinds`): an edge of the wall fit is a wall where boundary points support
  it (:attr:`gprcli.layout.walls.Wall.points`) and it runs along the room's wall directions, an
  occlusion where the fit joined two walls' ends across columns that saw neither. A fitted edge further
  off the room's directions than the fit may turn a wall (:data:`MAX_OFF_GRID_DEG`) is not a wall the
  camera saw either: rooms have their walls at right angles, and such a diagonal is the fit's straight
  line across a stretch it could not resolve (a corner the boundary rounds off, a kitchen seen past a
  hallway's corner). On the 16 shared real views 0.665 of the length marked wall lay within 0.15 camera
  heights of an annotated wall and 0.669 of the annotated walls were found as wall; with those diagonals
  marked occlusions, 0.719 and 0.643 (``python bench/walls.py --data ../shared/zind_sample``). It was
  chosen on the homes world's validation views (``--data homes_val2``: 0.727 and 0.603 against 0.779 and
  0.578) and holds on the rooms world's test views (``--data synth_test``: 0.825 and 0.838 against 0.870
  and 0.815). An outline without a wall fit (``raw``, ``manhattan``) is read geometrically:
  an edge that runs within ``max_grazing_deg`` of the camera's ray through its middle is the jump in
  depth between two neighbouring columns (an occlusion), not a wall seen across them.
- Several views (:func:`outline_edge_kinds`): an edge of the fused outline is what the views' edges that
  run along it are, by length, a wall seen by any view counting before the rest. The union
  keeps the outermost edges of the views, so a view's occlusion edge that another view sees past drops
  out of the outline, and one that stays was seen by none.

Kinds are strings of :data:`EDGE_KINDS`; an outline's kinds are aligned with its edges, edge ``i`` from
vertex ``i`` to vertex ``i + 1`` (the last back to vertex 0).
"""

from __future__ import annotations

import math

import numpy as np

from gprcli.layout.walls import WallConfig

WALL, OPENING, OCCLUSION = "wall", "opening", "occlusion"
EDGE_KINDS = (WALL, OPENING, OCCLUSION)
# A fitted edge further than this from the room's wall directions (or their perpendicular) is no wall the
# camera saw: the angle up to which the wall fit turns a wall onto them (WallConfig.snap_deg), so that the
# fit's own line between a wall that is off by noise and a diagonal wall decides it.
MAX_OFF_GRID_DEG = WallConfig().snap_deg
# Without a wall fit, an edge this close to the direction of the camera's ray through it is an occlusion:
# at 10 deg one of the network's 256 columns (1.4 deg) spans a stretch of wall 6 times longer than it
# would face on (1 / sin 10 deg), so a wall seen that obliquely is placed no better than the jump beside it.
# A geometric choice, not tuned: the default outline (walls) reads its kinds from the fit instead.
MAX_GRAZING_DEG = 10.0
# Samples along each outline edge for the views' vote.
_SAMPLES = 16


def grazing_deg(polygon: np.ndarray, camera: np.ndarray = np.zeros(2)) -> np.ndarray:
    """(K,) the angle (degrees, in [0, 90]) between each edge of a ring (K, 2) and the ray from ``camera``
    through the edge's middle: 90 for a wall seen face on, 0 for an edge along the ray."""
    a = np.asarray(polygon, dtype=np.float64) - camera
    edge = np.roll(a, -1, axis=0) - a
    ray = a + 0.5 * edge
    cross = np.abs(edge[:, 0] * ray[:, 1] - edge[:, 1] * ray[:, 0])
    dot = np.abs((edge * ray).sum(axis=1))
    return np.degrees(np.arctan2(cross, dot))


def off_grid_deg(angle: float, direction: float) -> float:
    """How far (degrees, in [0, 45]) a plan angle is from a wall direction or its perpendicular (radians)."""
    turn = math.degrees(angle - direction) % 90.0
    return min(turn, 90.0 - turn)


def layout_edge_kinds(polygon: np.ndarray, walls=None, max_grazing_deg: float = MAX_GRAZING_DEG,
                      max_off_grid_deg: float = MAX_OFF_GRID_DEG) -> tuple[str, ...]:
    """The kind of each edge of one view's outline, in the view's own frame (camera at the origin).

    Args:
        polygon: (K, 2) the view's outline (X, Z), :attr:`gprcli.layout.view.Layout.polygon`.
        walls: its :class:`~gprcli.layout.walls.WallFit` when the outline is that fit, else None.
        max_grazing_deg: without a fit, an edge closer than this to the camera's ray is an occlusion.
        max_off_grid_deg: with a fit, an edge further than this from its wall direction
            (:attr:`~gprcli.layout.walls.WallFit.direction`) is an occlusion.
    Returns:
        K kinds, ``"wall"`` or ``"occlusion"`` (one view cannot tell an opening from a wall).
    """
    if walls is not None and len(walls.walls) == len(polygon) and np.allclose(walls.polygon, polygon):
        return tuple(WALL if w.points > 0 and off_grid_deg(w.angle, walls.direction) <= max_off_grid_deg
                     else OCCLUSION for w in walls.walls)
    return tuple(OCCLUSION if angle < max_grazing_deg else WALL for angle in grazing_deg(polygon))


def distance_to_segments(points: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """(P, E) distance of each point to each segment."""
    d = end - start
    length2 = np.maximum((d * d).sum(axis=1), 1e-18)
    rel = points[:, None, :] - start[None, :, :]
    t = np.clip((rel * d[None]).sum(axis=2) / length2[None], 0.0, 1.0)
    return np.linalg.norm(rel - t[..., None] * d[None], axis=2)


def outline_edge_kinds(
    ring: np.ndarray,
    view_polygons: list[np.ndarray],
    view_kinds: list[tuple[str, ...]],
    tolerance: float | None = None,
) -> tuple[str, ...]:
    """The kind of each edge of a fused outline, from the views' edges that run along it.

    Each edge is sampled at 16 points. A sample takes the kind of each view's nearest edge within
    ``tolerance``, a wall before an opening before an occlusion where views differ (a wall that any camera
    saw is a wall). The edge takes the kind most of its samples have, a wall on a tie; an edge that no
    view's edge comes near (the straightening moved it) stays a wall, as every edge was before kinds were
    known.

    Args:
        ring: (K, 2) the outline, any frame the views' polygons share.
        view_polygons: each view's outline (K_i, 2) in that frame.
        view_kinds: each view's edge kinds, aligned with its outline (empty: all walls).
        tolerance: how far a view's edge may lie from the outline and still be along it; default 3% of the
            room's size (the square root of the outline's area), the wall fit's merge tolerance
            (:attr:`gprcli.layout.walls.WallConfig.tolerance`) that the straightening moves edges by.
    Returns:
        K kinds.
    """
    ring = np.asarray(ring, dtype=np.float64)
    if tolerance is None:
        x, z = ring[:, 0], ring[:, 1]
        area = 0.5 * abs(float(np.dot(x, np.roll(z, -1)) - np.dot(z, np.roll(x, -1))))
        tolerance = 0.03 * math.sqrt(area)
    frac = (np.arange(_SAMPLES) + 0.5) / _SAMPLES
    samples = ring[:, None, :] + frac[None, :, None] * (np.roll(ring, -1, axis=0) - ring)[:, None, :]
    flat = samples.reshape(-1, 2)
    near = {kind: np.zeros(len(flat), bool) for kind in EDGE_KINDS}
    for polygon, kinds in zip(view_polygons, view_kinds, strict=True):
        polygon = np.asarray(polygon, dtype=np.float64)
        if len(polygon) < 2:
            continue
        kinds = np.asarray(kinds if len(kinds) else [WALL] * len(polygon))
        distance = distance_to_segments(flat, polygon, np.roll(polygon, -1, axis=0))
        nearest = distance.argmin(axis=1)
        close = distance[np.arange(len(flat)), nearest] <= tolerance
        for kind in EDGE_KINDS:
            near[kind] |= close & (kinds[nearest] == kind)
    # Each sample takes the first kind near it in the order of EDGE_KINDS: a wall any view saw there wins.
    sample_kind = np.full(len(flat), -1)
    for code in reversed(range(len(EDGE_KINDS))):
        sample_kind[near[EDGE_KINDS[code]]] = code
    sample_kind = sample_kind.reshape(len(ring), _SAMPLES)
    out = []
    for row in sample_kind:
        counts = np.bincount(row[row >= 0], minlength=len(EDGE_KINDS))
        out.append(EDGE_KINDS[int(np.argmax(counts))] if counts.any() else WALL)
    return tuple(out)
