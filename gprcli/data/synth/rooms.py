"""Random room geometry for the synthetic data set, and its ZInD-format annotation.

A :class:`Room` lives in ZInD *floor* coordinates (x, y) of its tour, in **camera-height units** (so the
tour's ``floor_plan_transformation.scale`` is 1 and ``scale_meters_per_coordinate`` is the camera height in
metres). Heights (ceiling, door tops, box tops) are measured from the floor, also in camera heights.
A camera ``i`` at floor position ``t_i`` with yaw ``r_i`` (degrees) sees a floor point g at ZInD-local
p = Rot(-r_i)(g - t_i) (``shared/DESIGN.md`` section 2); in our camera frame that is (X, Z) = (-p_x, p_y).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon
from shapely.geometry import box as shapely_box

from gprcli.geometry.polygon import from_shapely, polygon_edges, raycast, segments_blocked

ROOM_LABELS = (
    "living room",
    "bedroom",
    "kitchen",
    "dining room",
    "office",
    "bonus room",
    "hallway",
    "family room",
    "den",
    "bathroom",
    "laundry",
    "closet",
)


@dataclass(frozen=True)
class WallFeature:
    """A door, window, opening or picture on edge ``edge`` of the complete room polygon.

    ``w0 < w1`` are distances from the edge's start vertex along it, ``z0 < z1`` heights above the floor,
    all in camera heights.
    """

    kind: str
    edge: int
    w0: float
    w1: float
    z0: float
    z1: float


@dataclass(frozen=True)
class Box:
    """A furniture box: footprint centre (2,), unit axis (2,) along its length, half sizes along that axis
    and across it, and its top's height above the floor (camera heights). It stands on the floor, or, with
    ``bottom`` above 0, hangs from the ceiling down to that height (a beam, a soffit)."""

    centre: np.ndarray
    axis: np.ndarray
    half_length: float
    half_depth: float
    height: float
    kind: str = "furniture"  # or "leaf": an open door's leaf; "beam": hanging from the ceiling
    bottom: float = 0.0

    def footprint(self) -> np.ndarray:
        """(4, 2) footprint corners, counter-clockwise."""
        a = self.axis * self.half_length
        n = np.array([-self.axis[1], self.axis[0]]) * self.half_depth
        return self.centre + np.array([-a - n, a - n, a + n, -a + n])


@dataclass
class Room:
    """One complete room with its partial rooms, cameras, wall features and furniture (floor frame)."""

    complete: np.ndarray  # (K, 2) counter-clockwise
    partials: list[np.ndarray]  # one or two (K_i, 2) polygons whose union is ``complete``
    cut: np.ndarray | None  # (2, 2) segment joining two partial rooms (an opening), or None
    ceiling: float  # floor-to-ceiling height
    camera_m: float  # camera height in metres (the unit)
    cameras: np.ndarray  # (N, 2) positions
    yaws_deg: np.ndarray  # (N,) floor_plan_transformation.rotation
    camera_partial: np.ndarray  # (N,) index into ``partials``
    features: list[WallFeature] = field(default_factory=list)
    boxes: list[Box] = field(default_factory=list)
    lamps: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    vents: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    axis_deg: float = 0.0  # orientation of the room's walls (floor texture runs along it)
    label: str = "room"


# --------------------------------------------------------------------------------------------------
# Footprints
# --------------------------------------------------------------------------------------------------
def _vertices(poly: Polygon) -> np.ndarray:
    return from_shapely(poly.simplify(1e-6, preserve_topology=True))


def _min_edge(poly: Polygon) -> float:
    _, vec = polygon_edges(_vertices(poly))
    return float(np.linalg.norm(vec, axis=1).min())


def _corner_cut(rng: np.random.Generator, w: float, d: float) -> Polygon:
    cw, cd = rng.uniform(0.25, 0.55) * w, rng.uniform(0.25, 0.55) * d
    x0 = 0.0 if rng.random() < 0.5 else w - cw
    y0 = 0.0 if rng.random() < 0.5 else d - cd
    return _clip_corner(x0, y0, cw, cd, w, d)


def _clip_corner(x0: float, y0: float, cw: float, cd: float, w: float, d: float) -> Polygon:
    # Extend the cut beyond the outer sides so that no sliver remains.
    xa, xb = (x0 - 1, x0 + cw) if x0 == 0.0 else (x0, w + 1)
    ya, yb = (y0 - 1, y0 + cd) if y0 == 0.0 else (y0, d + 1)
    return shapely_box(xa, ya, xb, yb)


def _notch(rng: np.random.Generator, w: float, d: float) -> Polygon:
    horizontal = rng.random() < 0.5
    length, other = (w, d) if horizontal else (d, w)
    nw, nd = rng.uniform(0.25, 0.5) * length, rng.uniform(0.2, 0.45) * other
    a = rng.uniform(0.15 * length, 0.85 * length - nw)
    low = rng.random() < 0.5
    b0, b1 = (-1.0, nd) if low else (other - nd, other + 1.0)
    return shapely_box(a, b0, a + nw, b1) if horizontal else shapely_box(b0, a, b1, a + nw)


def _protrusion(rng: np.random.Generator, w: float, d: float) -> Polygon:
    horizontal = rng.random() < 0.5
    length = w if horizontal else d
    pw, pd = rng.uniform(0.3, 0.7) * length, rng.uniform(0.8, 2.2)
    a = rng.uniform(0.0, length - pw)
    low = rng.random() < 0.5
    other = d if horizontal else w
    b0, b1 = (-pd, 0.01) if low else (other - 0.01, other + pd)
    return shapely_box(a, b0, a + pw, b1) if horizontal else shapely_box(b0, a, b1, a + pw)


def footprint_shape(rng: np.random.Generator, kind: str, w: float, d: float, irregular_ops: int = 5) -> Polygon:
    """A w x d rectangle at the origin cut into ``kind``: rect, L, T, U, Z, or irregular (2 to
    ``irregular_ops - 1`` random corner cuts, notches and protrusions). May be invalid or not simple: the
    callers check."""
    poly: Polygon = shapely_box(0.0, 0.0, w, d)
    if kind == "L":
        poly = poly.difference(_corner_cut(rng, w, d))
    elif kind == "T":
        cw, cd = rng.uniform(0.2, 0.4) * w, rng.uniform(0.3, 0.6) * d
        poly = poly.difference(shapely_box(-1, -1, cw, cd)).difference(
            shapely_box(w - cw * rng.uniform(0.7, 1.3), -1, w + 1, cd)
        )
    elif kind == "U":
        poly = poly.difference(_notch(rng, w, d))
    elif kind == "Z":
        cw, cd = rng.uniform(0.25, 0.5) * w, rng.uniform(0.25, 0.5) * d
        poly = poly.difference(shapely_box(-1, -1, cw, cd)).difference(
            shapely_box(w - cw, d - cd, w + 1, d + 1)
        )
    elif kind == "irregular":
        for _op in range(int(rng.integers(2, irregular_ops))):
            op = rng.choice(["corner", "notch", "protrusion"])
            if op == "corner":
                poly = poly.difference(_corner_cut(rng, w, d))
            elif op == "notch":
                poly = poly.difference(_notch(rng, w, d))
            else:
                poly = poly.union(_protrusion(rng, w, d))
    return poly


def random_footprint(rng: np.random.Generator) -> tuple[Polygon, str]:
    """A random room footprint in metres (rectangle, L, T, U, Z or irregular), axis-aligned at the origin.

    The result is a simple polygon without holes, 2 to 9 m across, every edge at least 0.3 m long and
    every part at least 1 m wide.
    """
    for _ in range(100):
        kind = str(rng.choice(["rect", "L", "T", "U", "Z", "irregular"], p=[0.3, 0.2, 0.1, 0.1, 0.1, 0.2]))
        w, d = rng.uniform(2.0, 8.0), rng.uniform(2.0, 7.0)
        poly = footprint_shape(rng, kind, w, d)
        if rng.random() < 0.12:  # one 45-degree chamfered corner
            verts = _vertices(poly) if isinstance(poly, Polygon) else None
            if verts is not None:
                k = int(rng.integers(len(verts)))
                leg = rng.uniform(0.4, 1.0)
                poly = _chamfer(poly, verts[k], leg)
        if not isinstance(poly, Polygon) or poly.is_empty or not poly.is_valid or len(poly.interiors):
            continue
        minx, miny, maxx, maxy = poly.bounds
        if max(maxx - minx, maxy - miny) > 9.0 or min(maxx - minx, maxy - miny) < 2.0:
            continue
        core = poly.buffer(-0.5)
        if not isinstance(core, Polygon) or core.is_empty:
            continue
        n = len(_vertices(poly))
        if n < 4 or n > 16 or _min_edge(poly) < 0.3:
            continue
        return shapely.geometry.polygon.orient(poly.simplify(1e-6), 1.0), kind
    return shapely_box(0.0, 0.0, 4.0, 3.0), "rect"


def _chamfer(poly: Polygon, vertex: np.ndarray, leg: float) -> Polygon:
    """Cut a triangle of legs ``leg`` off a convex axis-aligned corner (unchanged elsewhere)."""
    eps = 0.05
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            quads = {
                (qx, qy): shapely_box(
                    *sorted((vertex[0], vertex[0] + qx * eps)), *sorted((vertex[1], vertex[1] + qy * eps))
                ).centroid
                for qx in (-1.0, 1.0)
                for qy in (-1.0, 1.0)
            }
            inside = {q: poly.contains(pt) for q, pt in quads.items()}
            if inside[(sx, sy)] and sum(inside.values()) == 1:
                tri = Polygon(vertex + np.array([[0.0, 0.0], [sx * leg, 0.0], [0.0, sy * leg]]))
                cut = poly.difference(tri)
                if isinstance(cut, Polygon):
                    return cut
    return poly


def _split(rng: np.random.Generator, poly: Polygon, chance: float = 0.35) -> tuple[list[Polygon], LineString | None]:
    """Cut a footprint into two partial rooms along an axis-aligned line, with probability ``chance`` where
    it is large enough (or keep it whole)."""
    if poly.area < 10.0 or rng.random() > chance:
        return [poly], None
    minx, miny, maxx, maxy = poly.bounds
    for _ in range(10):
        vertical = rng.random() < 0.5
        if vertical:
            c = rng.uniform(minx + 0.35 * (maxx - minx), minx + 0.65 * (maxx - minx))
            half = shapely_box(minx - 1, miny - 1, c, maxy + 1)
            line = LineString([(c, miny - 1), (c, maxy + 1)])
        else:
            c = rng.uniform(miny + 0.35 * (maxy - miny), miny + 0.65 * (maxy - miny))
            half = shapely_box(minx - 1, miny - 1, maxx + 1, c)
            line = LineString([(minx - 1, c), (maxx + 1, c)])
        a, b = poly.intersection(half), poly.difference(half)
        cut = poly.intersection(line)
        if (
            isinstance(a, Polygon)
            and isinstance(b, Polygon)
            and isinstance(cut, LineString)
            and min(a.area, b.area) > 3.0
            and cut.length > 0.8
            and isinstance(a.buffer(-0.45), Polygon)
            and isinstance(b.buffer(-0.45), Polygon)
            and not a.buffer(-0.45).is_empty
            and not b.buffer(-0.45).is_empty
        ):
            return [shapely.geometry.polygon.orient(a, 1.0), shapely.geometry.polygon.orient(b, 1.0)], cut
    return [poly], None


# --------------------------------------------------------------------------------------------------
# Placement
# --------------------------------------------------------------------------------------------------
def _sample_in(rng: np.random.Generator, region: Polygon, n: int = 256) -> np.ndarray:
    minx, miny, maxx, maxy = region.bounds
    pts = np.stack([rng.uniform(minx, maxx, n), rng.uniform(miny, maxy, n)], -1)
    return pts[shapely.contains_xy(region, pts[:, 0], pts[:, 1])]


def _place_cameras(
    rng: np.random.Generator, parts: list[Polygon], complete: Polygon, n: int, margin: float
) -> np.ndarray:
    """n camera positions at least ``margin`` inside the walls, pairwise at least 0.5 m apart."""
    chosen: list[np.ndarray] = []
    regions = [p.buffer(-margin) for p in parts] + [complete.buffer(-margin)] * max(0, n - len(parts))
    for region in regions[: max(n, len(parts))]:
        for p in _sample_in(rng, region):
            if all(np.linalg.norm(p - q) >= 0.5 for q in chosen):
                chosen.append(p)
                break
    return np.array(chosen)


def _free(intervals: list[tuple[float, float]], a: float, b: float, gap: float) -> bool:
    return all(b + gap <= lo or a - gap >= hi for lo, hi in intervals)


@dataclass(frozen=True)
class FeatureSizes:
    """Sizes (metres) of the features :func:`place_on_walls` draws: the width range of each kind (every
    kind listed draws its width at every placement, in this order, so the random stream depends on the
    kinds), a window's sill height and height ranges and its least distance below the ceiling, and the
    least gap between two features on one wall."""

    widths: tuple[tuple[str, float, float], ...] = (
        ("door", 0.7, 0.95), ("window", 0.6, 2.2), ("opening", 0.9, 2.0), ("picture", 0.3, 1.1),
    )
    window_sill: tuple[float, float] = (0.4, 1.1)
    window_height: tuple[float, float] = (0.8, 1.6)
    window_head: float = 0.15
    gap: float = 0.1


def place_on_walls(
    rng: np.random.Generator,
    plan: list[str],
    lengths: np.ndarray,
    ceiling_m: float,
    taken: list[list[tuple[float, float]]],
    sizes: FeatureSizes = FeatureSizes(),
) -> list[WallFeature]:
    """Features of the kinds in ``plan``, each on a random wall (of ``lengths``) where it fits clear of the
    intervals ``taken`` on that wall (which it extends, in place); up to 10 tries each, then skipped."""
    out: list[WallFeature] = []
    for kind in plan:
        width = {name: rng.uniform(lo, hi) for name, lo, hi in sizes.widths}[kind]
        for _ in range(10):
            k = int(rng.integers(len(lengths)))
            if lengths[k] < width + 0.25:
                continue
            a = rng.uniform(0.1, lengths[k] - width - 0.1)
            if not _free(taken[k], a, a + width, sizes.gap):
                continue
            if kind == "door":
                z0, z1 = 0.0, min(rng.uniform(1.95, 2.15), ceiling_m - 0.1)
            elif kind == "window":
                z0 = rng.uniform(*sizes.window_sill)
                z1 = min(ceiling_m - sizes.window_head, z0 + rng.uniform(*sizes.window_height))
            elif kind == "opening":
                z0, z1 = 0.0, min(rng.uniform(2.0, ceiling_m + 0.3), ceiling_m)
            else:
                z0 = rng.uniform(1.1, 1.5)
                z1 = min(ceiling_m - 0.2, z0 + rng.uniform(0.3, 0.9))
            taken[k].append((a, a + width))
            out.append(WallFeature(kind, k, float(a), float(a + width), float(z0), float(z1)))
            break
    return out


def _place_features(rng: np.random.Generator, verts: np.ndarray, ceiling_m: float) -> list[WallFeature]:
    """Doors, windows, openings and pictures on the complete polygon's edges (metres)."""
    _, vec = polygon_edges(verts)
    lengths = np.linalg.norm(vec, axis=1)
    plan = (
        ["door"] * int(rng.integers(0, 4))
        + ["window"] * int(rng.integers(0, 4))
        + ["opening"] * int(rng.random() < 0.25)
        + ["picture"] * int(rng.integers(0, 4))
    )
    return place_on_walls(rng, plan, lengths, ceiling_m, [[] for _ in lengths])


