"""Floor-plane polygon geometry: ray casting, visibility, polygons from horizon depth, IoU.

All coordinates are floor-plane (X, Z) in camera-height units, in the frame of the camera that sees them
(see :mod:`gprcli.geometry.equirect`). Polygons are (K, 2) arrays of vertices, not repeated at the end.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from gprcli.errors import GeometryError
from gprcli.geometry.equirect import u_to_lon


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def polygon_edges(polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, 2) polygon -> edge starts (K, 2) and edge vectors (K, 2), closing the ring."""
    p = np.asarray(polygon, dtype=np.float64)
    return p, np.roll(p, -1, axis=0) - p


def raycast(
    origin: np.ndarray, directions: np.ndarray, starts: np.ndarray, vectors: np.ndarray
) -> np.ndarray:
    """Distance along each ray to the nearest wall segment it hits.

    Args:
        origin: (2,) ray origin (X, Z).
        directions: (N, 2) unit ray directions.
        starts, vectors: (M, 2) wall segments p + s e, s in [0, 1].
    Returns:
        (N,) distance to the first hit with t > 0; inf where a ray hits nothing.
    """
    d = directions[:, None, :]
    rel = (starts - origin)[None, :, :]
    denom = _cross(d, vectors[None])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _cross(rel, vectors[None]) / denom
        s = _cross(rel, d) / denom
    ok = (np.abs(denom) > 1e-12) & (t > 1e-9) & (s >= -1e-9) & (s <= 1 + 1e-9)
    return np.where(ok, t, np.inf).min(axis=1)


def horizon_depth(polygon: np.ndarray, u: np.ndarray, origin=(0.0, 0.0)) -> np.ndarray:
    """Horizon depth of a room polygon seen from ``origin`` at columns u (the polygon's camera frame).

    Returns (N,) distances; inf where a column's ray leaves the polygon without hitting a wall (the origin
    is outside or the polygon is open in that direction).
    """
    lon = u_to_lon(np.asarray(u, dtype=np.float64))
    directions = np.stack([np.sin(lon), np.cos(lon)], -1)
    starts, vectors = polygon_edges(polygon)
    return raycast(np.asarray(origin, dtype=np.float64), directions, starts, vectors)


def segments_blocked(
    origin: np.ndarray, targets: np.ndarray, walls: list[np.ndarray], tolerance: float = 1e-3
) -> np.ndarray:
    """Whether the segment from ``origin`` to each target crosses a wall.

    Args:
        origin: (2,) viewpoint.
        targets: (N, 2) points, typically on a wall themselves.
        walls: polygons (K_i, 2) whose edges block the view (exterior and holes alike).
        tolerance: the last ``tolerance`` (camera heights) of each segment near its target is ignored, so a
            target on a wall does not block itself; crossings within ``tolerance`` of a wall segment's ends
            (corners) are ignored too.
    Returns:
        (N,) bool, True where the view is blocked.
    """
    origin = np.asarray(origin, dtype=np.float64)
    targets = np.asarray(targets, dtype=np.float64)
    seg = targets - origin
    length = np.linalg.norm(seg, axis=1)
    blocked = np.zeros(len(targets), dtype=bool)
    for wall in walls:
        starts, vectors = polygon_edges(wall)
        wall_len = np.linalg.norm(vectors, axis=1)
        d = seg[:, None, :]
        rel = (starts - origin)[None]
        denom = _cross(d, vectors[None])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = _cross(rel, vectors[None]) / denom  # fraction along the sight line
            s = _cross(rel, d) / denom  # fraction along the wall
        t_tol = tolerance / np.maximum(length, 1e-12)
        s_tol = tolerance / np.maximum(wall_len, 1e-12)
        hit = (
            (np.abs(denom) > 1e-12)
            & (t > 1e-9)
            & (t < 1.0 - t_tol[:, None])
            & (s > s_tol[None])
            & (s < 1.0 - s_tol[None])
        )
        blocked |= hit.any(axis=1)
    return blocked


def to_shapely(polygon: np.ndarray) -> Polygon:
    """(K, 2) vertices -> a valid shapely polygon (repaired with make_valid, largest part kept)."""
    p = np.asarray(polygon, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise GeometryError(f"a polygon needs at least 3 points of (X, Z), got shape {p.shape}")
    if not np.isfinite(p).all():
        raise GeometryError("polygon has non-finite vertices")
    poly = Polygon(p)
    if not poly.is_valid:
        poly = largest_polygon(shapely.make_valid(poly))
    return poly


def largest_polygon(geometry) -> Polygon:
    """The largest-area polygon of any shapely geometry (empty polygon if none)."""
    if isinstance(geometry, Polygon):
        return geometry
    parts = [g for g in getattr(geometry, "geoms", []) if isinstance(g, (Polygon, MultiPolygon))]
    polys = []
    for g in parts:
        polys.extend(g.geoms if isinstance(g, MultiPolygon) else [g])
    if not polys:
        return Polygon()
    return max(polys, key=lambda g: g.area)


def from_shapely(poly: Polygon) -> np.ndarray:
    """Shapely polygon -> (K, 2) exterior vertices, counter-clockwise in (X, Z), not closed."""
    ring = shapely.geometry.polygon.orient(poly, sign=1.0).exterior.coords
    return np.asarray(ring, dtype=np.float64)[:-1]


def iou(a: np.ndarray | Polygon, b: np.ndarray | Polygon) -> float:
    """2D intersection over union of two polygons; 0 when either is empty."""
    pa = a if isinstance(a, Polygon) else to_shapely(a)
    pb = b if isinstance(b, Polygon) else to_shapely(b)
    union = pa.union(pb).area
    return float(pa.intersection(pb).area / union) if union > 0 else 0.0
