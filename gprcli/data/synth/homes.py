"""Multi-room synthetic homes (``gpr synth --world homes``): rooms joined by see-through doors and openings.

A :class:`Home` is a main room (a living room, open-plan space, garage, bedroom, kitchen, bathroom or a
hallway of I/L/T/U shape, up to about 10 m across) with adjoining spaces attached outside its walls
behind its doors and openings: closets (reach-in and walk-in), hallways (along the wall or running away
from it), and other rooms. Walls between two spaces have a thickness (8 to 16 cm), so rooms never
touch, as in ZInD. Every space is a :class:`~gprcli.data.synth.rooms.Room` in the tour's floor frame, in
camera-height units; spaces with cameras become complete rooms of the tour, the others are only seen
through doorways. Each doorway is a :class:`Link`: the door or opening on each face of the wall.
A closet with cameras has two where they fit (one view makes no training pair); in a reach-in closet
they stand in its wide doorway, as ZInD's photographers do, so half of each view looks out into the room
beyond while the annotation closes a few centimetres from the camera.

A large living room, kitchen or garage is often two partial rooms of one complete room, as ZInD's open
plans are: the annotation runs on across the line between them, which half of the time a header (a dropped
beam) frames like a doorway, and across which the flooring often changes (``SECOND_FLOOR_CHANCE`` in
:mod:`gprcli.data.synth`).

The renderer follows a link (:class:`gprcli.data.synth.render.Portal`); the annotation of a room is its
own polygon, closed across the doorway, with the door/opening on it, exactly as ZInD annotates.
Furniture (boxes: random ones, and sofas, beds, cabinets, shelves and kitchen counters against the walls)
occludes the walls in the images but, as in ZInD, is no part of any annotation; so do beams and soffits
hanging from the ceiling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.geometry import box as shapely_box

from gprcli.data.synth.rooms import (
    Box,
    FeatureSizes,
    Room,
    WallFeature,
    _free,
    _place_boxes,
    _place_cameras,
    _sample_in,
    _split,
    _vertices,
    footprint_shape,
    place_on_walls,
)
from gprcli.geometry.polygon import polygon_edges

MAX_EXTENT_M = 10.5  # the largest room side (metres)

# Main room kinds: (probability, labels, width range, depth range, shapes and their probabilities).
MAIN_KINDS: dict[str, tuple[float, tuple[str, ...], tuple[float, float], tuple[float, float], dict]] = {
    "living": (
        0.24,
        ("living room", "family room", "dining room", "great room"),
        (4.5, 10.0),
        (3.8, 8.0),
        {"rect": 0.25, "L": 0.3, "T": 0.15, "U": 0.1, "irregular": 0.2},
    ),
    "bedroom": (
        0.2,
        ("bedroom", "primary bedroom"),
        (2.8, 5.2),
        (2.8, 4.6),
        {"rect": 0.6, "L": 0.3, "irregular": 0.1},
    ),
    "kitchen": (0.12, ("kitchen",), (2.5, 6.0), (2.5, 5.0), {"rect": 0.5, "L": 0.4, "U": 0.1}),
    "hallway": (0.16, ("hallway", "entry", "foyer"), (0, 0), (0, 0), {}),
    "garage": (0.08, ("garage",), (5.5, 10.0), (5.5, 9.0), {"rect": 0.8, "L": 0.2}),
    "bathroom": (0.1, ("bathroom", "primary bathroom"), (1.6, 3.4), (1.8, 3.6), {"rect": 0.7, "L": 0.3}),
    "other": (
        0.1,
        ("office", "den", "laundry", "bonus room"),
        (2.2, 4.6),
        (2.2, 4.2),
        {"rect": 0.7, "L": 0.3},
    ),
}


@dataclass(frozen=True)
class Link:
    """One doorway: feature ``feature_a`` of room ``a`` and ``feature_b`` of room ``b`` are the two faces
    of the same door or opening, ``thickness`` (camera heights) apart."""

    a: int
    feature_a: int
    b: int
    feature_b: int
    thickness: float


@dataclass
class Home:
    """A main room (``rooms[0]``) and the spaces behind its doorways, in one floor frame, camera heights."""

    rooms: list[Room]
    links: list[Link] = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)  # per room: living, bedroom, ..., closet, hallway
    camera_m: float = 1.5


# --------------------------------------------------------------------------------------------------
# Footprints (metres, axis-aligned)
# --------------------------------------------------------------------------------------------------
def _pick(rng: np.random.Generator, table: dict[str, float]) -> str:
    keys = list(table)
    p = np.array([table[k] for k in keys], dtype=np.float64)
    return str(keys[int(rng.choice(len(keys), p=p / p.sum()))])


def _ok(poly, min_part: float, max_vertices: int = 16) -> bool:
    if not isinstance(poly, Polygon) or poly.is_empty or not poly.is_valid or len(poly.interiors):
        return False
    minx, miny, maxx, maxy = poly.bounds
    if max(maxx - minx, maxy - miny) > MAX_EXTENT_M:
        return False
    core = poly.buffer(-min_part / 2 + 0.01)
    if not isinstance(core, Polygon) or core.is_empty:
        return False
    verts = _vertices(poly)
    if not 4 <= len(verts) <= max_vertices:
        return False
    _, vec = polygon_edges(verts)
    return float(np.linalg.norm(vec, axis=1).min()) >= 0.3


def _corridor(rng: np.random.Generator) -> Polygon:
    """A hallway: straight, L, T or U, 0.9 to 1.6 m wide, arms 2 to 9 m long."""
    c = rng.uniform(0.9, 1.6)
    shape = _pick(rng, {"I": 0.35, "L": 0.3, "T": 0.22, "U": 0.13})
    l1, l2 = rng.uniform(3.0, 9.0), rng.uniform(2.0, 5.5)
    poly = shapely_box(0.0, 0.0, l1, c)
    if shape == "L":
        poly = poly.union(shapely_box(0.0, 0.0, c, l2))
    elif shape == "T":
        x = rng.uniform(0.25, 0.75) * (l1 - c)
        poly = poly.union(shapely_box(x, 0.0, x + c, l2))
    elif shape == "U":
        poly = poly.union(shapely_box(0.0, 0.0, c, l2)).union(shapely_box(l1 - c, 0.0, l1, l2))
    return shapely.geometry.polygon.orient(poly.simplify(1e-6), 1.0)


def main_footprint(rng: np.random.Generator) -> tuple[Polygon, str, str]:
    """(footprint in metres, kind, label) of a home's main room; every part at least ~0.9 m wide."""
    kinds = {k: v[0] for k, v in MAIN_KINDS.items()}
    for _ in range(60):
        kind = _pick(rng, kinds)
        _, labels, wr, dr, shapes = MAIN_KINDS[kind]
        label = str(labels[int(rng.integers(len(labels)))])
        if kind == "hallway":
            poly, min_part = _corridor(rng), 0.85
        else:
            w, d = rng.uniform(*wr), rng.uniform(*dr)
            poly, min_part = footprint_shape(rng, _pick(rng, shapes), w, d, irregular_ops=4), 1.2
        if _ok(poly, min_part):
            return shapely.geometry.polygon.orient(poly.simplify(1e-6), 1.0), kind, label
    return shapely_box(0.0, 0.0, 4.0, 3.5), "bedroom", "bedroom"


