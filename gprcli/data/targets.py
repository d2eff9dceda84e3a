"""Exact ground-truth targets of a ZInD pair: per-column boundaries, correspondence, covisibility, depth.

Everything is computed from the annotated polygons by ray casting, in each camera's own frame
(floor-plane (X, Z), camera-height units, :mod:`gprcli.geometry.equirect` conventions). The result of
:func:`pair_targets` is a :class:`gprcli.types.Prediction` used as ground truth.

Visibility of A's boundary point from camera B (the covisibility target): the point is moved into B's
frame with the GT pose. It counts as seen by B when (1) the sight line from B to it crosses no wall of the
complete-room polygon or its internal polygons, and (2) B's own boundary at the column that looks at it
(ray cast against the polygon that defines B's boundaries) lies at the same distance, within a tolerance.
(2) makes the target agree with B's own boundary: it rejects points hidden behind walls of B's layout
and points on edges of A's ``layout_visible`` that are not walls B sees (clamping edges).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gprcli.data.zind import Pair, Panorama
from gprcli.errors import GeometryError
from gprcli.geometry.equirect import (
    column_centres,
    depth_to_boundary_v,
    depth_to_points,
    points_to_depth,
    row_to_v,
    u_to_lon,
    v_to_lat,
)
from gprcli.geometry.polygon import polygon_edges, raycast, segments_blocked
from gprcli.types import Prediction

# A's boundary point is seen by B when B's own boundary at that column lies within
# DEPTH_TOLERANCE_ABS + DEPTH_TOLERANCE_REL * distance of it (camera heights). ZInD's layouts of one room
# agree to 1e-12 across panos (measured on the sample tour: 16445 of 16525 unblocked points), the rest
# differ by more than 0.01 (columns that graze an occluding corner), so a tight tolerance is exact.
DEPTH_TOLERANCE_ABS = 1e-3
DEPTH_TOLERANCE_REL = 1e-3
# Sight lines ignore wall crossings this close (camera heights) to their target or to a wall's corners.
SIGHT_TOLERANCE = 1e-3


def cast_depth(polygon: np.ndarray, u: np.ndarray, obstacles: Sequence[np.ndarray] = ()) -> np.ndarray:
    """Horizon depth at columns u from the camera at the origin, against a polygon and its obstacles.

    Args:
        polygon: (K, 2) room outline (X, Z) in the camera's frame.
        u: (N,) columns.
        obstacles: internal polygons (K_i, 2) whose walls also stop a ray (islands, columns).
    Returns:
        (N,) distance to the first wall, camera heights; inf where a ray hits nothing.
    """
    starts, vectors = zip(*(polygon_edges(p) for p in [polygon, *obstacles]), strict=True)
    lon = u_to_lon(np.asarray(u, dtype=np.float64))
    directions = np.stack([np.sin(lon), np.cos(lon)], -1)
    return raycast(np.zeros(2), directions, np.concatenate(starts), np.concatenate(vectors))


def view_boundaries(
    polygon: np.ndarray, ceiling_height: float, u: np.ndarray, obstacles: Sequence[np.ndarray] = ()
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Floor and ceiling boundary v of a room polygon seen from the camera at the origin.

    Args:
        polygon: (K, 2) room outline (X, Z), the camera's frame.
        ceiling_height: floor-to-ceiling height, camera heights (the ceiling is ceiling_height - 1 above
            the camera).
        u: (N,) columns.
        obstacles: internal polygons that also stop rays, see :func:`cast_depth`.
    Returns:
        (ceiling_v, floor_v, depth), each (N,): boundary v (ceiling < 0 < floor) and horizon depth.
    Raises:
        GeometryError: some column's ray leaves the polygon (the camera is not inside it), or the ceiling
            is not above the camera.
    """
    if not ceiling_height > 1.0:
        raise GeometryError(f"ceiling height {ceiling_height} must be above the camera (> 1)")
    depth = cast_depth(polygon, u, obstacles)
    if not np.isfinite(depth).all():
        raise GeometryError(f"{int((~np.isfinite(depth)).sum())} of {len(depth)} columns see no wall: "
                            "the camera is outside its layout polygon")
    floor_v = depth_to_boundary_v(depth, 1.0, floor=True)
    ceiling_v = depth_to_boundary_v(depth, ceiling_height - 1.0, floor=False)
    return ceiling_v, floor_v, depth


def _layout_of(pano: Panorama, layout: str) -> tuple[np.ndarray, list[np.ndarray]]:
    """The polygon (and obstacles) that defines a pano's boundaries for ``layout`` = visible|complete."""
    if layout == "complete":
        return pano.layout_complete, pano.complete_internal
    if layout == "visible":
        if pano.layout_visible is None:
            raise GeometryError(f"{pano.key} has no layout_visible")
        return pano.layout_visible, []
    raise ValueError(f"layout must be 'visible' or 'complete', got {layout!r}")