def _place_boxes(
    rng: np.random.Generator,
    verts: np.ndarray,
    complete: Polygon,
    cameras: np.ndarray,
    features: list[WallFeature],
    ceiling_m: float,
) -> list[Box]:
    """0 to 3 furniture boxes against walls, clear of doors, openings and the cameras (metres)."""
    starts, vec = polygon_edges(verts)
    lengths = np.linalg.norm(vec, axis=1)
    boxes: list[Box] = []
    taken = [
        [(f.w0, f.w1) for f in features if f.edge == k and f.kind in ("door", "opening")]
        for k in range(len(verts))
    ]
    for _ in range(int(rng.choice([0, 1, 2, 3], p=[0.25, 0.35, 0.25, 0.15]))):
        for _try in range(10):
            k = int(rng.integers(len(lengths)))
            if lengths[k] < 0.8:
                continue
            width = rng.uniform(0.5, min(2.2, lengths[k] - 0.1))
            a = rng.uniform(0.05, lengths[k] - width - 0.05)
            if not _free(taken[k], a, a + width, 0.05):
                continue
            depth = rng.uniform(0.35, 0.8)
            height = min(rng.uniform(0.4, 2.1), ceiling_m - 0.15)
            e = vec[k] / lengths[k]
            inward = np.array([-e[1], e[0]])
            centre = starts[k] + e * (a + width / 2) + inward * (depth / 2 + 0.01)
            bx = Box(centre, e, width / 2, depth / 2, height)
            fp = Polygon(bx.footprint())
            if not complete.contains(fp):
                continue
            if any(fp.distance(shapely.geometry.Point(c)) < 0.35 for c in cameras):
                continue
            if any(fp.intersects(Polygon(o.footprint())) for o in boxes):
                continue
            taken[k].append((a, a + width))
            boxes.append(bx)
            break
    return boxes


