"""Walls: a ring of boundary points -> one clean room polygon of straight walls meeting at corners.

Plan (X, Z) coordinates in camera-height units, in the frame of the camera that saw the points: the camera
is at the origin and the points go round it in order, one per panorama column
(:mod:`gprcli.geometry.equirect`). Angles are plan angles ``atan2(Z, X)`` in radians.

:func:`fit_walls`, step by step:

1. **Runs.** The ring is split into runs of points, one straight wall each, by an optimal penalised fit
   (:func:`segment_ring`): the split minimises the points' squared distances to their run's line, each
   over its own noise variance, plus a fixed cost per wall (the Bayesian information criterion: three
   parameters per wall). The noise of each point (which grows with its distance from the camera) sets
   how far points may stray from their wall. Runs of fewer than ``min_points`` points (an occlusion
   edge, a rounded corner, a glitch) are not walls: their neighbours meet across them.
2. **Lines.** A weighted total-least-squares line through each run, reweighted (Huber) so that a few
   stray points (furniture, a doorway) do not tilt it.
3. **Merging.** Neighbouring walls become one when the line through both runs moves neither by more than
   its allowance: two standard deviations of the noise at the wall's ends, at least ``tolerance`` of the
   room's size.
4. **Snapping.** A wall within ``snap_deg`` of the room's wall direction (or its perpendicular) is turned
   onto it when the turn moves its ends within the same allowance: a long wall 10 deg off is a diagonal
   wall, a short one is noise. Walls further off keep their angle (bay windows, non-Manhattan rooms).
   The direction is measured from the image (:mod:`gprcli.layout.manhattan`) or, without one, from the walls.
   Neighbouring snapped walls that are parallel and within their allowance of one line are merged.
5. **Corners.** Where one wall's run ends and the next begins, three joins compete: the walls'
   intersection (within ``reach`` of both runs' ends), a connecting edge between the two runs' ends (at
   an occlusion it runs along the camera's ray), and for parallel snapped walls a perpendicular step.
   Each is scored by how well it explains the points there as the camera saw them (each point on it,
   none hidden behind it) plus the penalty per extra vertex; the cheapest wins, the simpler on a near
   tie, so that no join claims floor that no point shows.
6. **Small features.** Walls are removed, the least significant first, while removing one changes the
   polygon by less than a square of side ``min_feature`` of the room's size, or by a sliver narrower than
   ``min_width``: jogs, notches and spikes of noise, not parts of the room. A polygon that crosses itself
   (a tangle of short walls near the camera) first loses the wall whose removal untangles it.
7. **Check.** The polygon must be simple and overlap the raw ring by ``min_iou``; otherwise the fit is
   tried again without snapping, and failing that :func:`fit_walls` returns None (the caller keeps the
   raw outline).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import Polygon

from gprcli.errors import GeometryError
from gprcli.geometry.polygon import iou, to_shapely

# Strips of the difference between two polygons narrower than this fraction of the sliver width are float
# rounding where the polygons share an edge (:func:`difference_pieces`); real pieces are a thousand times wider.
HAIR = 1e-3


@dataclass(frozen=True)
class WallConfig:
    """How boundary points become walls. Lengths are fractions of the room's size (the square root of the
    area the points enclose), so the same settings serve a closet and a hall.

    Attributes:
        penalty: cost of one more wall in the penalised fit, in chi-square units; default ``3 ln N`` for N
            points (BIC, three parameters per wall: angle, offset and where it ends).
        min_points: points a run needs to be a wall (a line needs two; four give its angle support).
        tolerance: the least a merge or a snap may move a wall's end (at least two standard deviations of
            the points' noise there).
        snap_deg: walls further than this from the wall direction (or its perpendicular) keep their angle.
        reach: how far from the runs' ends two walls may be extended to meet.
        min_feature: removing a wall that changes the polygon by less than a square of this side is noise
            removal (0.08: 0.3 m in a 4 m room).
        min_width: so is removing one that changes it by a sliver (a spike, a notch, a jog along a wall)
            narrower than this on average, however long (0.02: 8 cm in a 4 m room).
        min_iou: the fit must overlap the raw ring at least this much (IoU), else it is not used.
    """

    penalty: float | None = None
    min_points: int = 4
    tolerance: float = 0.03
    snap_deg: float = 15.0
    reach: float = 0.25
    min_feature: float = 0.08
    min_width: float = 0.02
    min_iou: float = 0.8


@dataclass(frozen=True)
class Wall:
    """One edge of a fitted room polygon.

    Attributes:
        start, end: (2,) corners (X, Z); the room lies to the left going from start to end.
        points: boundary points that support it; 0 for a connecting edge (the side of an occlusion, or a
            step between parallel walls that no points saw).
        residual: root-mean-square distance of those points to the wall's line (camera heights).
        snapped: whether its angle was set to the wall direction (or its perpendicular).
    """

    start: np.ndarray
    end: np.ndarray
    points: int
    residual: float
    snapped: bool

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    @property
    def angle(self) -> float:
        """Plan angle of start -> end, radians in (-pi, pi]."""
        d = self.end - self.start
        return math.atan2(d[1], d[0])


@dataclass(frozen=True)
class WallFit:
    """A room polygon of walls, counter-clockwise: ``walls[k].end`` is ``walls[k + 1].start``.

    Attributes:
        walls: the edges in order around the room.
        direction: the wall direction snapped to (plan radians, modulo 90 deg, in [-45, 45) deg).
    """

    walls: tuple[Wall, ...]
    direction: float

    @property
    def polygon(self) -> np.ndarray:
        """(K, 2) corners (X, Z), counter-clockwise, not closed."""
        return np.array([w.start for w in self.walls], dtype=np.float64)


@dataclass
class _Line:
    """A wall while fitting: its run of points and a line through them."""

    index: np.ndarray  # (m,) ring indices of its points, in ring order
    centre: np.ndarray  # (2,) a point on the line
    tangent: np.ndarray  # (2,) unit, pointing from the run's first point towards its last
    weights: np.ndarray  # (m,) robust weights of the points
    residual: float  # RMS distance of the points to the line
    snapped: bool = False

    @property
    def normal(self) -> np.ndarray:
        return np.array([-self.tangent[1], self.tangent[0]])

    def extent(self, points: np.ndarray) -> tuple[float, float]:
        s = (points[self.index] - self.centre) @ self.tangent
        return float(s.min()), float(s.max())

    def angle(self) -> float:
        return math.atan2(self.tangent[1], self.tangent[0])


def segment_ring(points: np.ndarray, noise: np.ndarray, penalty: float) -> list[np.ndarray]:
    """Split a closed ring of points into runs that are straight lines, optimally.

    Minimises, over all splits, the sum over runs of the points' weighted squared distances to the run's
    total-least-squares line (weights ``1 / noise**2``) plus ``penalty`` per run. The ring is cut at a
    point (the one farthest from the centroid, a corner in any room), solved exactly by dynamic
    programming over prefix sums of the points' moments (O(N^2)), then solved again cut at a run end of
    that solution in case the first cut was not a corner; the cheaper split is kept.

    Args:
        points: (N, 2) ring of points in order.
        noise: (N,) standard deviation of each point's position (same unit as the points), > 0.
        penalty: cost of one run.
    Returns:
        Runs as arrays of ring indices, each in ring order, together covering every point once.
    """
    points = np.asarray(points, dtype=np.float64)
    weights = 1.0 / np.asarray(noise, dtype=np.float64) ** 2
    start = int(np.argmax(np.linalg.norm(points - points.mean(0), axis=1)))
    total, runs = _segment_from(points, weights, penalty, start)
    if len(runs) > 1:
        other_total, other = _segment_from(points, weights, penalty, int(runs[len(runs) // 2][0]))
        if other_total < total:
            runs = other
    return runs


def _segment_from(points: np.ndarray, weights: np.ndarray, penalty: float, start: int) -> tuple[float, list]:
    n = len(points)
    order = (start + np.arange(n)) % n
    q, w = points[order], weights[order]
    # Prefix sums of the weighted moments: run [i, j) of the cut ring has moments prefix[:, j] - prefix[:, i].
    moments = np.stack([w, w * q[:, 0], w * q[:, 1], w * q[:, 0] ** 2, w * q[:, 1] ** 2, w * q[:, 0] * q[:, 1]])
    prefix = np.concatenate([np.zeros((6, 1)), np.cumsum(moments, axis=1)], axis=1)
    s = prefix[:, None, :] - prefix[:, :, None]  # (6, i, j)
    with np.errstate(divide="ignore", invalid="ignore"):
        total = np.where(s[0] > 0, s[0], np.inf)
        cxx = s[3] - s[1] ** 2 / total
        cyy = s[4] - s[2] ** 2 / total
        cxy = s[5] - s[1] * s[2] / total
    # Weighted squared distances to the best line: the scatter matrix's smaller eigenvalue.
    cost = np.maximum(0.5 * (cxx + cyy) - np.sqrt(np.maximum(0.25 * (cxx - cyy) ** 2 + cxy**2, 0.0)), 0.0)
    cost = np.where(np.triu(np.ones((n + 1, n + 1), bool), 1), cost, np.inf)
    best = np.full(n + 1, np.inf)
    best[0] = 0.0
    previous = np.zeros(n + 1, dtype=int)
    for j in range(1, n + 1):
        candidates = best[:j] + cost[:j, j] + penalty
        i = int(np.argmin(candidates))
        best[j], previous[j] = candidates[i], i
    cuts = [n]
    while cuts[-1] > 0:
        cuts.append(int(previous[cuts[-1]]))
    cuts = cuts[::-1]
    return float(best[n]), [order[a:b] for a, b in zip(cuts, cuts[1:], strict=False)]


def fit_line(
    points: np.ndarray, weights: np.ndarray, huber: float = 2.0, iterations: int = 5
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Robust weighted total-least-squares line through points.

    Args:
        points: (m, 2), m >= 2, in order along the line.
        weights: (m,) inverse variances of the points' positions.
        huber: distances beyond this many standard deviations are downweighted (Huber).
    Returns:
        centre (2,) on the line, unit tangent (2,) pointing from the first point towards the last, the
        robust weights (m,), and the RMS distance of the points to the line.
    """
    robust = weights.copy()
    sigma = 1.0 / np.sqrt(weights)
    for _ in range(iterations):
        centre = (robust[:, None] * points).sum(0) / robust.sum()
        d = points - centre
        scatter = (robust[:, None, None] * d[:, :, None] * d[:, None, :]).sum(0)
        _, vectors = np.linalg.eigh(scatter)
        tangent, normal = vectors[:, 1], vectors[:, 0]
        robust = weights * np.minimum(1.0, huber / np.maximum(np.abs(d @ normal) / sigma, 1e-12))
    if (points[-1] - points[0]) @ tangent < 0:
        tangent = -tangent
    return centre, tangent, robust, float(np.sqrt(np.mean((d @ normal) ** 2)))


