"""The layout cue: how well each view's co-visible boundary points land on the other view's outline.

Under a pose, every co-visible boundary point of B must land on A's outline and every one of A's on B's.
:func:`outline_residuals` measures it (exactly, with the Jacobian), :func:`refine_pose` moves a pose to fit
it (Gauss-Newton). Scoring many poses needs only the distances: :func:`outline_distances` reads them from
each outline's :class:`DistanceField`, and :func:`layout_agreement` and :func:`best_length_along` turn them
into a score for a pose from any method and a translation length along a direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from gprcli.geometry.equirect import rotate_xz
from gprcli.geometry.pose import Pose
from gprcli.layout import Layout
from gprcli.registration.rigid import RansacConfig
from gprcli.types import Prediction


@dataclass(frozen=True)
class _Edges:
    """A polygon's K edges, from ``start`` to ``end``, and, where the polygon is star-shaped about the origin
    with its vertices in order of azimuth (a view's outline about its camera, as
    :func:`~gprcli.layout.polygon.raw_polygon` makes it), how far round each vertex is from the first."""

    start: np.ndarray  # (K, 2)
    end: np.ndarray  # (K, 2)
    length2: np.ndarray  # (K,) squared lengths, at least 1e-12
    turn: float  # +1 if the vertices go round the origin counter-clockwise in azimuth, -1 if clockwise
    around: np.ndarray | None  # (K + 1,) from 0 at vertex 0, increasing, to 2 pi back at it; None: not star

    @classmethod
    def of(cls, polygon: np.ndarray) -> _Edges:
        start = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
        end = np.roll(start, -1, axis=0)
        length2 = np.maximum(((end - start) ** 2).sum(1), 1e-12)
        angle = np.arctan2(start[:, 0], start[:, 1])
        step = np.mod(np.diff(np.r_[angle, angle[0]]) + math.pi, 2.0 * math.pi) - math.pi  # (-pi, pi]
        turn = 1.0 if step.sum() >= 0 else -1.0
        step = turn * step
        star = (bool(np.all(start.any(1))) and bool(np.all((step > 0) & (step < math.pi)))
                and abs(step.sum() - 2.0 * math.pi) < 1e-9)
        return cls(start, end, length2, turn, np.r_[0.0, np.cumsum(step)] if star else None)

    def around_of(self, points: np.ndarray) -> np.ndarray:
        """How far round from vertex 0 (M, 2) points' azimuths are, in [0, 2 pi)."""
        angle = np.arctan2(points[:, 0], points[:, 1]) - math.atan2(self.start[0, 0], self.start[0, 1])
        return np.mod(self.turn * angle, 2.0 * math.pi)


@lru_cache(maxsize=16)
def _edges_of(vertices: bytes) -> _Edges:
    return _Edges.of(np.frombuffer(vertices, dtype=np.float64).reshape(-1, 2))


def _nearest_among(points: np.ndarray, candidates: np.ndarray, edges: _Edges) -> tuple[np.ndarray, np.ndarray]:
    """For (M, 2) points and (M, C) candidate edges each, in increasing order: the nearest candidate's
    index (the first of equally near ones) and the nearest point on it. Coordinates one at a time:
    gathering from (K,) arrays is several times faster than from (K, 2) ones."""
    px, pz = points[:, 0:1], points[:, 1:2]
    sx, sz = edges.start[:, 0][candidates], edges.start[:, 1][candidates]
    ex, ez = edges.end[:, 0][candidates], edges.end[:, 1][candidates]
    dx, dz = ex - sx, ez - sz
    t = np.clip(((px - sx) * dx + (pz - sz) * dz) / edges.length2[candidates], 0.0, 1.0)
    # The end itself where t is 1, so that a vertex is the same point, and as near, from both its edges.
    at_end = t >= 1.0
    fx, fz = np.where(at_end, ex, sx + t * dx), np.where(at_end, ez, sz + t * dz)
    ox, oz = px - fx, pz - fz
    k = np.argmin(ox * ox + oz * oz, axis=1)
    rows = np.arange(len(points))
    return candidates[rows, k], np.stack([fx[rows, k], fz[rows, k]], -1)