def random_room(rng: np.random.Generator) -> Room:
    """A random complete room with 2 to 5 cameras, in the tour's floor frame, camera-height units."""
    camera_m = float(rng.uniform(1.2, 1.7))
    ceiling_m = float(rng.uniform(2.3, 3.2))
    footprint, _kind = random_footprint(rng)
    parts, cut = _split(rng, footprint)
    n_cams = int(rng.integers(2, 6))
    cams = _place_cameras(rng, parts, footprint, n_cams, margin=0.4)
    if len(cams) < 2:  # a narrow room: fall back to one rectangle
        footprint = shapely_box(0.0, 0.0, 4.0, 3.0)
        parts, cut = [footprint], None
        cams = _place_cameras(rng, parts, footprint, n_cams, margin=0.4)
    verts = _vertices(footprint)
    features = _place_features(rng, verts, ceiling_m)
    boxes = _place_boxes(rng, verts, footprint, cams, features, ceiling_m)
    lamp_region = footprint.buffer(-0.6)
    lamps = _sample_in(rng, lamp_region if not lamp_region.is_empty else footprint)[: int(rng.integers(1, 4))]
    if len(lamps) == 0:
        lamps = np.array([[footprint.centroid.x, footprint.centroid.y]])
    vents = _sample_in(rng, footprint.buffer(-0.3))[: int(rng.integers(0, 3))]

    # Place in the tour's floor frame: a share of rooms turned to any angle, then scale to camera heights.
    angle = float(rng.uniform(0.0, 360.0)) if rng.random() < 0.35 else float(rng.choice([0.0, 90.0]))
    shift = rng.uniform(-3.0, 3.0, 2)
    c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))
    rot = np.array([[c, -s], [s, c]])

    def place(p: np.ndarray) -> np.ndarray:
        return (np.asarray(p, dtype=np.float64).reshape(-1, 2) @ rot.T + shift) / camera_m

    part_idx = np.array(
        [int(np.argmax([p.buffer(1e-6).contains(shapely.geometry.Point(q)) for p in parts])) for q in cams]
    )
    unit = 1.0 / camera_m
    return Room(
        complete=place(verts),
        partials=[place(_vertices(p)) for p in parts],
        cut=None if cut is None else place(np.asarray(cut.coords)),
        ceiling=ceiling_m * unit,
        camera_m=camera_m,
        cameras=place(cams),
        yaws_deg=rng.uniform(0.0, 360.0, len(cams)),
        camera_partial=part_idx,
        features=[
            WallFeature(f.kind, f.edge, f.w0 * unit, f.w1 * unit, f.z0 * unit, f.z1 * unit) for f in features
        ],
        boxes=[
            Box(place(b.centre)[0], rot @ b.axis, b.half_length * unit, b.half_depth * unit, b.height * unit)
            for b in boxes
        ],
        lamps=place(lamps),
        vents=place(vents) if len(vents) else np.zeros((0, 2)),
        axis_deg=angle,
        label=str(rng.choice(ROOM_LABELS)),
    )