def _line(points: np.ndarray, weights: np.ndarray, index: np.ndarray) -> _Line:
    centre, tangent, robust, residual = fit_line(points[index], weights[index])
    return _Line(index, centre, tangent, robust, residual)


def _moves_within(old: _Line, centre: np.ndarray, tangent: np.ndarray, points: np.ndarray,
                  allowance: np.ndarray) -> bool:
    """Whether the line (centre, tangent) stays within ``allowance`` (per point) of ``old`` at the two
    extreme points of ``old``'s run."""
    normal = np.array([-tangent[1], tangent[0]])
    s = (points[old.index] - old.centre) @ old.tangent
    for k in (int(np.argmin(s)), int(np.argmax(s))):
        end = old.centre + s[k] * old.tangent
        if abs(float((end - centre) @ normal)) > allowance[old.index[k]]:
            return False
    return True


def _wrap90(angle: float) -> float:
    """An angle modulo 90 deg, in [-45, 45) deg (radians)."""
    return (angle + math.pi / 4) % (math.pi / 2) - math.pi / 4


def _replace_pair(lines: list[_Line], k: int, merged: _Line) -> list[_Line]:
    """Lines k and k + 1 (cyclically) replaced by ``merged``."""
    if k + 1 < len(lines):
        return lines[:k] + [merged] + lines[k + 2 :]
    return [merged] + lines[1:-1]


