"""Per-column targets of the W/D/O detector: which of a view's columns look at a door, window or opening.

A segment's columns are those between the u of its two end points along the shorter arc (a segment that
does not pass through the camera spans less than half the panorama). Where two segments share a column,
the one painted last wins: openings first, then windows, then doors, so that a door in the wall beyond an
opening keeps its columns.
"""

from __future__ import annotations

import numpy as np

from gprcli.data.zind import SEEN_KINDS
from gprcli.geometry import equirect

# The detector's classes: column class k > 0 is SEEN_KINDS[k - 1].
CLASSES = ("none",) + SEEN_KINDS
# Columns the detector answers per panorama: 128 (2.8 deg each; 0.1 camera heights at 2 camera heights).
COLUMNS = 128
_PAINT_ORDER = ("opening", "window", "door")


def point_u(points: np.ndarray) -> np.ndarray:
    """Floor-plane points (..., 2) as (X, Z) in the camera frame -> their panorama u in [0, 1)."""
    return equirect.points_to_depth(np.asarray(points, dtype=np.float64))[0]


def segment_arc(segment: np.ndarray) -> tuple[float, float]:
    """(2, 2) end points (X, Z) -> (u_start, width): the segment covers u_start + [0, width] (cyclic),
    the shorter arc between its end points' u; width in [0, 0.5]."""
    u = point_u(segment)
    width = float(equirect.cyclic_u_difference(u[1], u[0]))
    return (float(u[0]), width) if width >= 0 else (float(u[1]), -width)


def ordered_ends(segment: np.ndarray) -> np.ndarray:
    """(2, 2) end points -> the same two, the one at the start of :func:`segment_arc`'s arc first."""
    u = point_u(segment)
    return segment if equirect.cyclic_u_difference(u[1], u[0]) >= 0 else segment[::-1]


def column_labels(seen: dict[str, np.ndarray], n: int = COLUMNS) -> np.ndarray:
    """A view's :attr:`~gprcli.data.zind.Panorama.seen` segments -> (n,) int64 class per column
    (index into :data:`CLASSES`; column c's centre is u = (c + 0.5) / n)."""
    return column_targets(seen, n)[0]


def column_targets(seen: dict[str, np.ndarray], n: int = COLUMNS) -> tuple[np.ndarray, np.ndarray]:
    """(n,) class per column (:func:`column_labels`) and (n,) the floor-plane distance (camera heights)
    from the camera to the segment along each labelled column's ray (NaN on unlabelled columns)."""
    labels = np.zeros(n, dtype=np.int64)
    distance = np.full(n, np.nan)
    centres = equirect.column_centres(n)
    rays = equirect.depth_to_points(np.ones(n), centres)  # (n, 2) unit floor rays
    for kind in _PAINT_ORDER:
        for segment in seen.get(kind, np.zeros((0, 2, 2))):
            start, width = segment_arc(segment)
            inside = equirect.wrap_u(centres - start) <= width
            labels[inside] = CLASSES.index(kind)
            distance[inside] = _ray_distance(segment, rays[inside])
    return labels, distance


def _ray_distance(segment: np.ndarray, rays: np.ndarray) -> np.ndarray:
    """(M,) distance along unit floor rays (M, 2) from the origin to the line through ``segment``."""
    a, b = np.asarray(segment, dtype=np.float64)
    normal = np.array([-(b - a)[1], (b - a)[0]])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = float(normal @ a) / (rays @ normal)
    return np.where(t > 0, t, np.nan)
