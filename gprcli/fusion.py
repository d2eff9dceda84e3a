"""Fusion: per-view layouts and their poses -> one floor plan in the first view's frame.

Each view's polygon is moved into view 0's frame and the union taken (:func:`clean_polygon`: its largest
part, no holes, slivers or spikes). Two views' wall polygons never agree exactly (the poses and the walls
carry errors), so their union has two nearly collinear edges along a wall and small jogs and notches
where the views' corners differ. When the views' polygons are walls, :func:`straighten_polygon` turns the
union back into one polygon of walls by the rules of the per-view wall fit (:mod:`gprcli.layout.walls`):

1. **Merging.** Neighbouring edges become one wall when they are nearly collinear: they go the same way,
   the line through both moves neither by more than ``tolerance`` of the room's size at its ends (the wall
   fit's merge rule), and the longer one's line passes that close to the shorter (two short edges at a
   corner are not a chamfer); the best fitting merge first.
2. **Small features.** Walls are removed, the least significant first, while removing one (or a run of up
   to three: a jog is a step and a short wall, a notch three sides) changes the polygon by less than a
   square of side ``min_feature`` of the room's size, or only by slivers narrower than ``min_width``
   (:func:`gprcli.layout.walls.small_feature_change`), and leaves it different from the union only by
   such squares and slivers (so that removals one after another do not eat a large part of it); the
   walls either side then meet at a corner.
3. **Corners.** Every corner is the intersection of its two walls, where that lies within ``reach`` of
   both walls' ends; otherwise the walls are joined by an edge between their ends.

The raw outline (``LayoutConfig(polygon="raw")``) is left as the union gives it.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from shapely.geometry import Polygon
from shapely.ops import unary_union

from gprcli.errors import GeometryError
from gprcli.geometry.polygon import from_shapely, iou, largest_polygon, to_shapely
from gprcli.geometry.pose import Pose
from gprcli.layout import Layout
from gprcli.layout.walls import WallConfig, difference_pieces, is_sliver, only_noise

log = logging.getLogger(__name__)

DEFAULT_CAMERA_HEIGHT_M = 1.6


@dataclass(frozen=True)
class FloorPlan:
    """A fused room, in the frame of the first view (view 0), camera-height units.

    Attributes:
        polygon: (K, 2) room outline as (X, Z), counter-clockwise, not closed.
        height: floor-to-ceiling height, camera heights.
        poses: ``view0_from_view_i`` for each view (the first is the identity).
        view_polygons: each view's own layout polygon moved into view 0's frame.
        names: a label per view (file names).
        camera_height_m: metres per camera height, used by the exports (1.6 m unless measured).
        camera_height_known: whether ``camera_height_m`` was given by the user or the data, rather than
            the default.
        view_edge_kinds: each view's edge kinds, aligned with ``view_polygons``
            (:attr:`gprcli.layout.view.Layout.edge_kinds`); empty: every edge a wall. The outline's own
            kinds follow from them (:func:`gprcli.export.room_json.plan_edge_kinds`).
    """

    polygon: np.ndarray
    height: float
    poses: list[Pose]
    view_polygons: list[np.ndarray]
    names: list[str]
    camera_height_m: float = DEFAULT_CAMERA_HEIGHT_M
    camera_height_known: bool = False
    extra: dict = field(default_factory=dict)
    view_edge_kinds: list[tuple[str, ...]] = field(default_factory=list)

    @property
    def camera_positions(self) -> np.ndarray:
        """(V, 2) camera centres (X, Z) in view 0's frame."""
        return np.array([p.translation for p in self.poses], dtype=np.float64).reshape(-1, 2)

    @property
    def height_m(self) -> float:
        return self.height * self.camera_height_m