def _merge_collinear(lines: list[_Line], points: np.ndarray, weights: np.ndarray,
                     allowance: np.ndarray) -> list[_Line]:
    """Merge neighbouring lines while the line through both runs moves neither beyond its allowance, the
    merge whose line fits best first."""
    while len(lines) > 3:
        best = None
        for k in range(len(lines)):
            a, b = lines[k], lines[(k + 1) % len(lines)]
            merged = _line(points, weights, np.concatenate([a.index, b.index]))
            if (_moves_within(a, merged.centre, merged.tangent, points, allowance)
                    and _moves_within(b, merged.centre, merged.tangent, points, allowance)
                    and (best is None or merged.residual < best[1].residual)):
                best = (k, merged)
        if best is None:
            break
        lines = _replace_pair(lines, *best)
    return lines


def _snap(lines: list[_Line], points: np.ndarray, direction: float, allowance: np.ndarray,
          snap_deg: float) -> list[_Line]:
    """Each line near the wall direction turned onto it where the turn keeps it within its allowance;
    then neighbouring snapped lines that are parallel and within their allowance of one line merged."""
    out = []
    for line in lines:
        delta = _wrap90(line.angle() - direction)
        c, s = math.cos(delta), math.sin(delta)
        tangent = np.array([c * line.tangent[0] + s * line.tangent[1], -s * line.tangent[0] + c * line.tangent[1]])
        if abs(delta) <= math.radians(snap_deg) and _moves_within(line, line.centre, tangent, points, allowance):
            line = _Line(line.index, line.centre, tangent, line.weights, line.residual, True)
        out.append(line)
    k = 0
    while len(out) > 3 and k < len(out):
        a, b = out[k], out[(k + 1) % len(out)]
        if a.snapped and b.snapped and abs(a.tangent @ b.tangent) > 1.0 - 1e-9:
            index, w = np.concatenate([a.index, b.index]), np.concatenate([a.weights, b.weights])
            centre = (w[:, None] * points[index]).sum(0) / w.sum()
            if (_moves_within(a, centre, a.tangent, points, allowance)
                    and _moves_within(b, centre, a.tangent, points, allowance)):
                residual = float(np.sqrt(np.mean(((points[index] - centre) @ a.normal) ** 2)))
                out = _replace_pair(out, k, _Line(index, centre, a.tangent, w, residual, True))
                continue
        k += 1
    return out