# --------------------------------------------------------------------------------------------------
# Visibility and the ZInD annotation
# --------------------------------------------------------------------------------------------------
def visibility_polygon(polygon: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Exact visibility polygon of a point inside a simple polygon (same frame and units), (M, 2).

    Rays are cast at every vertex's angle and just beside it; the hits, ordered by angle, are the
    vertices of the region seen from ``origin`` (collinear points removed).
    """
    polygon = np.asarray(polygon, dtype=np.float64)
    origin = np.asarray(origin, dtype=np.float64)
    rel = polygon - origin
    base = np.arctan2(rel[:, 1], rel[:, 0])
    angles = np.unique(np.concatenate([base - 1e-7, base, base + 1e-7]) % (2 * math.pi))
    dirs = np.stack([np.cos(angles), np.sin(angles)], -1)
    starts, vectors = polygon_edges(polygon)
    dist = raycast(origin, dirs, starts, vectors)
    ok = np.isfinite(dist)
    pts = origin + dirs[ok] * dist[ok, None]
    poly = Polygon(pts).simplify(1e-9, preserve_topology=False)
    if not isinstance(poly, Polygon) or poly.is_empty:
        return polygon.copy()
    return from_shapely(poly)


def feature_segments(room: Room) -> list[tuple[WallFeature, np.ndarray]]:
    """Each door/window/opening with its (2, 2) end points in the floor frame (pictures excluded)."""
    starts, vec = polygon_edges(room.complete)
    out = []
    for f in room.features:
        if f.kind == "picture":
            continue
        e = vec[f.edge] / np.linalg.norm(vec[f.edge])
        out.append((f, np.stack([starts[f.edge] + e * f.w0, starts[f.edge] + e * f.w1])))
    return out


def _to_local(points: np.ndarray, t: np.ndarray, yaw_deg: float) -> np.ndarray:
    """Floor frame -> ZInD pano-local (x, y): p = Rot(-r)(g - t) (scale 1)."""
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    rot_inv = np.array([[c, s], [-s, c]])
    return (np.asarray(points, dtype=np.float64).reshape(-1, 2) - t) @ rot_inv.T


def _triples(items: list[tuple[WallFeature, np.ndarray]], t: np.ndarray, yaw: float) -> list[list[float]]:
    """ZInD's flat list: per element two end points then [bottom z, top z] relative to the camera."""
    out: list[list[float]] = []
    for f, seg in items:
        local = _to_local(seg, t, yaw)
        out += [local[0].tolist(), local[1].tolist(), [f.z0 - 1.0, f.z1 - 1.0]]
    return out


def _on_boundary(poly: np.ndarray, seg: np.ndarray) -> bool:
    return bool(Polygon(poly).exterior.distance(LineString(seg)) < 1e-6)


def pano_annotations(
    room: Room,
    image_paths: list[str],
    complete_id: int = 1,
    first_partial: int = 1,
    first_pano: int = 1,
    items: list[tuple[WallFeature, np.ndarray]] | None = None,
    internal: list[tuple[WallFeature, np.ndarray]] | None = None,
    ceilings: list[float] | None = None,
    labels: list[str] | None = None,
) -> dict:
    """The ZInD ``merger`` subtree for this room: {complete_room_01: {partial_room_XX: {pano_N: ...}}}.

    Args:
        room: the room (floor frame, camera heights).
        image_paths: per camera, its ``panos/...jpg`` path relative to the tour folder.
        complete_id, first_partial, first_pano: the numbers of this complete room, of its first partial
            room and of its first pano (ZInD numbers them across the whole tour).
        items: the doors, windows and openings on the complete room's outline with their end points
            (default :func:`feature_segments`).
        internal: openings between its partial rooms, inside the complete room: on the partial rooms'
            own layouts (``layout_raw``), on no other (default: the room's ``cut``, if any).
        ceilings, labels: per camera, its partial room's height and label (default the room's).
    """
    items = feature_segments(room) if items is None else items
    if internal is None:
        cut_feature = WallFeature("opening", -1, 0.0, 0.0, 0.0, room.ceiling)
        internal = [] if room.cut is None else [(cut_feature, room.cut)]
    complete_items = items
    partial_rooms: dict[str, dict] = {}
    for i, (t, yaw) in enumerate(zip(room.cameras, room.yaws_deg, strict=True)):
        k = int(room.camera_partial[i])
        part = room.partials[k]
        raw_items = [(f, s) for f, s in items + internal if _on_boundary(part, s)]
        raw_openings = _triples([(f, s) for f, s in raw_items if f.kind == "opening"], t, yaw)
        vis = visibility_polygon(room.complete, t)
        mids = np.array([s.mean(axis=0) for _, s in items]).reshape(-1, 2)
        blocked = segments_blocked(t, mids, [room.complete]) if len(items) else np.zeros(0, bool)
        vis_items = [it for it, b in zip(items, blocked, strict=True) if not b]

        def layout(poly: np.ndarray, its: list, openings: list | None = None, t=t, yaw=yaw) -> dict:
            return {
                "vertices": _to_local(poly, t, yaw).tolist(),
                "doors": _triples([(f, s) for f, s in its if f.kind == "door"], t, yaw),
                "windows": _triples([(f, s) for f, s in its if f.kind == "window"], t, yaw),
                "openings": openings
                if openings is not None
                else _triples([(f, s) for f, s in its if f.kind == "opening"], t, yaw),
            }

        complete = layout(room.complete, complete_items)
        complete["internal"] = []
        pano = {
            "layout_raw": layout(part, raw_items, raw_openings),
            "is_inside": True,
            "floor_plan_transformation": {
                "translation": [float(t[0]), float(t[1])],
                "rotation": float(yaw),
                "scale": 1.0,
            },
            "is_primary": not any(int(room.camera_partial[j]) == k for j in range(i)),
            "is_ceiling_flat": True,
            "label": room.label if labels is None else labels[i],
            "camera_height": 1.0,
            "ceiling_height": float(room.ceiling if ceilings is None else ceilings[i]),
            "floor_number": 1,
            "image_path": image_paths[i],
            "layout_complete": complete,
            "layout_visible": layout(vis, vis_items),
        }
        partial = f"partial_room_{k + first_partial:02d}"
        partial_rooms.setdefault(partial, {})[f"pano_{i + first_pano}"] = pano
    return {f"complete_room_{complete_id:02d}": partial_rooms}
