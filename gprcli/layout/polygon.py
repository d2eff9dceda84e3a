"""A view's outline from its per-column points: the raw polygon through them, and the Manhattan polygon
(every wall along the room's wall direction or its perpendicular)."""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry import Polygon

from gprcli.errors import GeometryError
from gprcli.geometry.equirect import depth_to_points
from gprcli.geometry.polygon import from_shapely, largest_polygon, to_shapely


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
    depth: np.ndarray, u: np.ndarray, direction: float | None, *, simplify: float, merge: float
) -> np.ndarray | None:
    """Manhattan-regularised polygon: perpendicular walls along ``direction`` (plan radians; None: the
    data's dominant direction). ``simplify`` and ``merge`` are :class:`~gprcli.layout.view.LayoutConfig`'s.

    The per-column points are rotated so the dominant direction is the x axis, split into wall runs by
    Douglas-Peucker, each run becomes an axis-aligned wall at the median of its points' coordinate,
    neighbouring parallel walls are merged (or joined by a short perpendicular wall), and corners are the
    intersections of consecutive walls. Returns None if the result is not a valid polygon.
    """
    points = depth_to_points(depth, u)
    raw = to_shapely(points)
    size = math.sqrt(max(raw.area, 1e-12))
    if direction is None:
        phi = wall_direction(points, _douglas_peucker_ring(points, simplify * size))
    else:
        phi = direction
    c, s = math.cos(-phi), math.sin(-phi)
    rot = np.array([[c, -s], [s, c]])
    p = points @ rot.T  # dominant direction -> x axis

    keep = _douglas_peucker_ring(p, simplify * size)
    n = len(p)
    walls = []  # (axis, value, weight): axis 0 -> wall of constant z (runs along x), 1 -> constant x
    for a, b in zip(keep, keep[1:] + keep[:1], strict=True):
        idx = np.arange(a, b + (n if b <= a else 0) + 1) % n
        seg = p[idx]
        d = seg[-1] - seg[0]
        axis = 0 if abs(d[0]) >= abs(d[1]) else 1
        coord = seg[:, 1] if axis == 0 else seg[:, 0]
        walls.append([axis, float(np.median(coord)), float(np.linalg.norm(d)), seg[-1]])
    walls = _merge_walls(walls, merge * size)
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