def _intersect(a: _Line, b: _Line) -> np.ndarray | None:
    det = a.tangent[0] * b.tangent[1] - a.tangent[1] * b.tangent[0]
    if abs(det) < 1e-9:
        return None
    rel = b.centre - a.centre
    return a.centre + (rel[0] * b.tangent[1] - rel[1] * b.tangent[0]) / det * a.tangent


def _project(line: _Line, p: np.ndarray) -> np.ndarray:
    return line.centre + ((p - line.centre) @ line.tangent) * line.tangent


@dataclass
class _Scene:
    """What every junction decision needs: the points, their allowances and the cost of a vertex."""

    points: np.ndarray  # (N, 2) in ring order
    allowance: np.ndarray  # (N,) how far a wall may pass from each point
    reach: float  # how far walls may be extended beyond their runs to meet
    penalty: float  # cost of one more vertex, chi-square units
    junctions: dict = field(default_factory=dict)  # (id(a), id(b)) -> chosen vertices

    def ring_range(self, first: int, last: int) -> np.ndarray:
        """Ring indices from ``first`` to ``last`` inclusive, going forward."""
        n = len(self.points)
        return (first + np.arange((last - first) % n + 1)) % n

    def misfit(self, chain: list[np.ndarray], index: np.ndarray) -> float:
        """How badly a local piece of polygon (a polyline) explains the points ``index`` as the camera
        saw them: each point should lie on it (its distance over half its allowance) and none may be
        hidden behind it (a segment crossing the point's ray more than its allowance nearer the camera;
        segments nearly along the ray, as at an occlusion, hide nothing). Squared errors, at most 9 each
        (three halves of the allowance, or hidden: just wrong)."""
        p, allow = self.points[index], self.allowance[index]
        chain = np.asarray(chain)
        a, b = chain[:-1], chain[1:]
        ab = b - a
        t = np.clip(np.einsum("mkj,kj->mk", p[:, None] - a[None], ab) / np.maximum((ab**2).sum(1), 1e-24), 0.0, 1.0)
        distance = np.linalg.norm(p[:, None] - (a[None] + t[..., None] * ab[None]), axis=2).min(axis=1)
        depth = np.linalg.norm(p, axis=1)
        ray = p / depth[:, None]
        across = np.stack([-ray[:, 1], ray[:, 0]], -1)
        sa, sb = across @ a.T, across @ b.T  # (m, k) signed distances of the segment ends from each ray
        proper = (sa * sb < 0) & (np.minimum(np.abs(sa), np.abs(sb)) > 0.1 * allow[:, None])
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(proper, sa / (sa - sb), 0.0)
        along = np.einsum("mj,kj->mk", ray, a) + f * np.einsum("mj,kj->mk", ray, ab)
        hidden = (proper & (along > 0) & (along < (depth - allow)[:, None])).any(axis=1)
        error = np.where(hidden, np.inf, distance / (0.5 * allow))
        return float(np.minimum(error**2, 9.0).sum())