# --------------------------------------------------------------------------------------------------
# Neighbours behind doorways
# --------------------------------------------------------------------------------------------------
def _neighbour_extent(
    rng: np.random.Generator, kind: str, width: float, reach_in: bool = False
) -> tuple[float, float, str]:
    """(span along the wall, depth away from it, label) of a space behind a doorway ``width`` wide."""
    if kind == "closet":
        if reach_in:  # its doorway (sliding or bifold doors) spans most of it
            return width + rng.uniform(0.1, 0.6), rng.uniform(0.55, 0.85), "closet"
        return max(width + 0.2, rng.uniform(1.2, 2.6)), rng.uniform(1.1, 2.4), "closet"
    if kind == "hallway":
        if rng.random() < 0.55:  # along the wall
            return width + rng.uniform(1.0, 7.0), rng.uniform(0.9, 1.6), "hallway"
        return max(width + rng.uniform(0.0, 0.3), rng.uniform(0.9, 1.5)), rng.uniform(2.5, 7.0), "hallway"
    label = str(rng.choice(["bedroom", "bathroom", "office", "kitchen", "dining room", "laundry"]))
    return max(width + 0.4, rng.uniform(2.4, 5.5)), rng.uniform(2.4, 5.0), label


def _edge_frame(verts: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Start, unit direction, outward normal (counter-clockwise polygon) and length of edge ``k``."""
    starts, vec = polygon_edges(verts)
    length = float(np.linalg.norm(vec[k]))
    e = vec[k] / length
    return starts[k], e, np.array([e[1], -e[0]]), length


def _far_feature(verts: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> tuple[int, float, float] | None:
    """The edge of ``verts`` carrying the segment p0-p1, and the segment's [w0, w1] along it."""
    starts, vec = polygon_edges(verts)
    for k in range(len(verts)):
        length = float(np.linalg.norm(vec[k]))
        e = vec[k] / length
        n = np.array([-e[1], e[0]])
        if abs((p0 - starts[k]) @ n) > 1e-6 or abs((p1 - starts[k]) @ n) > 1e-6:
            continue
        w = sorted([float((p0 - starts[k]) @ e), float((p1 - starts[k]) @ e)])
        if w[0] >= -1e-6 and w[1] <= length + 1e-6:
            return k, max(w[0], 0.0), min(w[1], length)
    return None


@dataclass
class _Space:
    """A space in metres while the home is built."""

    verts: np.ndarray
    kind: str
    label: str
    ceiling: float
    features: list[WallFeature] = field(default_factory=list)
    reach_in: bool = False  # a closet entered only as far as its doorway

    @property
    def poly(self) -> Polygon:
        return Polygon(self.verts)

    def taken(self, k: int) -> list[tuple[float, float]]:
        return [(f.w0, f.w1) for f in self.features if f.edge == k]


# The homes world's closed doors, windows and pictures: taller windows, more room between features.
HOME_FEATURES = FeatureSizes(
    widths=(("door", 0.7, 0.95), ("window", 0.6, 2.4), ("picture", 0.3, 1.1)),
    window_sill=(0.3, 1.1),
    window_height=(0.8, 1.8),
    window_head=0.12,
    gap=0.12,
)


def _decorate(rng: np.random.Generator, space: _Space, hallway: bool) -> None:
    """Closed doors, windows and pictures on the free parts of a space's walls (metres, in place)."""
    _, vec = polygon_edges(space.verts)
    lengths = np.linalg.norm(vec, axis=1)
    small = space.kind == "closet"
    plan = (
        ["door"] * int(rng.integers(1 if hallway else 0, 5 if hallway else 3))
        + ["window"] * (0 if small or hallway else int(rng.integers(0, 4)))
        + ["picture"] * int(rng.integers(0, 2 if small else 4))
    )
    taken = [space.taken(k) for k in range(len(lengths))]
    space.features += place_on_walls(rng, plan, lengths, space.ceiling, taken, HOME_FEATURES)


def _attach(
    rng: np.random.Generator, spaces: list[_Space], links: list[tuple[int, int, int, int, float]]
) -> None:
    """Try to add one doorway on the main room's walls with a space behind it (metres, in place)."""
    main = spaces[0]
    _, vec = polygon_edges(main.verts)
    lengths = np.linalg.norm(vec, axis=1)
    is_door = rng.random() < 0.62
    reach_in = False
    if is_door:
        width = rng.uniform(0.7, 0.95)
        kind = _pick(rng, {"closet": 0.45, "room": 0.3, "hallway": 0.25})
        reach_in = kind == "closet" and rng.random() < 0.5
        if reach_in:
            width = rng.uniform(1.0, 2.0)
    else:
        width = rng.uniform(0.9, 3.2)
        kind = _pick(rng, {"hallway": 0.4, "room": 0.6})
    k = int(rng.integers(len(lengths)))
    if lengths[k] < 1.0:
        return
    width = min(width, lengths[k] - 0.25)
    if width < 0.65:
        return
    a = rng.uniform(0.1, lengths[k] - width - 0.1)
    if not _free(main.taken(k), a, a + width, 0.15):
        return
    thickness = rng.uniform(0.08, 0.16)
    span, depth, label = _neighbour_extent(rng, kind, width, reach_in)
    start, e, out, _ = _edge_frame(main.verts, k)
    for shrink in (1.0, 0.6, 0.35):
        sp = max(width + 0.1 if kind != "hallway" else width, span * shrink)
        dp = max(0.55, depth * shrink)
        u0 = a - rng.uniform(0.0, sp - width)
        u1 = u0 + sp
        corners = [
            start + e * u + out * v
            for u, v in ((u0, thickness), (u1, thickness), (u1, thickness + dp), (u0, thickness + dp))
        ]
        poly = shapely.geometry.polygon.orient(Polygon(corners), 1.0)
        if poly.distance(main.poly) < thickness - 1e-6 or any(
            poly.distance(s.poly) < 0.08 for s in spaces[1:]
        ):
            continue
        if max(sp, dp) > MAX_EXTENT_M:
            continue
        verts = _vertices(poly)
        p0 = start + e * a + out * thickness
        p1 = start + e * (a + width) + out * thickness
        far = _far_feature(verts, p0, p1)
        if far is None:  # pragma: no cover - the near side of the rectangle carries the doorway
            continue
        ceiling = float(
            np.clip(main.ceiling + (rng.uniform(-0.25, 0.25) if rng.random() < 0.3 else 0.0), 2.25, 3.3)
        )
        top = min(main.ceiling, ceiling)
        if is_door:
            z1 = min(rng.uniform(1.95, 2.15), top - 0.1)
        else:
            z1 = top if rng.random() < 0.35 else min(rng.uniform(2.0, 2.5), top - 0.05)
        fkind = "door" if is_door else "opening"
        main.features.append(WallFeature(fkind, k, float(a), float(a + width), 0.0, float(z1)))
        space = _Space(verts, "closet" if kind == "closet" else kind, label, ceiling, reach_in=reach_in)
        space.features.append(WallFeature(fkind, far[0], far[1], far[2], 0.0, float(z1)))
        spaces.append(space)
        links.append((0, len(main.features) - 1, len(spaces) - 1, 0, thickness))
        return


def _door_leaf(
    rng: np.random.Generator, space: _Space, f: WallFeature, cams: np.ndarray, boxes: list[Box]
) -> Box | None:
    """An open door's leaf in ``space``: swung flat against the wall beside the doorway, or at 90 degrees."""
    start, e, out, length = _edge_frame(space.verts, f.edge)
    inward = -out
    width = f.w1 - f.w0
    half_t = 0.022
    hinge_left = rng.random() < 0.5
    if rng.random() < 0.5:  # flat against the wall, beside the doorway on the hinge side
        c_along = f.w0 - width / 2 - 0.03 if hinge_left else f.w1 + width / 2 + 0.03
        if not (0 < c_along - width / 2 and c_along + width / 2 < length):
            return None
        if not _free(
            [(g.w0, g.w1) for g in space.features if g.edge == f.edge and g is not f and g.kind != "picture"],
            c_along - width / 2,
            c_along + width / 2,
            0.02,
        ):
            return None
        centre, axis = start + e * c_along + inward * (half_t + 0.03), e
    else:  # at about 90 degrees, hinged at one side of the doorway
        hinge = start + e * (f.w0 + half_t if hinge_left else f.w1 - half_t)
        ang = math.radians(rng.uniform(-12, 12))
        axis = inward * math.cos(ang) + e * math.sin(ang)
        centre = hinge + axis * (width / 2 + 0.01)
    leaf = Box(centre, axis, width / 2 - 0.01, half_t, f.z1 - 0.01, kind="leaf")
    fp = Polygon(leaf.footprint())
    if not space.poly.buffer(-1e-3).contains(fp):
        return None
    if any(fp.distance(Point(c)) < 0.3 for c in cams) or any(
        fp.intersects(Polygon(b.footprint())) for b in boxes
    ):
        return None
    return leaf


def _free_standing(rng: np.random.Generator, space: _Space, cams: np.ndarray, boxes: list[Box]) -> list[Box]:
    """0 to 3 boxes away from the walls (tables, beds, sofas, islands), clear of cameras and other boxes."""
    if space.kind in ("closet", "hallway") or space.poly.area < 8.0:
        return []
    region = space.poly.buffer(-0.5)
    if region.is_empty:
        return []
    out: list[Box] = []
    taken = [Polygon(b.footprint()) for b in boxes]
    n = int(rng.choice([0, 1, 2, 3], p=[0.3, 0.35, 0.2, 0.15]))
    for centre in _sample_in(rng, region, 32)[: n * 4]:
        if len(out) >= n:
            break
        ang = math.radians(
            float(rng.choice([0.0, 90.0])) + (rng.uniform(-30, 30) if rng.random() < 0.3 else 0.0)
        )
        axis = np.array([math.cos(ang), math.sin(ang)])
        bx = Box(
            centre,
            axis,
            float(rng.uniform(0.25, 1.1)),
            float(rng.uniform(0.2, 0.55)),
            float(min(rng.uniform(0.35, 1.05), space.ceiling - 0.3)),
        )
        fp = Polygon(bx.footprint())
        if not space.poly.contains(fp) or any(fp.distance(Point(c)) < 0.45 for c in cams):
            continue
        if any(fp.distance(q) < 0.3 for q in taken):
            continue
        taken.append(fp)
        out.append(bx)
    return out


# What stands against the walls, by the kind of space: (piece, probability of trying it) in order.
WALL_PIECES: dict[str, tuple[tuple[str, float], ...]] = {
    "living": (("sofa", 0.6), ("cabinet", 0.5), ("shelf", 0.35), ("sofa", 0.2), ("cabinet", 0.3)),
    "bedroom": (("bed", 0.7), ("cabinet", 0.55), ("shelf", 0.25), ("cabinet", 0.25)),
    "kitchen": (("counter", 0.9), ("counter", 0.5), ("tall", 0.5), ("cabinet", 0.2)),
    "bathroom": (("vanity", 0.8), ("shelf", 0.2)),
    "garage": (("shelf", 0.5), ("counter", 0.4), ("cabinet", 0.4), ("shelf", 0.3)),
    "other": (("cabinet", 0.5), ("shelf", 0.45), ("desk", 0.4), ("sofa", 0.2)),
    "closet": (("shelf", 0.4),),
    "hallway": (("cabinet", 0.2), ("shelf", 0.1)),
}
# The one-box pieces that may be narrower than drawn to fit between doors and windows (metres).
NARROWEST = {"counter": 0.9, "vanity": 0.6, "cabinet": 0.5, "shelf": 0.45, "desk": 0.9}
ROOM_LABEL_KIND = {
    "bedroom": "bedroom",
    "bathroom": "bathroom",
    "kitchen": "kitchen",
    "dining room": "living",
}


def _piece(rng: np.random.Generator, piece: str, length: float, ceiling: float) -> list[tuple]:
    """The boxes of one piece against a wall ``length`` long (metres): (along offset from the piece's
    start, width, distance from the wall, depth, height, kind) per box; the first gives the piece's span.
    Kind "part": the same material as the box before it (a sofa's back and arms)."""
    top = ceiling - 0.15
    if piece == "counter":  # a kitchen counter (or a workbench) along much of the wall
        w = min(length - 0.1, rng.uniform(0.6, 0.95) * length)
        return [(0.0, w, 0.0, rng.uniform(0.58, 0.65), rng.uniform(0.86, 0.94), "furniture")]
    if piece == "vanity":
        return [(0.0, rng.uniform(0.8, 1.8), 0.0, rng.uniform(0.5, 0.58), rng.uniform(0.8, 0.9), "furniture")]
    if piece == "tall":  # a fridge or a pantry cabinet
        h = min(rng.uniform(1.7, 2.1), top)
        return [(0.0, rng.uniform(0.7, 0.95), 0.0, rng.uniform(0.62, 0.75), h, "furniture")]
    if piece == "shelf":  # thin and tall
        h = min(rng.uniform(1.5, 2.2), top)
        return [(0.0, rng.uniform(0.5, 1.2), 0.0, rng.uniform(0.25, 0.4), h, "furniture")]
    if piece == "cabinet":  # dresser, sideboard, TV stand, low bookcase
        h = rng.uniform(0.3, 1.0)
        return [(0.0, rng.uniform(0.8, 2.0), 0.0, rng.uniform(0.35, 0.6), h, "furniture")]
    if piece == "desk":
        return [
            (0.0, rng.uniform(1.0, 1.6), 0.0, rng.uniform(0.55, 0.75), rng.uniform(0.72, 0.78), "furniture")
        ]
    if piece == "sofa":  # seat, back against the wall, arms (sometimes)
        w, d = rng.uniform(1.6, 2.5), rng.uniform(0.82, 0.98)
        back_d, back_h, seat_h = rng.uniform(0.16, 0.26), rng.uniform(0.72, 0.92), rng.uniform(0.38, 0.46)
        boxes = [(0.0, w, 0.0, d, seat_h, "furniture"), (0.0, w, 0.0, back_d, back_h, "part")]
        if rng.random() < 0.6:
            arm_w, arm_h = rng.uniform(0.14, 0.24), rng.uniform(0.52, 0.66)
            boxes += [(0.0, arm_w, 0.0, d, arm_h, "part"), (w - arm_w, arm_w, 0.0, d, arm_h, "part")]
        return boxes
    # a bed: headboard against the wall, mattress and frame in front of it
    w = rng.uniform(1.0, 1.95)
    board_d = rng.uniform(0.05, 0.1)
    return [
        (0.0, w + 0.06, 0.0, board_d, rng.uniform(0.95, 1.35), "furniture"),
        (0.03, w, board_d, rng.uniform(1.95, 2.1), rng.uniform(0.48, 0.66), "furniture"),
    ]


BEAM_CHANCE = {"garage": 0.7, "living": 0.45}  # by kind of space; other rooms of 8 m2 and more: 0.25


def _ceiling_beams(rng: np.random.Generator, space: _Space) -> list[Box]:
    """0 to 2 beams or soffits hanging from the ceiling (metres), none in closets and hallways.

    A beam crosses the room from wall to wall along one of its axes (12 to 50 cm deep, 15 to 50 cm wide);
    a soffit runs along a wall (20 to 45 cm deep, 40 cm to 1.1 m wide). Both end the ceiling's edge in
    the image the way a doorway's header does, but no part of the room ends there: the annotation runs
    on, and the network must learn to see past them (the real ZInD garage's beam).
    """
    if space.kind in ("closet", "hallway") or space.poly.area < 8.0:
        return []
    if rng.random() > BEAM_CHANCE.get(space.kind, 0.25):
        return []
    out: list[Box] = []
    for _ in range(int(rng.choice([1, 2], p=[0.7, 0.3]))):
        if rng.random() < 0.7:  # a beam across the room
            inner = space.poly.buffer(-0.6)
            points = _sample_in(rng, inner, 16) if not inner.is_empty else np.zeros((0, 2))
            if len(points) == 0:
                continue
            axis = np.array([1.0, 0.0]) if rng.random() < 0.5 else np.array([0.0, 1.0])
            line = shapely.LineString([points[0] - 30.0 * axis, points[0] + 30.0 * axis]).intersection(space.poly)
            pieces = list(getattr(line, "geoms", [line]))
            piece = min(pieces, key=lambda g: g.distance(Point(points[0])))
            a, b = (np.asarray(c, dtype=float) for c in (piece.coords[0], piece.coords[-1]))
            width, drop = float(rng.uniform(0.15, 0.5)), float(rng.uniform(0.12, 0.5))
            centre, half_length = (a + b) / 2.0, float(np.linalg.norm(b - a)) / 2.0 - 0.01
        else:  # a soffit along a wall of at least 1.5 m
            starts, vectors = polygon_edges(space.verts)
            long = np.nonzero(np.linalg.norm(vectors, axis=1) >= 1.5)[0]
            if len(long) == 0:
                continue
            k = int(long[rng.integers(len(long))])
            p, q = starts[k], starts[k] + vectors[k]
            axis = vectors[k] / np.linalg.norm(vectors[k])
            inward = np.array([-axis[1], axis[0]])  # counter-clockwise polygon: the interior is on the left
            width, drop = float(rng.uniform(0.4, 1.1)), float(rng.uniform(0.2, 0.45))
            centre, half_length = (p + q) / 2.0 + inward * width / 2.0, float(np.linalg.norm(q - p)) / 2.0 - 0.01
        beam = Box(centre, axis, half_length, width / 2.0, space.ceiling, "beam", space.ceiling - drop)
        if space.poly.buffer(1e-6).contains(Polygon(beam.footprint())):
            out.append(beam)
    return out


# Chance that a main room of this kind is two partial rooms (ZInD's open plans: a living room and its
# dining area, a kitchen and its breakfast nook); the rooms world keeps its own 0.35.
SPLIT_CHANCE = {"living": 0.6, "kitchen": 0.3, "garage": 0.35}
HEADER_CHANCE = 0.5  # a header hangs along the line between two partial rooms


def _cut_header(rng: np.random.Generator, space: _Space, cut: shapely.LineString) -> list[Box]:
    """A header (a dropped beam, 10 to 30 cm wide, 15 to 45 cm deep) along the line between a room's two
    partial rooms, half of the time (metres).

    ZInD's open plans often frame the way from a living room to its dining area like a wide doorway: the
    ceiling's edge breaks there as at a room's door, yet the annotation runs on through it (one complete
    room). The network must tell such a header from a doorway's, which closes the room.
    """
    if rng.random() > HEADER_CHANCE:
        return []
    a, b = (np.asarray(c, dtype=float) for c in (cut.coords[0], cut.coords[-1]))
    length = float(np.linalg.norm(b - a))
    width, drop = float(rng.uniform(0.1, 0.3)), float(rng.uniform(0.15, 0.45))
    header = Box((a + b) / 2.0, (b - a) / length, length / 2.0 - 0.01, width / 2.0, space.ceiling, "beam",
                 space.ceiling - drop)
    return [header] if space.poly.buffer(1e-6).contains(Polygon(header.footprint())) else []


def _doorway_cameras(rng: np.random.Generator, space: _Space, n: int) -> np.ndarray:
    """Up to ``n`` cameras (metres) in the doorway of a reach-in closet, 1 to 12 cm inside its door line
    and 15 cm clear of the jambs, 0.5 m apart: where ZInD's photographers stand in one (the shared sample's
    closets pano_26 and pano_29: 0.014 and 0.033 camera heights from their polygon, 2 and 5 cm at 1.5 m), so
    that half the panorama looks out of the room."""
    door = space.features[0]  # the doorway of its link, added first
    start, e, out, _ = _edge_frame(space.verts, door.edge)
    chosen: list[np.ndarray] = []
    for _ in range(16):
        if len(chosen) == n:
            break
        p = start + e * rng.uniform(door.w0 + 0.15, door.w1 - 0.15) - out * rng.uniform(0.01, 0.12)
        if all(np.linalg.norm(p - q) >= 0.5 for q in chosen):
            chosen.append(p)
    return np.array(chosen).reshape(-1, 2)


def _closet_fittings(rng: np.random.Generator, space: _Space, cams: np.ndarray) -> list[Box]:
    """A reach-in closet's fittings along its back wall (metres): a shelf at 1.6 to 1.9 m, and often
    clothes hanging under it and a low rack on the floor, all 0.3 m clear of the cameras."""
    door = space.features[0]
    _, _, door_out, _ = _edge_frame(space.verts, door.edge)
    starts, vec = polygon_edges(space.verts)
    k = int(np.argmin([_edge_frame(space.verts, j)[2] @ door_out for j in range(len(starts))]))
    start, e, out, length = _edge_frame(space.verts, k)
    door_line = shapely.LineString([starts[door.edge], starts[door.edge] + vec[door.edge]])
    depth = float(np.clip(Point(start + e * length / 2).distance(door_line) - 0.45, 0.12, 0.45))
    top = min(float(rng.uniform(1.6, 1.9)), space.ceiling - 0.2)
    d = float(rng.uniform(0.6, 1.0)) * depth
    boxes = [Box(start + e * length / 2 - out * (d / 2 + 0.01), e, length / 2 - 0.02, d / 2, top, "furniture",
                 top - 0.03)]
    if rng.random() < 0.5:  # clothes on a rail under the shelf, in a few runs
        w = rng.uniform(0.05, 0.2)
        while w < length - 0.3:
            run = float(rng.uniform(0.2, min(1.0, length - 0.05 - w)))
            dc = float(rng.uniform(0.5, 1.0)) * depth
            bottom = float(rng.uniform(0.6, 1.2))
            boxes.append(Box(start + e * (w + run / 2) - out * (dc / 2 + 0.03), e, run / 2, dc / 2,
                             top - 0.08, "furniture", bottom))
            w += run + rng.uniform(0.02, 0.4)
    if rng.random() < 0.4:  # a shoe rack or boxes on the floor
        run = float(rng.uniform(0.4, length - 0.1))
        w = float(rng.uniform(0.05, length - run - 0.05))
        boxes.append(Box(start + e * (w + run / 2) - out * (depth / 2 + 0.01), e, run / 2, depth / 2,
                         float(rng.uniform(0.1, 0.4))))
    inner = space.poly.buffer(1e-6)
    return [b for b in boxes if inner.contains(Polygon(b.footprint()))
            and all(Polygon(b.footprint()).distance(Point(c)) >= 0.3 for c in cams)]


def _move_cameras(
    rng: np.random.Generator,
    cams: np.ndarray,
    moving: list[int],
    parts: list[Polygon],
    margin: float,
    furniture: list[Polygon],
) -> np.ndarray | None:
    """``cams`` with the cameras ``moving`` placed anew in their own part, ``margin`` inside its walls,
    0.35 m clear of ``furniture`` and 0.5 m from the other cameras; None where one finds no place."""
    out = cams.copy()
    clear = shapely.unary_union([fp.buffer(0.35) for fp in furniture])
    for i in moving:
        part = parts[int(np.argmax([p.buffer(1e-6).contains(Point(out[i])) for p in parts]))]
        region = part.buffer(-margin).difference(clear)
        if region.is_empty:
            return None
        others = np.delete(out, i, axis=0)
        for q in _sample_in(rng, region, 64):
            if len(others) == 0 or np.linalg.norm(others - q, axis=1).min() >= 0.5:
                out[i] = q
                break
        else:
            return None
    return out


def _wall_furniture(
    rng: np.random.Generator, space: _Space, cams: np.ndarray, parts: list[Polygon], margin: float
) -> tuple[list[Box], np.ndarray]:
    """Furniture against the walls (metres): sofas, beds, low cabinets, thin tall shelves, kitchen
    counters, vanities, by the kind of space (:data:`WALL_PIECES`); a third of the spaces stay empty.
    Returns the boxes and the cameras, some moved.

    Clear of a 0.6 m deep zone in front of every door and opening (and of the doorway's span on its
    wall) and of each other; nothing taller than a window's sill in front of it. A camera closer than
    0.35 m to a piece moves elsewhere in its partial room (``parts``, ``margin`` inside the walls), as a
    photographer sets the tripod where the floor is free; a piece that leaves it no place is not placed.
    Like every box, the pieces occlude the walls in the image but are no part of the layout.
    """
    kind = space.kind if space.kind != "room" else ROOM_LABEL_KIND.get(space.label, "other")
    if rng.random() < 0.33:
        return [], cams
    _, vec = polygon_edges(space.verts)
    lengths = np.linalg.norm(vec, axis=1)
    inner = space.poly.buffer(-1e-3)
    keep_clear = []
    for f in space.features:
        if f.kind in ("door", "opening"):
            start, e, out, _ = _edge_frame(space.verts, f.edge)
            a, b = start + e * (f.w0 - 0.05), start + e * (f.w1 + 0.05)
            keep_clear.append(Polygon([a, b, b - out * 0.6, a - out * 0.6]))
    out_boxes: list[Box] = []
    taken: list[Polygon] = []
    for piece, chance in WALL_PIECES.get(kind, ()):
        if rng.random() > chance:
            continue
        for _try in range(10):
            k = int(rng.choice(len(lengths), p=lengths / lengths.sum()))  # long walls take more
            boxes_m = _piece(rng, piece, float(lengths[k]), space.ceiling)
            top = max(p[4] for p in boxes_m)
            blocked = sorted(
                (g.w0 - 0.05, g.w1 + 0.05)
                for g in space.features
                if g.edge == k
                and (g.kind in ("door", "opening") or (g.kind == "window" and top > g.z0 - 0.02))
            )
            narrowest = min(boxes_m[0][1], NARROWEST.get(piece, np.inf))
            gaps, lo = [], 0.02
            for b0, b1 in blocked + [(lengths[k] - 0.02, np.inf)]:
                if b0 - lo >= narrowest:
                    gaps.append((lo, b0))
                lo = max(lo, b1)
            if not gaps:
                continue
            g0, g1 = gaps[int(rng.integers(len(gaps)))]
            if piece in NARROWEST:  # one box: as wide as it was drawn or as the free wall allows
                boxes_m = [(0.0, min(boxes_m[0][1], g1 - g0), *boxes_m[0][2:])]
            span = boxes_m[0][1]
            a = g0 + rng.uniform(0.0, max(g1 - g0 - span, 0.0))
            start, e, out, _ = _edge_frame(space.verts, k)
            gap = rng.uniform(0.01, 0.03)
            boxes = [
                Box(start + e * (a + off + w / 2) - out * (gap + d0 + d / 2), e, w / 2, d / 2, h, bkind)
                for off, w, d0, d, h, bkind in boxes_m
            ]
            fps = [Polygon(b.footprint()) for b in boxes]
            if not all(inner.contains(fp) for fp in fps):
                continue
            if any(fp.intersects(q) for fp in fps for q in keep_clear + taken):
                continue
            moving = [i for i, c in enumerate(cams) if any(fp.distance(Point(c)) < 0.35 for fp in fps)]
            if moving:
                moved = _move_cameras(rng, cams, moving, parts, margin, taken + fps)
                if moved is None:
                    continue
                cams = moved
            out_boxes += boxes
            taken += [fp.buffer(0.03) for fp in fps]
            break
    return out_boxes, cams


def random_home(rng: np.random.Generator) -> Home:
    """A random home: the main room with 2 to 5 cameras, 1 to 4 doorways, spaces behind them (some with
    cameras: closets, hallways, rooms), in the tour's floor frame and camera-height units."""
    camera_m = float(rng.uniform(1.2, 1.7))
    ceiling_m = float(rng.uniform(2.35, 3.2))
    for _attempt in range(20):
        footprint, kind, label = main_footprint(rng)
        if kind == "garage":
            ceiling = max(ceiling_m, float(rng.uniform(2.4, 3.2)))
        else:
            ceiling = ceiling_m
        main = _Space(_vertices(footprint), kind, label, ceiling)
        parts, cut = _split(rng, footprint, SPLIT_CHANCE[kind]) if kind in SPLIT_CHANCE else ([footprint], None)
        margin = 0.4 if kind != "hallway" else 0.3
        main_cams = _place_cameras(rng, parts, footprint, int(rng.integers(2, 6)), margin)
        if len(main_cams) >= 2:
            break
    else:  # pragma: no cover - a 4 x 3.5 m fallback always fits two cameras
        raise RuntimeError("no main room with two cameras")
    spaces = [main]
    links: list[tuple[int, int, int, int, float]] = []
    n_doorways = int(rng.choice([1, 2, 3, 4], p=[0.25, 0.35, 0.25, 0.15]))
    for _ in range(n_doorways * 3):
        if len(spaces) - 1 >= n_doorways:
            break
        _attach(rng, spaces, links)
    for sp in spaces:
        _decorate(rng, sp, sp.kind == "hallway")

    # cameras: the main room's, and some of the spaces behind the doorways
    cams_m: list[np.ndarray] = [main_cams]
    margins = [margin]
    for sp in spaces[1:]:
        chance = {"closet": 0.8, "hallway": 0.6}.get(sp.kind, 0.5)
        # Two views of a closet where they fit: a room with one view makes no training pair.
        n = 0 if rng.random() > chance else (2 if sp.kind == "closet" else int(rng.integers(1, 4)))
        minx, miny, maxx, maxy = sp.poly.bounds
        m = min(0.4, 0.3 * min(maxx - minx, maxy - miny))
        margins.append(m)
        if not n:
            cams_m.append(np.zeros((0, 2)))
        elif sp.reach_in:
            cams_m.append(_doorway_cameras(rng, sp, n))
        else:
            cams_m.append(_place_cameras(rng, [sp.poly], sp.poly, n, m))

    # furniture, door leaves, lamps, vents
    boxes_m: list[list[Box]] = []
    for i, (sp, cams) in enumerate(zip(spaces, cams_m, strict=True)):
        feats = [f for f in sp.features if f.kind in ("door", "opening")]
        sp_parts = parts if i == 0 else [sp.poly]
        if sp.reach_in:
            fixed, cams = _closet_fittings(rng, sp, cams.reshape(-1, 2)), cams.reshape(-1, 2)
        else:
            fixed, cams = _wall_furniture(rng, sp, cams.reshape(-1, 2), sp_parts, margins[i])
        cams_m[i] = cams
        bx = _place_boxes(rng, sp.verts, sp.poly, cams.reshape(-1, 2), feats, sp.ceiling)
        if sp.kind not in ("closet", "hallway") and sp.poly.area > 12.0:  # more along the walls
            more = _place_boxes(rng, sp.verts, sp.poly, cams.reshape(-1, 2), feats, sp.ceiling)
            fps = [Polygon(b.footprint()) for b in bx]
            bx += [b for b in more if not any(Polygon(b.footprint()).intersects(q) for q in fps)]
        fps = [Polygon(b.footprint()).buffer(0.03) for b in fixed]
        bx = fixed + [b for b in bx if not any(Polygon(b.footprint()).intersects(q) for q in fps)]
        bx += _free_standing(rng, sp, cams.reshape(-1, 2), bx)
        bx += _ceiling_beams(rng, sp)
        if i == 0 and cut is not None:
            bx += _cut_header(rng, sp, cut)
        boxes_m.append(bx)
    for a, fa, b, fb, _t in links:
        f = spaces[a].features[fa]
        if f.kind != "door" or spaces[b].reach_in or rng.random() < 0.25:  # no leaf on a wide closet door
            continue
        side, feat = (a, f) if rng.random() < 0.6 else (b, spaces[b].features[fb])
        standing = [b for b in boxes_m[side] if b.kind != "beam"]
        leaf = _door_leaf(rng, spaces[side], feat, cams_m[side].reshape(-1, 2), standing)
        if leaf is not None:
            boxes_m[side].append(leaf)

    # Place in the tour's floor frame: a share of homes turned to any angle, then scale to camera heights.
    angle = float(rng.uniform(0.0, 360.0)) if rng.random() < 0.35 else float(rng.choice([0.0, 90.0]))
    shift = rng.uniform(-3.0, 3.0, 2)
    c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))
    rot = np.array([[c, -s], [s, c]])
    unit = 1.0 / camera_m

    def place(p: np.ndarray) -> np.ndarray:
        return (np.asarray(p, dtype=np.float64).reshape(-1, 2) @ rot.T + shift) / camera_m

    rooms: list[Room] = []
    for i, (sp, cams, bxs) in enumerate(zip(spaces, cams_m, boxes_m, strict=True)):
        region = sp.poly.buffer(-0.5)
        lamps = _sample_in(rng, region if not region.is_empty else sp.poly)[
            : int(rng.integers(1, 3 if sp.kind == "closet" else 4))
        ]
        if len(lamps) == 0:
            lamps = np.array([[sp.poly.centroid.x, sp.poly.centroid.y]])
        vent_region = sp.poly.buffer(-0.3)
        vents = (
            _sample_in(rng, vent_region)[: int(rng.integers(0, 3))]
            if sp.kind != "closet" and not vent_region.is_empty
            else []
        )
        sp_parts = parts if i == 0 else [sp.poly]
        cams = cams.reshape(-1, 2)
        part_idx = np.array(
            [int(np.argmax([p.buffer(1e-6).contains(Point(q)) for p in sp_parts])) for q in cams], dtype=int
        )
        rooms.append(
            Room(
                complete=place(sp.verts),
                partials=[place(_vertices(p)) for p in sp_parts],
                cut=None if (i or cut is None) else place(np.asarray(cut.coords)),
                ceiling=sp.ceiling * unit,
                camera_m=camera_m,
                cameras=place(cams) if len(cams) else np.zeros((0, 2)),
                yaws_deg=rng.uniform(0.0, 360.0, len(cams)),
                camera_partial=part_idx,
                features=[
                    WallFeature(f.kind, f.edge, f.w0 * unit, f.w1 * unit, f.z0 * unit, f.z1 * unit)
                    for f in sp.features
                ],
                boxes=[
                    Box(
                        place(b.centre)[0],
                        rot @ b.axis,
                        b.half_length * unit,
                        b.half_depth * unit,
                        b.height * unit,
                        b.kind,
                        b.bottom * unit,
                    )
                    for b in bxs
                ],
                lamps=place(lamps),
                vents=place(vents) if len(vents) else np.zeros((0, 2)),
                axis_deg=angle,
                label=sp.label,
            )
        )
    return Home(
        rooms=rooms,
        links=[Link(a, fa, b, fb, t * unit) for a, fa, b, fb, t in links],
        kinds=[sp.kind for sp in spaces],
        camera_m=camera_m,
    )