def covisible_points(
    points: np.ndarray,
    walls: Sequence[np.ndarray],
    own_polygon: np.ndarray,
    own_obstacles: Sequence[np.ndarray] = (),
    tolerance_abs: float = DEPTH_TOLERANCE_ABS,
    tolerance_rel: float = DEPTH_TOLERANCE_REL,
) -> tuple[np.ndarray, np.ndarray]:
    """Which floor-plane boundary points (camera frame) the camera at the origin sees, and where.

    Args:
        points: (N, 2) boundary points (X, Z) of the other view, already in this camera's frame.
        walls: polygons (complete room and internal ones) whose edges block the sight line.
        own_polygon, own_obstacles: what defines this camera's own boundary (ray cast per column).
        tolerance_abs, tolerance_rel: the own boundary must lie within abs + rel * distance of the point.
    Returns:
        (u, visible): (N,) the column that looks at each point, and (N,) bool.
    """
    u, dist = points_to_depth(points)
    blocked = segments_blocked(np.zeros(2), points, list(walls), tolerance=SIGHT_TOLERANCE)
    own = cast_depth(own_polygon, u, own_obstacles)
    agrees = np.abs(own - dist) <= tolerance_abs + tolerance_rel * dist
    return u, ~blocked & agrees


def pair_targets(pair: Pair, n: int = 256, layout: str = "visible") -> Prediction:
    """Ground-truth per-column targets of a pair at n equally spaced columns.

    Args:
        pair: a ZInD pair with its GT pose ``a_from_b``.
        n: number of columns (256 in GPR-Net; any n >= 1).
        layout: "visible" (each view's ``layout_visible``) or "complete" (``layout_complete`` and its
            internal polygons) defines each view's boundaries; each view uses its own ``ceiling_height``.
    Returns:
        A :class:`Prediction` with u (n,), ceiling_v, floor_v, correspondence, covisibility (2, n).
        correspondence[0, i] is the u of B that looks at A's boundary point at u[i] (defined for every
        column, meaningful where covisible); covisibility is 0 or 1 (see the module docstring).
    """
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    u = column_centres(n)
    views = (pair.a, pair.b)
    poses = (pair.a_from_b.inverse(), pair.a_from_b)  # view k's frame -> the other view's frame
    ceiling_v, floor_v, points = [], [], []
    for pano in views:
        poly, obstacles = _layout_of(pano, layout)
        c, f, d = view_boundaries(poly, pano.ceiling_height, u, obstacles)
        ceiling_v.append(c)
        floor_v.append(f)
        points.append(depth_to_points(d, u))
    correspondence, covisibility = [], []
    for k in range(2):
        other = views[1 - k]
        moved = poses[k].apply(points[k])
        own_poly, own_obstacles = _layout_of(other, layout)
        walls = [other.layout_complete, *other.complete_internal]
        u_other, seen = covisible_points(moved, walls, own_poly, own_obstacles)
        correspondence.append(u_other)
        covisibility.append(seen.astype(np.float64))
    return Prediction(u=u, ceiling_v=np.stack(ceiling_v), floor_v=np.stack(floor_v),
                      correspondence=np.stack(correspondence), covisibility=np.stack(covisibility))


def layout_depth_map(
    polygon: np.ndarray, height: float, width: int, height_px: int | None = None,
    obstacles: Sequence[np.ndarray] = (),
) -> np.ndarray:
    """Dense layout depth of an extruded room polygon seen from the camera at the origin.

    Args:
        polygon: (K, 2) room outline (X, Z), the camera's frame, camera-height units.
        height: floor-to-ceiling height (camera heights); floor at Y = -1, ceiling at Y = height - 1.
        width: image width W in pixels.
        height_px: image height H in pixels (default W // 2).
        obstacles: internal polygons that also stop rays.
    Returns:
        (H, W) float64: Euclidean distance from the camera along each pixel's ray (pixel centres) to the
        first of wall, floor or ceiling; inf where a column sees no wall and the ray is horizontal.
    """
    if not height > 1.0:
        raise GeometryError(f"room height {height} must be above the camera (> 1)")
    height_px = width // 2 if height_px is None else height_px
    wall = cast_depth(polygon, column_centres(width), obstacles)[None, :]  # (1, W) horizontal distance
    lat = v_to_lat(row_to_v(np.arange(height_px), height_px))[:, None]  # (H, 1)
    sin, cos = np.sin(lat), np.cos(lat)
    with np.errstate(divide="ignore"):
        wall_range = wall / np.maximum(cos, 1e-12)
        plane_range = np.where(lat < 0, 1.0 / np.maximum(-sin, 1e-12),
                               (height - 1.0) / np.maximum(sin, 1e-12))
        plane_range = np.where(lat == 0, np.inf, plane_range)
    return np.minimum(wall_range, plane_range)