def _junction(a: _Line, b: _Line, scene: _Scene) -> list[np.ndarray]:
    """Where wall ``a`` hands over to the next wall ``b``: [corner] or [end of a, start of b] (a
    connecting edge between them).

    The candidates, in order: the walls' intersection (within ``reach`` of both runs' ends); a connecting
    edge from the end of a's run to the start of b's (at an occlusion, nearly along the camera's ray); and,
    for two parallel snapped walls, a step perpendicular to both at the end of the nearer one. Each is
    scored by how well it explains the points from the middle of a's run to the middle of b's as the
    camera saw them (:meth:`_Scene.misfit`), plus ``penalty`` per vertex; the cheapest wins, the earlier
    when within one unit of it: a step that no point supports would claim floor nobody saw.
    """
    key = (id(a), id(b))
    if key in scene.junctions:
        return scene.junctions[key]
    points = scene.points
    end_a, start_b = points[a.index[-1]], points[b.index[0]]
    mid_a, mid_b = int(a.index[len(a.index) // 2]), int(b.index[len(b.index) // 2])
    index = scene.ring_range(mid_a, mid_b)
    first, last = _project(a, points[mid_a]), _project(b, points[mid_b])
    pa, pb = _project(a, end_a), _project(b, start_b)
    candidates = []
    x = _intersect(a, b)
    if x is not None and np.linalg.norm(x - end_a) <= scene.reach and np.linalg.norm(x - start_b) <= scene.reach:
        candidates.append([x])
    candidates.append([pa, pb])
    if a.snapped and b.snapped and abs(a.tangent @ b.tangent) > 1.0 - 1e-9:
        # The far wall's end near a step is hidden behind the near one or seen too obliquely to place.
        candidates.append([pa, _project(b, pa)] if np.linalg.norm(pa) <= np.linalg.norm(pb) else [_project(a, pb), pb])
    costs = np.array([scene.misfit([first, *c, last], index) + scene.penalty * len(c) for c in candidates])
    chosen = candidates[int(np.flatnonzero(costs <= costs.min() + 1.0)[0])]
    scene.junctions[key] = chosen
    return chosen


def _corners(lines: list[_Line], scene: _Scene) -> list[tuple[np.ndarray, int]]:
    """The polygon as (vertex, index of the line whose edge leaves it; -1 for a connecting edge)."""
    out = []
    for k, a in enumerate(lines):
        following = (k + 1) % len(lines)
        vertices = _junction(a, lines[following], scene)
        if len(vertices) == 2:
            out.append((vertices[0], -1))
        out.append((vertices[-1], following))
    return out


def _polygon(corners: list[tuple[np.ndarray, int]]) -> Polygon:
    return Polygon(np.array([c for c, _ in corners]))


def small_feature_change(before: Polygon, after: Polygon, feature: float, width: float) -> float | None:
    """How much a simplification changes a room polygon, if only by noise.

    The change is noise when the area between the two polygons is less than a square of side ``feature``,
    or when every piece of it (:func:`difference_pieces`) is a sliver (a spike, a notch, a jog along a
    wall) narrower than ``width`` on average (twice the piece's area over its perimeter), however long.
    Lengths in the polygons' unit (:attr:`WallConfig.min_feature` and :attr:`WallConfig.min_width` times
    the room's size).

    Args:
        before, after: valid polygons.
        feature: side of the largest negligible square.
        width: mean width of the widest negligible sliver.
    Returns:
        The area of the symmetric difference, or None where the change is more than noise.
    """
    difference = before.symmetric_difference(after)
    change = float(difference.area)
    return change if only_noise(difference, feature, width) else None


def only_noise(difference, feature: float, width: float) -> bool:
    """Whether the area between two polygons (their symmetric difference) is noise by the rule of
    :func:`small_feature_change`: less than a ``feature`` square, or slivers narrower than ``width``."""
    return (float(difference.area) < feature**2
            or all(is_sliver(g, width) for g in difference_pieces(difference, width)))


def difference_pieces(difference, width: float) -> list[Polygon]:
    """The pieces of the area between two polygons (their symmetric difference), without hairlines.

    Where the two polygons share an edge only to float rounding, the difference holds a strip of no width
    along it, joined to a real piece: it adds no area but its length to the piece's perimeter, and a piece
    0.18 of the room's size wide then measures as a sliver 0.05 wide (one real view's wall fit removed a
    real wall on a 5e-7 change of its boundary). An opening by half of ``HAIR`` of ``width`` (shrink, then
    grow back) drops the strips and leaves every real piece as it is to that width."""
    hair = 0.5 * HAIR * width
    opened = difference.buffer(-hair, join_style="mitre").buffer(hair, join_style="mitre")
    return [g for g in getattr(opened, "geoms", [opened]) if g.area > 0]


def is_sliver(piece, width: float) -> bool:
    """Whether a shapely polygon is narrower than ``width`` on average: twice its area over its perimeter
    (the width of a long strip, a quarter of a long triangle's height)."""
    return 2.0 * piece.area < width * piece.length


def _remove_small_features(lines: list[_Line], scene: _Scene, feature: float, width: float,
                           raw: Polygon) -> list[_Line]:
    """Drop walls, the least significant first, while removing one takes corners off the polygon and
    changes it by less than a ``feature`` square or only by slivers narrower than ``width`` (each piece's
    mean width: twice its area over its perimeter). While the polygon crosses itself (a tangle of short
    walls, typically near the camera), the wall whose removal leaves a simple polygon closest to the raw
    ring goes first."""
    while len(lines) > 3:
        corners = _corners(lines, scene)
        poly = _polygon(corners)
        if not poly.is_valid:
            untangled = []
            for k in range(len(lines)):
                trial = lines[:k] + lines[k + 1 :]
                trial_poly = _polygon(_corners(trial, scene))
                if trial_poly.is_valid:
                    untangled.append((raw.symmetric_difference(trial_poly).area, k, trial))
            if not untangled:
                break
            lines = min(untangled, key=lambda t: t[:2])[2]
            continue
        trials = []
        for k in range(len(lines)):
            trial = lines[:k] + lines[k + 1 :]
            trial_corners = _corners(trial, scene)
            trial_poly = _polygon(trial_corners)
            if len(trial_corners) < len(corners) and trial_poly.is_valid:
                difference = poly.symmetric_difference(trial_poly)
                trials.append((float(difference.area), k, trial, difference))
        # The least change that is only noise (small_feature_change), the first wall of equals: from the
        # least change up, so that the pieces of the larger changes are never needed.
        best = next((t for t in sorted(trials, key=lambda t: t[:2]) if only_noise(t[3], feature, width)), None)
        if best is None:
            break
        lines = best[2]
    return lines


def _assemble(lines: list[_Line], scene: _Scene, raw: Polygon, orientation: float, feature: float,
              width: float, min_iou: float, direction: float) -> WallFit | None:
    """Corners, small features removed, checked against the raw ring -> the fit (None if it fails)."""
    if len(lines) < 3:
        return None
    lines = _remove_small_features(lines, scene, feature, width, raw)
    corners = _corners(lines, scene)
    poly = _polygon(corners)
    if not poly.is_valid or poly.area <= 0 or iou(poly, raw) < min_iou:
        return None
    walls = []
    for i, (start, owner) in enumerate(corners):
        end = corners[(i + 1) % len(corners)][0]
        if np.linalg.norm(end - start) <= 1e-9:
            continue
        line = lines[owner] if owner >= 0 else None
        walls.append(Wall(start, end, 0, 0.0, False) if line is None
                     else Wall(start, end, len(line.index), line.residual, line.snapped))
    if orientation < 0:  # the columns go round clockwise: reverse the ring
        walls = [Wall(w.end, w.start, w.points, w.residual, w.snapped) for w in walls[::-1]]
    return WallFit(tuple(walls), _wrap90(direction))


def fit_walls(
    points: np.ndarray,
    direction: float | None = None,
    noise: np.ndarray | None = None,
    config: WallConfig = WallConfig(),
) -> WallFit | None:
    """One clean room polygon of straight walls through a ring of boundary points (see the module).

    Args:
        points: (N, 2) boundary points (X, Z) going round the camera at the origin, in order (one per
            panorama column), N >= 8.
        direction: the room's wall direction (plan radians, modulo 90 deg), e.g. measured from the image
            (:attr:`gprcli.layout.manhattan.ManhattanFrame.plan_direction`); default: estimated from the walls
            (their length-weighted mean angle modulo 90 deg).
        noise: (N,) standard deviation of each point's position (camera heights); default 1% of the
            room's size for every point.
        config: the fit's settings.
    Returns:
        The walls, counter-clockwise, or None where no valid polygon close to the points comes out.
    Raises:
        GeometryError: fewer than 8 points, non-finite points or noise, or no enclosed area.

    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2 or len(points) < 8:
        raise GeometryError(f"a wall fit needs at least 8 points of (X, Z), got shape {points.shape}")
    raw = to_shapely(points)
    if raw.is_empty or raw.area <= 0:
        raise GeometryError("the boundary points enclose no area")
    size = math.sqrt(raw.area)
    noise = np.full(len(points), 0.01 * size) if noise is None else np.asarray(noise, dtype=np.float64)
    if noise.shape != (len(points),) or not (np.isfinite(noise).all() and (noise > 0).all()):
        raise GeometryError(f"noise must be {len(points)} positive values, got shape {noise.shape}")
    orientation = 1.0 if Polygon(points).exterior.is_ccw else -1.0
    penalty = 3.0 * math.log(len(points)) if config.penalty is None else config.penalty
    weights = 1.0 / noise**2
    allowance = np.maximum(2.0 * noise, config.tolerance * size)
    runs = [r for r in segment_ring(points, noise, penalty) if len(r) >= config.min_points]
    if len(runs) < 3:
        return None
    lines = _merge_collinear([_line(points, weights, r) for r in runs], points, weights, allowance)
    if direction is None:
        length = np.array([hi - lo for lo, hi in (line.extent(points) for line in lines)])
        angle = np.array([line.angle() for line in lines])
        direction = math.atan2((length * np.sin(4 * angle)).sum(), (length * np.cos(4 * angle)).sum()) / 4.0
    scene = _Scene(points, allowance, config.reach * size, penalty)
    for candidate in (_snap(lines, points, direction, allowance, config.snap_deg), lines):
        fit = _assemble(candidate, scene, raw, orientation, config.min_feature * size, config.min_width * size,
                        config.min_iou, direction)
        if fit is not None:
            return fit
    return None