def fuse(
    layouts: list[Layout],
    poses: list[Pose],
    names: list[str] | None = None,
    camera_height_m: float | None = None,
    straighten: bool | None = None,
    walls: WallConfig = WallConfig(),
) -> FloorPlan:
    """Fuse N >= 1 views: each view's polygon moved into view 0's frame, union, cleanup.

    Args:
        layouts: per-view layouts in their own frames.
        poses: ``view0_from_view_i`` for each view (poses[0] is normally the identity).
        names: labels per view; default "view 0", "view 1", ...
        camera_height_m: metres per camera height if known (else the 1.6 m default, flagged unknown).
        straighten: whether the union becomes one polygon of walls (:func:`straighten_polygon`); default:
            when there are several views and any view's polygon is a wall fit (``Layout.walls``, the
            "walls" layout), so that raw and Manhattan outlines fuse as they are and one view's walls stay
            as its fit left them.
        walls: the wall fit's settings, for ``straighten`` (the views' :attr:`LayoutConfig.walls`).
    Returns:
        The fused :class:`FloorPlan`: the largest connected part of the union, without holes, slivers
        or spikes, straightened into walls if asked; height = mean of the views' heights.
    Raises:
        GeometryError: no views, mismatched lengths, or the union is empty.
    """
    if not layouts or len(layouts) != len(poses):
        raise GeometryError(
            f"fusion needs one pose per layout, got {len(layouts)} layouts, {len(poses)} poses"
        )
    names = list(names) if names is not None else [f"view {i}" for i in range(len(layouts))]
    moved = [pose.apply(layout.polygon) for layout, pose in zip(layouts, poses, strict=True)]
    union = unary_union([to_shapely(p) for p in moved])
    polygon = clean_polygon(union)
    if straighten is None:
        straighten = len(layouts) > 1 and any(layout.walls is not None for layout in layouts)
    if straighten:
        polygon = straighten_polygon(polygon, walls)
    height = float(np.mean([layout.height for layout in layouts]))
    return FloorPlan(
        polygon=polygon,
        height=height,
        poses=list(poses),
        view_polygons=moved,
        names=names,
        camera_height_m=DEFAULT_CAMERA_HEIGHT_M if camera_height_m is None else float(camera_height_m),
        camera_height_known=camera_height_m is not None,
        view_edge_kinds=[layout.edge_kinds for layout in layouts],
    )


def clean_polygon(geometry, sliver: float = 0.02) -> np.ndarray:
    """A union -> one clean polygon (K, 2): largest part, no holes, slivers and spikes removed.

    ``sliver`` is in camera heights: an opening-and-closing by that distance removes thin slivers and
    spikes; collinear vertices are dropped.
    """
    poly = largest_polygon(geometry)
    if poly.is_empty:
        raise GeometryError("the fused layout is empty")
    poly = Polygon(poly.exterior)
    opened = poly.buffer(-sliver, join_style="mitre").buffer(sliver, join_style="mitre")
    opened = largest_polygon(opened)
    if not opened.is_empty and opened.area > 0.5 * poly.area:
        poly = Polygon(opened.exterior)
    poly = poly.simplify(1e-3, preserve_topology=True)
    return from_shapely(largest_polygon(poly))


def straighten_polygon(polygon: np.ndarray, config: WallConfig = WallConfig()) -> np.ndarray:
    """A union of wall polygons -> one polygon of walls: one edge per wall, corners where walls meet.

    Nearly collinear edges are merged and jogs, notches and slivers the size of noise removed, by the
    per-view wall fit's rules and settings (the module's steps; lengths as fractions of the room's size,
    the square root of its area). Genuine features stay: a reflex corner, a diagonal wall, an alcove
    bigger than a square of side ``config.min_feature``.

    Args:
        polygon: (K, 2) a simple polygon (X, Z), either orientation, not closed (camera-height units).
        config: the wall fit's settings (``tolerance``, ``reach``, ``min_feature``, ``min_width``,
            ``min_iou``).
    Returns:
        (K', 2) the walls' corners, counter-clockwise; ``polygon`` itself (counter-clockwise)
        where straightening would not give a simple polygon overlapping it by ``config.min_iou``.
    Raises:
        GeometryError: fewer than 3 vertices or no enclosed area.
    """
    original = to_shapely(polygon)
    if original.is_empty or original.area <= 0:
        raise GeometryError("the fused layout encloses no area")
    size = math.sqrt(original.area)
    vertices = from_shapely(original)
    allowance, reach = config.tolerance * size, config.reach * size
    nxt = np.roll(vertices, -1, axis=0)
    walls = [_piece(p, q) for p, q in zip(vertices, nxt, strict=True) if np.linalg.norm(q - p) > 1e-12]
    if len(walls) < 3:
        return vertices
    walls = _merge_collinear(walls, allowance, reach)
    while len(walls) > 3:
        removed = _remove_smallest(walls, original, allowance, reach, config.min_feature * size,
                                   config.min_width * size)
        if removed is None:
            break
        walls = _merge_collinear(removed, allowance, reach)
    result = _outline(walls, reach).simplify(0.0)  # an edge between two collinear walls' ends is theirs
    if not result.is_valid or result.area <= 0 or iou(result, original) < config.min_iou:
        log.debug("straightening the fused outline failed; the union is kept")
        return vertices
    return from_shapely(result)