# A point whose candidate edges (nearest_on_polygon) number more than this is measured against all; the
# others are measured in groups of at most these many candidates each.
_MAX_CANDIDATES = 48
_CANDIDATE_WIDTHS = (4, 12, _MAX_CANDIDATES)


def nearest_on_polygon(points: np.ndarray, polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For (M, 2) points, the nearest point on a polygon's boundary and that edge's unit normal (the edge
    turned a quarter; ties, at a vertex: the first edge).

    Exact, and fast for a view's outline about its camera: where the polygon is star-shaped about the
    origin, a point's nearest edge is among those whose azimuths lie within the angle that the disk through
    the edge at the point's own azimuth subtends at the origin; other points (and other polygons) are
    measured against every edge.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    edges = _edges_of(np.ascontiguousarray(polygon, dtype=np.float64).tobytes())
    k = len(edges.start)
    index = np.zeros(len(points), np.int64)
    foot = np.zeros((len(points), 2))
    every = np.ones(len(points), bool)
    if edges.around is not None and len(points):
        around, full = edges.around, 2.0 * math.pi
        angle = edges.around_of(points)
        own = np.clip(np.searchsorted(around, angle, side="right") - 1, 0, k - 1)  # the edge at its azimuth
        near = np.sort(np.mod(own[:, None] + np.arange(-1, 2)[None, :], k), axis=1)  # and its neighbours
        _, near_foot = _nearest_among(points, near, edges)
        reach = np.hypot(*(points - near_foot).T) * (1.0 + 1e-9) + 1e-12
        radius = np.hypot(points[:, 0], points[:, 1])
        half = np.arcsin(np.minimum(reach / np.maximum(radius, 1e-300), 1.0)) + 1e-9
        # The edges from the one at angle - half to the one at angle + half (cyclic, low may be negative).
        low = np.searchsorted(around, np.mod(angle - half, full), side="right") - 1
        low = np.where(angle - half < 0, low - k, low)
        high = np.searchsorted(around, np.mod(angle + half, full), side="right") - 1
        high = np.where(angle + half >= full, high + k, high)
        count = high - low + 1
        local = (radius > reach) & (count <= _MAX_CANDIDATES)
        smaller = 0
        for width in _CANDIDATE_WIDTHS:  # points with about as many candidates together: little padding
            group = local & (count > smaller) & (count <= width)
            smaller = width
            if group.any():
                offsets = np.minimum(np.arange(width)[None, :], (count[group] - 1)[:, None])
                candidates = np.sort(np.mod(low[group, None] + offsets, k), axis=1)
                index[group], foot[group] = _nearest_among(points[group], candidates, edges)
        every = ~local
    if every.any():
        candidates = np.broadcast_to(np.arange(k), (int(every.sum()), k))
        index[every], foot[every] = _nearest_among(points[every], candidates, edges)
    d = edges.end - edges.start
    normal = np.stack([-d[:, 1], d[:, 0]], -1) / np.sqrt(edges.length2)[:, None]
    return foot, normal[index]


def outline_residuals(
    theta_deg: float,
    t: np.ndarray,
    layout_a: Layout,
    layout_b: Layout,
    prediction: Prediction,
    config: RansacConfig,
    min_covisibility: float = 0.5,
) -> tuple[np.ndarray, np.ndarray]:
    """How far each view's co-visible boundary points land from the other view's outline under a pose.

    B's points go into A's frame and are measured against A's outline, A's into B's against B's; each
    signed point-to-edge distance is divided by the point's distance from its own camera (at least
    ``min_scale``; boundary errors grow with it). Returns residuals (M,) and their Jacobian (M, 3) in
    (theta radians, tx, tz).
    """
    points_b = layout_b.points[prediction.covisibility[1] >= min_covisibility]
    points_a = layout_a.points[prediction.covisibility[0] >= min_covisibility]
    scale = np.maximum(np.linalg.norm(np.concatenate([points_b, points_a]), axis=1), config.min_scale)
    forward = Pose(theta_deg, tuple(t))
    q = forward.apply(points_b)  # B's points in A's frame: R p_b + t
    foot, normal = nearest_on_polygon(q, layout_a.raw_polygon)
    r_b = ((q - foot) * normal).sum(1)
    rel = q - np.asarray(t)  # R p_b, whose derivative in theta is (z, -x)
    j_b = np.stack([normal[:, 0] * rel[:, 1] - normal[:, 1] * rel[:, 0], normal[:, 0], normal[:, 1]], -1)
    p = forward.inverse().apply(points_a)  # A's points in B's frame: R(-theta) (p_a - t)
    foot, normal = nearest_on_polygon(p, layout_b.raw_polygon)
    r_a = ((p - foot) * normal).sum(1)
    c, s = math.cos(math.radians(theta_deg)), math.sin(math.radians(theta_deg))
    # d p / d t = -R(-theta), whose rows are (c, -s) and (s, c) for (x, z); d p / d theta = (-z, x) of p
    n_rt = -np.stack([normal[:, 0] * c + normal[:, 1] * s, -normal[:, 0] * s + normal[:, 1] * c], -1)
    j_a = np.concatenate([(-normal[:, 0] * p[:, 1] + normal[:, 1] * p[:, 0])[:, None], n_rt], -1)
    return np.concatenate([r_b, r_a]) / scale, np.concatenate([j_b, j_a]) / scale[:, None]


@dataclass(frozen=True)
class DistanceField:
    """Distance to a polygon's boundary, sampled on a grid and read bilinearly.

    The grid covers the polygon and ``margin`` around it at ``cell`` spacing (a cell is at most 1/1024 of
    the covered extent); its values come from OpenCV's exact Euclidean distance transform of the
    rasterised outline, so a reading is within about one cell of the exact distance. Beyond the grid the
    distance to the grid's edge is added. Attributes: origin (2,) the (x, z) of cell (0, 0)'s centre, the
    cell size, and the (rows = z, columns = x) values.
    """

    origin: np.ndarray
    cell: float
    values: np.ndarray

    @classmethod
    def of(cls, polygon: np.ndarray, margin: float = 3.0, cells: int = 1024) -> DistanceField:
        polygon = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
        low, high = polygon.min(0) - margin, polygon.max(0) + margin
        cell = float((high - low).max()) / (cells - 1)
        shape = np.ceil((high - low) / cell).astype(int) + 1
        image = np.full((shape[1], shape[0]), 255, np.uint8)
        bits = 4  # cv2.polylines' sub-pixel vertex precision
        vertices = np.round((polygon - low) / cell * (1 << bits)).astype(np.int32)
        cv2.polylines(image, [vertices.reshape(-1, 1, 2)], True, 0, 1, cv2.LINE_8, bits)
        values = cv2.distanceTransform(image, cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(np.float64) * cell
        return cls(low, cell, values)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Distances of (..., 2) points to the outline: (...)."""
        points = np.asarray(points, dtype=np.float64)
        rows, cols = self.values.shape
        xy = (points - self.origin) / self.cell
        inside = np.stack([np.clip(xy[..., 0], 0, cols - 1), np.clip(xy[..., 1], 0, rows - 1)], -1)
        beyond = np.linalg.norm(xy - inside, axis=-1) * self.cell
        i0 = np.minimum(inside.astype(int), [cols - 2, rows - 2])
        fx, fz = (inside - i0)[..., 0], (inside - i0)[..., 1]
        v = self.values
        top = v[i0[..., 1], i0[..., 0]] * (1 - fx) + v[i0[..., 1], i0[..., 0] + 1] * fx
        bottom = v[i0[..., 1] + 1, i0[..., 0]] * (1 - fx) + v[i0[..., 1] + 1, i0[..., 0] + 1] * fx
        return top * (1 - fz) + bottom * fz + beyond


@lru_cache(maxsize=16)
def _field(vertices: bytes) -> DistanceField:
    return DistanceField.of(np.frombuffer(vertices, dtype=np.float64).reshape(-1, 2))


def distance_field(polygon: np.ndarray) -> DistanceField:
    """The :class:`DistanceField` of a polygon, kept for the polygons in use (a pair's two outlines are
    scored under dozens of poses)."""
    return _field(np.ascontiguousarray(polygon, dtype=np.float64).tobytes())


def outline_distances(
    rotation_deg: float,
    translations: np.ndarray,
    layout_a: Layout,
    layout_b: Layout,
    prediction: Prediction,
    config: RansacConfig = RansacConfig(),
    min_covisibility: float = 0.5,
) -> np.ndarray:
    """The magnitudes of :func:`outline_residuals` for P translations with one rotation at once: (P, M).

    The distance of each co-visible point to the other view's outline (its :class:`DistanceField`), over
    its distance from its own camera, without the Jacobian; the scores of a pose (agreement, MSAC cost)
    need no more. ``translations``: (P, 2) or (2,).
    """
    t = np.asarray(translations, dtype=np.float64).reshape(-1, 2)
    points_b = layout_b.points[prediction.covisibility[1] >= min_covisibility]
    points_a = layout_a.points[prediction.covisibility[0] >= min_covisibility]
    scale = np.maximum(np.linalg.norm(np.concatenate([points_b, points_a]), axis=1), config.min_scale)
    theta = math.radians(rotation_deg)
    q = rotate_xz(points_b, theta)[None] + t[:, None]  # B's points in A's frame, (P, Mb, 2)
    p = rotate_xz(points_a[None] - t[:, None], -theta)  # A's points in B's frame, (P, Ma, 2)
    d = np.concatenate([distance_field(layout_a.raw_polygon)(q), distance_field(layout_b.raw_polygon)(p)], axis=1)
    return d / scale[None]


def layout_agreement(pose: Pose, layout_a: Layout, layout_b: Layout, prediction: Prediction,
                     config: RansacConfig = RansacConfig()) -> float:
    """Fraction of both views' co-visible boundary points that land within ``refine_threshold`` of the
    other view's outline under ``pose`` (0 when there are none): a score for a pose from any method."""
    d = outline_distances(pose.rotation_deg, pose.t, layout_a, layout_b, prediction, config)[0]
    return float(np.mean(d < config.refine_threshold)) if len(d) else 0.0


def _truncated_cost(r: np.ndarray, threshold: float) -> float:
    """The cost that :func:`refine_pose` lowers: sum of min(r^2, threshold^2)."""
    return float(np.minimum(r * r, threshold * threshold).sum())


def refine_pose(
    pose: Pose,
    layout_a: Layout,
    layout_b: Layout,
    prediction: Prediction,
    config: RansacConfig,
    fix_rotation: bool = False,
) -> tuple[Pose, bool]:
    """Refine a pose by aligning each view's co-visible boundary points with the other view's outline.

    RANSAC's pose rests on the predicted correspondences; the layouts themselves say more about the
    pose: every co-visible boundary point of B must land on A's outline, and every one of A's on B's.
    Gauss-Newton on :func:`outline_residuals`; points farther off than ``refine_threshold`` are outliers.
    It stops at the first step that would raise the truncated cost (sum of min(r^2, threshold^2)), keeping
    the pose before it. Where the nearest edges change under a step, the steps overshoot and oscillate:
    taking every step, 72 of the 99 refinements of `gpr eval` on the 18 real pairs ran all 10 iterations,
    their last steps up to 0.21 camera heights long. Stopping there, `gpr reconstruct`'s 10-view
    `homes_test` room (tour s9700_00036) measures the layouts 798 times instead of 1061, with the same poses
    to 1e-6; `gpr eval --limit 100` on `synth_val` and `homes_val2`, where it was checked first, answers
    the same pairs with the same right answers (2D IoU 0.8698 -> 0.8702 and 0.4324 -> 0.4324); the 18 real
    pairs keep their poses (errors equal to 1e-5; R-mAA@10 0.928, T-mAA@10 0.872; 2D IoU 0.7285 -> 0.7282,
    plans' straightening flipping on rounding). On 400 homes-world test pairs (`python bench/structure.py
    --data homes_test --per-kind 200 --weights-list 0`) one right answer is refused (172 -> 171 right of
    200 within one partial room; its pose nearer the truth but fitting the layouts worse), and `python
    bench/rejection.py` rejects the same 56 of 59 wrong poses. The refined pose is kept if at least as many
    points fit it as fitted the original. With ``fix_rotation`` only the translation moves.
    Returns (pose, whether it was refined).
    """
    if config.refine_iterations <= 0:
        return pose, False
    theta, t = pose.rotation_deg, pose.t.copy()
    r, jac = outline_residuals(theta, t, layout_a, layout_b, prediction, config)
    if len(r) < config.min_inliers:
        return pose, False
    start_inliers = int((np.abs(r) < config.refine_threshold).sum())
    cost = _truncated_cost(r, config.refine_threshold)
    for _ in range(config.refine_iterations):
        inlier = np.abs(r) < config.refine_threshold
        if inlier.sum() < 3:
            return pose, False
        if fix_rotation:
            step = np.concatenate([[0.0], np.linalg.lstsq(jac[inlier, 1:], -r[inlier], rcond=None)[0]])
        else:
            step = np.linalg.lstsq(jac[inlier], -r[inlier], rcond=None)[0]
        new_theta, new_t = theta + math.degrees(step[0]), t + step[1:]
        new_r, new_jac = outline_residuals(new_theta, new_t, layout_a, layout_b, prediction, config)
        new_cost = _truncated_cost(new_r, config.refine_threshold)
        if new_cost > cost:  # the step overshot (the nearest edges changed under it): keep the pose before
            break
        theta, t, r, jac, cost = new_theta, new_t, new_r, new_jac, new_cost
        if abs(step[0]) < 1e-5 and np.abs(step[1:]).max() < 1e-5:
            break
    if int((np.abs(r) < config.refine_threshold).sum()) < start_inliers:
        return pose, False
    return Pose(theta, tuple(t)), True


def best_length_along(
    rotation_deg: float,
    phi_deg: float,
    layout_a: Layout,
    layout_b: Layout,
    prediction: Prediction,
    config: RansacConfig = RansacConfig(),
    lengths: np.ndarray | None = None,
) -> tuple[float, float]:
    """The translation length along a known direction under which the layouts fit each other best.

    Bearings give the direction of B's centre but not its distance; the layouts do. Each candidate length
    (camera heights; default 80 log-spaced from 0.1 to 12) is scored by the MSAC cost of
    :func:`outline_distances` (truncated at ``refine_threshold``), all at once; the best is refined by a parabola
    through its neighbours' costs in log length. Args: the rotation and the direction (longitude of B's
    centre in A's frame), degrees. Returns (length, its :func:`layout_agreement`).
    """
    if lengths is None:
        lengths = np.geomspace(0.1, 12.0, 80)
    d = np.array([math.sin(math.radians(phi_deg)), math.cos(math.radians(phi_deg))])
    limit = config.refine_threshold
    r = outline_distances(rotation_deg, lengths[:, None] * d[None], layout_a, layout_b, prediction, config)
    costs = np.mean(np.minimum(r * r, limit * limit), axis=1) if r.shape[1] else np.zeros(len(lengths))
    best = int(np.argmin(costs))
    length = float(lengths[best])
    if 0 < best < len(lengths) - 1:
        c0, c1, c2 = costs[best - 1: best + 2]
        curvature = c0 - 2.0 * c1 + c2
        if curvature > 0:
            step = math.log(lengths[best + 1] / lengths[best])
            length *= math.exp(float(np.clip(0.5 * (c0 - c2) / curvature, -1.0, 1.0)) * step)
    pose = Pose(rotation_deg, tuple(length * d))
    return length, layout_agreement(pose, layout_a, layout_b, prediction, config)
