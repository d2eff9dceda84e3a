"""Layout of one view: per-column floor and ceiling boundaries -> floor polygon and room height."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon

from gprcli.errors import GeometryError, InputError
from gprcli.geometry.equirect import (
    boundary_v_to_depth,
    ceiling_height_from_boundaries,
    column_centres,
    depth_to_points,
)
from gprcli.geometry.polygon import from_shapely, largest_polygon, to_shapely
from gprcli.geometry.walls import WallConfig, WallFit, fit_walls

POLYGONS = ("walls", "manhattan", "raw")


@dataclass(frozen=True)
class Layout:
    """One view's room layout in its own camera frame (camera-height units).

    Attributes:
        u: (N,) columns of the boundaries.
        ceiling_v, floor_v: (N,) boundaries.
        depth: (N,) horizon depth per column, fused from both boundaries.
        height: floor-to-ceiling height (camera heights).
        polygon: (K, 2) the room outline (X, Z) used downstream, as :attr:`LayoutConfig.polygon` says.
        raw_polygon: (K', 2) the simplified polygon through the per-column boundary points.
        walls: the wall fit behind ``polygon`` when it is one ("walls" mode and the fit succeeded).
    """

    u: np.ndarray
    ceiling_v: np.ndarray
    floor_v: np.ndarray
    depth: np.ndarray
    height: float
    polygon: np.ndarray
    raw_polygon: np.ndarray
    walls: WallFit | None = None

    @property
    def points(self) -> np.ndarray:
        """(N, 2) per-column boundary points (X, Z)."""
        return depth_to_points(self.depth, self.u)


@dataclass(frozen=True)
class LayoutConfig:
    """How a view's boundaries become a polygon.

    Attributes:
        polygon: which outline :attr:`Layout.polygon` is (the one every export, fusion and metric uses):
            ``"walls"`` (the default) straight walls meeting at corners, snapped to the wall direction
            where the points support it and left at their own angle elsewhere
            (:func:`gprcli.geometry.walls.fit_walls`; the raw outline where the fit fails);
            ``"manhattan"`` every wall along the wall direction or its perpendicular
            (:func:`manhattan_polygon`); ``"raw"`` the per-column outline (:func:`raw_polygon`), for research.
        walls: the wall fit's settings ("walls").
        boundary_noise_deg: the angular standard deviation of a boundary, which makes the standard
            deviation of a point at horizon depth d along its ray ``noise (1 + d^2)`` ("walls"): 0.7 deg
            is 2 pixels of a 512-row panorama.
        simplify: Douglas-Peucker tolerance of the Manhattan fit, as a fraction of the room's size
            (square root of the raw polygon's area) ("manhattan").
        merge: Manhattan walls parallel and closer than this fraction of the room's size are one wall.
        max_depth: horizon depths beyond this (camera heights) are clamped: a boundary at the horizon
            means "very far", not infinity.
    """

    polygon: str = "walls"
    walls: WallConfig = WallConfig()
    boundary_noise_deg: float = 0.7
    simplify: float = 0.03
    merge: float = 0.04
    max_depth: float = 30.0

    def __post_init__(self):
        if self.polygon not in POLYGONS:
            raise InputError(f"unknown layout polygon {self.polygon!r}; choose one of {', '.join(POLYGONS)}")

    @property
    def uses_wall_direction(self) -> bool:
        """Whether the polygon is regularised along the room's wall direction ("walls", "manhattan"), so a
        direction measured from the image (:mod:`gprcli.manhattan`) is worth passing."""
        return self.polygon != "raw"


def horizon_depth_from_boundaries(
    ceiling_v: np.ndarray, floor_v: np.ndarray, max_depth: float = 30.0
) -> tuple[np.ndarray, float]:
    """Per-column horizon depth fused from both boundaries, and the floor-to-ceiling height.

    The height comes from :func:`equirect.ceiling_height_from_boundaries`; the floor boundary gives depth
    at plane distance 1 and the ceiling boundary at height - 1; the two are averaged (they agree exactly on
    ground truth; averaging halves independent noise).
    """
    ceiling_v = np.asarray(ceiling_v, dtype=np.float64)
    floor_v = np.asarray(floor_v, dtype=np.float64)
    if ceiling_v.shape != floor_v.shape or ceiling_v.ndim != 1 or len(ceiling_v) < 4:
        raise GeometryError(
            f"boundaries must be two equal 1-D arrays of 4 or more columns, got {ceiling_v.shape} and {floor_v.shape}"
        )
    if not (np.isfinite(ceiling_v).all() and np.isfinite(floor_v).all()):
        raise GeometryError("boundaries contain non-finite values")
    # A ceiling boundary must lie above the horizon and a floor boundary below it.
    ceiling_v = np.minimum(ceiling_v, -1e-4)
    floor_v = np.maximum(floor_v, 1e-4)
    height = float(ceiling_height_from_boundaries(ceiling_v, floor_v))
    height = max(height, 1.05)
    depth_floor = boundary_v_to_depth(floor_v, 1.0)
    depth_ceiling = boundary_v_to_depth(ceiling_v, height - 1.0)
    depth = np.minimum(0.5 * (depth_floor + depth_ceiling), max_depth)
    return depth, height


def layout_from_boundaries(
    ceiling_v: np.ndarray,
    floor_v: np.ndarray,
    u: np.ndarray | None = None,
    config: LayoutConfig = LayoutConfig(),
    direction: float | None = None,
) -> Layout:
    """One view's layout from its ceiling and floor boundaries at N columns.

    Args:
        ceiling_v, floor_v: (N,) boundaries at columns u.
        u: (N,) column centres; default N equally spaced columns.
        direction: the room's wall direction for the "walls" and "manhattan" polygons (plan radians,
            mod 90 deg); default: estimated from the boundaries.
    Returns:
        A :class:`Layout` in the view's camera frame, camera-height units.
    Raises:
        GeometryError: the boundaries do not make a polygon.
    """
    ceiling_v = np.asarray(ceiling_v, dtype=np.float64)
    u = column_centres(len(ceiling_v)) if u is None else np.asarray(u, dtype=np.float64)
    depth, height = horizon_depth_from_boundaries(ceiling_v, floor_v, config.max_depth)
    raw = raw_polygon(depth, u)
    polygon, walls = None, None
    if config.polygon == "walls":
        noise = math.radians(config.boundary_noise_deg) * (1.0 + depth**2)
        walls = fit_walls(depth_to_points(depth, u), direction, noise, config.walls)
        polygon = None if walls is None else walls.polygon
    elif config.polygon == "manhattan":
        polygon = manhattan_polygon(depth, u, config, direction)
    if polygon is None:
        polygon = raw
    return Layout(u, ceiling_v, np.asarray(floor_v, dtype=np.float64), depth, height, polygon, raw, walls)


def raw_polygon(depth: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Polygon through the per-column boundary points, made valid, with collinear points dropped."""
    points = depth_to_points(depth, u)
    poly = to_shapely(points)
    if poly.is_empty or poly.area <= 0:
        raise GeometryError("the boundaries enclose no area")
    size = math.sqrt(poly.area)
    poly = poly.simplify(1e-3 * size, preserve_topology=True)
    return from_shapely(largest_polygon(poly) if not isinstance(poly, Polygon) else poly)


def dominant_direction(points: np.ndarray) -> float:
    """Dominant wall direction (radians, modulo 90 deg) of a ring of points, from its edges.

    Each edge votes with its length for its angle modulo 90 deg (circular mean of 4 x angle).
    """
    edges = np.roll(points, -1, axis=0) - points
    length = np.linalg.norm(edges, axis=1)
    angle = np.arctan2(edges[:, 1], edges[:, 0])
    return float(np.arctan2((length * np.sin(4 * angle)).sum(), (length * np.cos(4 * angle)).sum()) / 4.0)


def wall_direction(points: np.ndarray, runs: list[int]) -> float:
    """Dominant wall direction (radians, modulo 90 deg) from line fits to the points of each wall run.

    ``runs`` are ring indices splitting the points into walls (Douglas-Peucker vertices). Each run of at
    least 4 points gets a total-least-squares line through its interior points (ends dropped, since they
    may belong to the neighbouring wall); lines vote with their length for their angle modulo 90 deg.
    Runs of fewer points (occlusion jumps, tiny walls) do not vote.
    """
    n = len(points)
    sin_sum = cos_sum = 0.0
    for a, b in zip(runs, runs[1:] + runs[:1], strict=True):
        idx = np.arange(a, b + (n if b <= a else 0) + 1) % n
        if len(idx) < 4:
            continue
        seg = points[idx[1:-1]]
        centred = seg - seg.mean(0)
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        angle = math.atan2(vt[0, 1], vt[0, 0])
        length = float(np.linalg.norm(points[idx[-1]] - points[idx[0]]))
        sin_sum += length * math.sin(4 * angle)
        cos_sum += length * math.cos(4 * angle)
    if sin_sum == 0.0 and cos_sum == 0.0:
        return dominant_direction(points[runs])
    return math.atan2(sin_sum, cos_sum) / 4.0


def _douglas_peucker_ring(points: np.ndarray, tolerance: float) -> list[int]:
    """Indices of a closed ring's points kept by Douglas-Peucker (starting from the two farthest points)."""
    n = len(points)
    start = int(np.argmax(np.linalg.norm(points - points.mean(0), axis=1)))
    far = int(np.argmax(np.linalg.norm(points - points[start], axis=1)))
    keep = {start, far}

    def split(i: int, j: int) -> None:  # points strictly between i and j going forward around the ring
        idx = (np.arange(i + 1, j + (n if j <= i else 0)) % n) if (j - i) % n > 1 else np.zeros(0, int)
        if len(idx) == 0:
            return
        a, b = points[i], points[j]
        ab = b - a
        length = np.linalg.norm(ab)
        rel = points[idx] - a
        dist = (
            np.abs(rel[:, 0] * ab[1] - rel[:, 1] * ab[0]) / length
            if length > 1e-12
            else np.linalg.norm(rel, axis=1)
        )
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            m = int(idx[k])
            keep.add(m)
            split(i, m)
            split(m, j)

    split(start, far)
    split(far, start)
    return sorted(keep)


def manhattan_polygon(
    depth: np.ndarray, u: np.ndarray, config: LayoutConfig = LayoutConfig(), direction: float | None = None
) -> np.ndarray | None:
    """Manhattan-regularised polygon: perpendicular walls along ``direction`` (plan radians; default the
    data's dominant direction).

    The per-column points are rotated so the dominant direction is the x axis, split into wall runs by
    Douglas-Peucker, each run becomes an axis-aligned wall at the median of its points' coordinate,
    neighbouring parallel walls are merged (or joined by a short perpendicular wall), and corners are the
    intersections of consecutive walls. Returns None if the result is not a valid polygon.
    """
    points = depth_to_points(depth, u)
    raw = to_shapely(points)
    size = math.sqrt(max(raw.area, 1e-12))
    if direction is None:
        phi = wall_direction(points, _douglas_peucker_ring(points, config.simplify * size))
    else:
        phi = direction
    c, s = math.cos(-phi), math.sin(-phi)
    rot = np.array([[c, -s], [s, c]])
    p = points @ rot.T  # dominant direction -> x axis

    keep = _douglas_peucker_ring(p, config.simplify * size)
    n = len(p)
    walls = []  # (axis, value, weight): axis 0 -> wall of constant z (runs along x), 1 -> constant x
    for a, b in zip(keep, keep[1:] + keep[:1], strict=True):
        idx = np.arange(a, b + (n if b <= a else 0) + 1) % n
        seg = p[idx]
        d = seg[-1] - seg[0]
        axis = 0 if abs(d[0]) >= abs(d[1]) else 1
        coord = seg[:, 1] if axis == 0 else seg[:, 0]
        walls.append([axis, float(np.median(coord)), float(np.linalg.norm(d)), seg[-1]])
    walls = _merge_walls(walls, config.merge * size)
    if len(walls) < 4:
        return None
    corners = []
    for k in range(len(walls)):
        w0, w1 = walls[k], walls[(k + 1) % len(walls)]
        x = w1[1] if w1[0] == 1 else w0[1]
        z = w0[1] if w0[0] == 0 else w1[1]
        corners.append((x, z))
    poly = np.array(corners) @ rot  # rotate back
    shp = Polygon(poly)
    if not shp.is_valid or shp.area <= 0.25 * raw.area:
        return None
    return from_shapely(shp.simplify(1e-6, preserve_topology=True))


def _merge_walls(walls: list, merge_distance: float) -> list:
    """Merge consecutive parallel walls that are close; join far ones with a perpendicular wall."""
    changed = True
    while changed and len(walls) > 1:
        changed = False
        for k in range(len(walls)):
            w0, w1 = walls[k], walls[(k + 1) % len(walls)]
            if w0[0] != w1[0]:
                continue
            if abs(w0[1] - w1[1]) < merge_distance or min(w0[2], w1[2]) < 0.5 * merge_distance:
                total = w0[2] + w1[2]
                value = (w0[1] * w0[2] + w1[1] * w1[2]) / total if total > 0 else w0[1]
                merged = [w0[0], value, total, w1[3]]
                if k + 1 < len(walls):
                    walls[k : k + 2] = [merged]
                else:
                    walls[k] = merged
                    del walls[0]
            else:
                # A step between two parallel walls: a short perpendicular wall through their junction.
                junction = w0[3]
                axis = 1 - w0[0]
                step = [axis, float(junction[1] if axis == 0 else junction[0]), 0.0, junction]
                walls.insert(k + 1, step)
            changed = True
            break
    return walls