@dataclass(frozen=True, eq=False)
class _Wall:
    """A wall while straightening: the total-least-squares line through pieces (edges) of the outline.

    ``moments`` are the pieces' length-weighted moments (length, x, z, xx, zz, xz), integrated along them;
    ``first`` and ``last`` the start of the first piece and the end of the last, going round the outline;
    ``heading`` the sum of the pieces' vectors (the way the outline goes along the wall). Walls are equal
    only to themselves (so that :func:`_junction` can keep its results by the walls it was given).
    """

    moments: np.ndarray  # (6,)
    first: np.ndarray  # (2,)
    last: np.ndarray  # (2,)
    ends: np.ndarray  # (M, 2) the pieces' ends
    heading: np.ndarray  # (2,)
    centre: np.ndarray  # (2,) on the line
    tangent: np.ndarray  # (2,) unit, along ``heading``
    residual: float  # RMS distance of the pieces to the line

    @property
    def normal(self) -> np.ndarray:
        return np.array([-self.tangent[1], self.tangent[0]])

    @property
    def length(self) -> float:
        """Total length of the pieces."""
        return float(self.moments[0])


def _wall(moments: np.ndarray, first: np.ndarray, last: np.ndarray, ends: np.ndarray, heading: np.ndarray) -> _Wall:
    length = moments[0]
    centre = moments[1:3] / length
    xx = moments[3] / length - centre[0] ** 2
    zz = moments[4] / length - centre[1] ** 2
    xz = moments[5] / length - centre[0] * centre[1]
    values, vectors = np.linalg.eigh(np.array([[xx, xz], [xz, zz]]))
    tangent = vectors[:, 1] if vectors[:, 1] @ heading >= 0 else -vectors[:, 1]
    return _Wall(moments, first, last, ends, heading, centre, tangent, float(np.sqrt(max(values[0], 0.0))))


def _piece(p: np.ndarray, q: np.ndarray) -> _Wall:
    """The wall of one edge p -> q."""
    length = float(np.linalg.norm(q - p))
    m, d = 0.5 * (p + q), q - p
    moments = length * np.array([1.0, m[0], m[1], m[0] ** 2 + d[0] ** 2 / 12, m[1] ** 2 + d[1] ** 2 / 12,
                                 m[0] * m[1] + d[0] * d[1] / 12])
    return _wall(moments, p, q, np.stack([p, q]), d)


def _merge(a: _Wall, b: _Wall) -> _Wall:
    """Wall ``a`` and the next wall ``b`` as one line."""
    return _wall(a.moments + b.moments, a.first, b.last, np.concatenate([a.ends, b.ends]), a.heading + b.heading)


def _moves_within(old: _Wall, centre: np.ndarray, normal: np.ndarray, allowance: float) -> bool:
    """Whether the line through ``centre`` with unit ``normal`` passes within ``allowance`` of ``old``'s
    line at both ends of ``old``'s pieces (the wall fit's merge rule)."""
    s = (old.ends - old.centre) @ old.tangent
    ends = old.centre + np.array([s.min(), s.max()])[:, None] * old.tangent
    return bool((np.abs((ends - centre) @ normal) <= allowance).all())


def _mergeable(a: _Wall, b: _Wall, allowance: float) -> _Wall | None:
    """``a`` and the next wall ``b`` as one wall, if they are nearly collinear: going the same way (not a
    spike's two sides), the line through both moving neither beyond ``allowance`` (the wall fit's rule),
    and the longer's own line passing within ``allowance`` of the shorter (so that two short walls at a
    corner do not become a chamfer)."""
    if a.heading @ b.heading <= 0:
        return None
    merged = _merge(a, b)
    longer, shorter = (a, b) if a.length >= b.length else (b, a)
    if (_moves_within(a, merged.centre, merged.normal, allowance)
            and _moves_within(b, merged.centre, merged.normal, allowance)
            and _moves_within(shorter, longer.centre, longer.normal, allowance)):
        return merged
    return None


@lru_cache(maxsize=1 << 14)
def _junction(a: _Wall, b: _Wall, reach: float) -> tuple[np.ndarray, ...]:
    """Where wall ``a`` hands over to the next wall ``b``: (their intersection) where that lies within
    ``reach`` of the end of the one and the start of the other, else (end of a, start of b) (an edge
    between them). Kept for the walls met lately: trying each removal asks for the same junctions again
    and again (the 17 fused plans of ``gpr eval --zind ../shared/zind_sample``, of 11 to 28 vertices,
    asked 102,768 times; their straightening took 3.0 s, and takes 1.9 s with the junctions kept)."""
    det = a.tangent[0] * b.tangent[1] - a.tangent[1] * b.tangent[0]
    if abs(det) > 1e-9:
        rel = b.centre - a.centre
        corner = a.centre + (rel[0] * b.tangent[1] - rel[1] * b.tangent[0]) / det * a.tangent
        if max(np.linalg.norm(corner - a.last), np.linalg.norm(corner - b.first)) <= reach:
            return (corner,)
    return (a.centre + ((a.last - a.centre) @ a.tangent) * a.tangent,
            b.centre + ((b.first - b.centre) @ b.tangent) * b.tangent)


def _outline(walls: list[_Wall], reach: float) -> Polygon:
    """The polygon of walls in order, corners at their junctions (:func:`_junction`)."""
    vertices = np.array([v for k in range(len(walls)) for v in _junction(walls[k - 1], walls[k], reach)])
    keep = np.linalg.norm(vertices - np.roll(vertices, 1, axis=0), axis=1) > 1e-9
    return Polygon(vertices[keep]) if keep.sum() >= 3 else Polygon()


def _prune(walls: list[_Wall], reach: float) -> list[_Wall]:
    """The walls less those left without an edge (their neighbours meet where they would)."""
    while len(walls) > 3:
        junctions = [_junction(walls[k - 1], walls[k], reach) for k in range(len(walls))]
        ends = np.array([j[-1] for j in junctions])  # wall k's edge runs from its start's last vertex
        starts = np.array([j[0] for j in junctions])  # to the first vertex of the next wall's start
        lengths = np.hypot(*(np.roll(starts, -1, axis=0) - ends).T)
        k = int(np.argmin(lengths))
        if lengths[k] > 1e-9:
            break
        walls = walls[:k] + walls[k + 1 :]
    return walls


def _simple(poly: Polygon) -> bool:
    return not poly.is_empty and poly.is_valid and poly.area > 0


def _merge_collinear(walls: list[_Wall], allowance: float, reach: float) -> list[_Wall]:
    """Merge neighbouring walls while they are nearly collinear (:func:`_mergeable`), the merge whose line
    fits best first, as long as the outline stays simple."""
    while len(walls) > 3:
        candidates = []
        for k in range(len(walls)):
            merged = _mergeable(walls[k], walls[(k + 1) % len(walls)], allowance)
            if merged is not None:
                candidates.append((merged.residual, k, merged))
        for _, k, merged in sorted(candidates, key=lambda c: c[:2]):
            trial = _replace_pair(walls, k, merged)
            if _simple(_outline(trial, reach)):
                walls = trial
                break
        else:
            return walls
    return walls


def _replace_pair(walls: list[_Wall], k: int, merged: _Wall) -> list[_Wall]:
    """Walls k and k + 1 (cyclically) replaced by ``merged``."""
    if k + 1 < len(walls):
        return walls[:k] + [merged] + walls[k + 2 :]
    return [merged] + walls[1:-1]


def _remove_smallest(walls: list[_Wall], original: Polygon, allowance: float, reach: float, feature: float,
                     width: float) -> list[_Wall] | None:
    """The walls less the run of one to three walls whose removal takes corners off the outline and
    changes it least, by less than a ``feature`` square or only by slivers narrower than ``width``
    (:func:`~gprcli.layout.walls.small_feature_change`), with every piece by which the result differs
    from the ``original`` outline such a square or sliver too; the walls either side then meet (one wall
    if they are collinear within ``allowance``). None if no run qualifies."""
    poly = _outline(walls, reach)
    count = len(poly.exterior.coords) - 1
    candidates = []
    n = len(walls)
    for k in range(n):
        ring = walls[k:] + walls[:k]  # ring[0] is the wall before the run
        for run in range(1, min(3, n - 3) + 1):
            before, after = ring[0], ring[run + 1]
            merged = _mergeable(before, after, allowance)
            trial = [before] + ring[run + 1 :] if merged is None else [merged] + ring[run + 2 :]
            if len(trial) < 3:
                continue
            trial = _prune(trial, reach)
            trial_poly = _outline(trial, reach)
            if not _simple(trial_poly) or len(trial_poly.exterior.coords) - 1 >= count:
                continue
            difference = poly.symmetric_difference(trial_poly)
            candidates.append((float(difference.area), trial, trial_poly, difference))
    # The least change that is only noise (small_feature_change) and whose outline is also within a
    # feature of the union (so that removals one after another do not eat a large part), the first of
    # equals: measured from the least change up, so that the pieces of the larger changes are never
    # needed (the same choice as testing every candidate first).
    for _, trial, trial_poly, difference in sorted(candidates, key=lambda c: c[0]):
        if not only_noise(difference, feature, width):
            continue
        drift = difference_pieces(original.symmetric_difference(trial_poly), width)
        if all(g.area < feature**2 or is_sliver(g, width) for g in drift):
            return trial
    return None
