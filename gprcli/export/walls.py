"""The edges of a plan as the exports draw them: one straight segment per edge of the room polygon, each a
wall the cameras saw, an opening or an occlusion (:mod:`gprcli.layout.edges`).

Every dimensioned export (SVG and PNG length labels, DXF DIMENSIONs, IFC walls) reads its edges from
:func:`plan_walls`, so they agree on the count, the lengths, the kinds and the side that is outside: walls
are drawn solid, dimensioned and built; the other edges are drawn dashed, on their own layer, and neither
dimensioned nor built.

Frame: floor-plane (X, Z) of view 0 (:mod:`gprcli.geometry.equirect`), **metres** (camera heights times
``plan.camera_height_m``). The ring is counter-clockwise in (X, Z) (:func:`gprcli.export.room_json.plan_outline`),
so the room lies to the left of each wall's direction and the outward normal is the direction turned
clockwise: ``normal = (dZ, -dX)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon

from gprcli.errors import GeometryError, InputError
from gprcli.export.room_json import plan_edge_kinds, plan_outline, signed_area
from gprcli.fusion import FloorPlan
from gprcli.layout.edges import WALL

DEFAULT_WALL_THICKNESS_M = 0.1
# Consecutive vertices closer than this (metres) are one corner: the wall between them has no length.
_SAME_POINT_M = 1e-9
# A corner's mitre is cut off (the wall ends square) where it would reach further than this many
# thicknesses from the room line: very sharp corners, and walls shorter than their thickness.
_MAX_MITRE = 4.0


@dataclass(frozen=True)
class Walls:
    """K walls of a room, in order round the counter-clockwise ring; (X, Z) metres, view 0's frame.

    Attributes:
        start: (K, 2) where each wall starts; wall i ends where wall i + 1 starts (the last at ``start[0]``).
        kind: (K,) what each edge is, ``"wall"``, ``"opening"`` or ``"occlusion"``
            (:data:`gprcli.layout.edges.EDGE_KINDS`); default every edge a wall.
    """

    start: np.ndarray
    kind: tuple[str, ...] = ()

    def __post_init__(self):
        if not len(self.kind):
            object.__setattr__(self, "kind", (WALL,) * len(self.start))
        if len(self.kind) != len(self.start):
            raise GeometryError(f"{len(self.start)} walls but {len(self.kind)} edge kinds")

    def __len__(self) -> int:
        return len(self.start)

    @property
    def end(self) -> np.ndarray:
        """(K, 2) where each wall ends."""
        return np.roll(self.start, -1, axis=0)

    @property
    def length(self) -> np.ndarray:
        """(K,) wall lengths, metres."""
        return np.linalg.norm(self.end - self.start, axis=1)

    @property
    def direction(self) -> np.ndarray:
        """(K, 2) unit vectors from start to end."""
        return (self.end - self.start) / self.length[:, None]

    @property
    def normal(self) -> np.ndarray:
        """(K, 2) unit normals pointing out of the room (the direction turned clockwise in (X, Z))."""
        d = self.direction
        return np.stack([d[:, 1], -d[:, 0]], axis=-1)

    @property
    def midpoint(self) -> np.ndarray:
        """(K, 2) wall midpoints."""
        return 0.5 * (self.start + self.end)

    @property
    def is_wall(self) -> np.ndarray:
        """(K,) whether each edge is a wall the cameras saw (drawn solid, dimensioned, built)."""
        return np.array([k == WALL for k in self.kind], dtype=bool)

    @property
    def angle_deg(self) -> np.ndarray:
        """(K,) direction of each wall, degrees counter-clockwise from +X in (X, Z), in (-180, 180]."""
        d = self.direction
        return np.degrees(np.arctan2(d[:, 1], d[:, 0]))


def plan_walls(plan: FloorPlan) -> Walls:
    """The plan's edges: one per edge of :func:`~gprcli.export.room_json.plan_outline`, in metres, each with
    its kind (:func:`~gprcli.export.room_json.plan_edge_kinds`).

    Repeated consecutive vertices are merged first, so no edge has zero length.

    Raises:
        GeometryError, InputError: the plan cannot be exported (see ``plan_outline``).
    """
    ring = plan_outline(plan) * plan.camera_height_m
    step = np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1)
    keep = step > _SAME_POINT_M  # edge i leaves vertex i: a kept vertex keeps its edge's kind
    kinds = plan_edge_kinds(plan)
    return Walls(ring[keep], tuple(k for k, kept in zip(kinds, keep, strict=True) if kept))


def edge_runs(chosen: np.ndarray) -> list[tuple[np.ndarray, bool]]:
    """The stretches of consecutive chosen edges of a closed ring (edge i from vertex i to i + 1), as
    (vertex indices, closed): the whole ring, closed, when every edge is chosen; else each stretch's
    vertices in order, open (a stretch of m edges has m + 1 vertices)."""
    chosen = np.asarray(chosen, dtype=bool)
    n = len(chosen)
    if n == 0 or not chosen.any():
        return []
    if chosen.all():
        return [(np.arange(n), True)]
    runs: list[list[int]] = []
    start = int(np.flatnonzero(~chosen)[0]) + 1  # begin just after an unchosen edge, so no stretch wraps
    for k in range(start, start + n):
        if chosen[k % n]:
            if not runs or runs[-1][-1] != k:
                runs.append([k])
            runs[-1].append(k + 1)
    return [(np.array(run) % n, False) for run in runs]


def format_length(metres: float) -> str:
    """A wall length as drawings label it: centimetres, ``"3.42 m"``."""
    return f"{metres:.2f} m"


def reading_angle_deg(direction_sheet: np.ndarray) -> np.ndarray:
    """The rotation (degrees) of text that runs along ``direction_sheet`` and reads left to right.

    Args:
        direction_sheet: (..., 2) directions in drawing coordinates (x right, y down, as SVG and images).
    Returns:
        (...) angles in [-90, 90): the text's baseline direction, clockwise on the page from +x (SVG's
        ``rotate()``), turned by 180 degrees where the wall's own direction would put the text upside down.
        Text along a vertical wall reads upwards (-90), from the right of the sheet, as drawings do.
    """
    d = np.asarray(direction_sheet, dtype=np.float64)
    a = np.degrees(np.arctan2(d[..., 1], d[..., 0]))
    a = np.where(a >= 90.0 - 1e-9, a - 180.0, a)
    return np.where(a < -90.0 - 1e-9, a + 180.0, a)


def check_thickness(thickness: float) -> None:
    """Raises InputError unless ``thickness`` (metres) is a positive finite number."""
    if not (np.isfinite(thickness) and thickness > 0):
        raise InputError(f"wall thickness must be a positive number of metres, got {thickness}")


def wall_footprints(walls: Walls, thickness: float) -> list[np.ndarray]:
    """Each wall's footprint: a quadrilateral outside the room line, mitred where neighbours meet.

    Wall i covers ``start[i]``, ``end[i]``, then its outer corners at the end and at the start, where its
    outer line (the room line moved ``thickness`` along the outward normal) meets the neighbours' outer
    lines, so that the walls of a room close round its corners without gaps or overlaps. Where that corner
    would lie more than a few thicknesses away (a very sharp corner, nearly collinear or very short
    walls) the wall ends square instead.

    Args:
        walls: K walls, metres.
        thickness: wall thickness, metres, > 0.
    Returns:
        K arrays (4, 2), (X, Z) metres, counter-clockwise.
    Raises:
        InputError: the thickness is not a positive number.
    """
    check_thickness(thickness)
    n, d = walls.normal, walls.direction
    outer = walls.start + thickness * n  # a point on each wall's outer line
    prev_outer, prev_d = np.roll(outer, 1, axis=0), np.roll(d, 1, axis=0)
    # The corner at start[i]: outer line of wall i - 1 meets outer line of wall i (solve p + s d = q + t e).
    denom = prev_d[:, 0] * d[:, 1] - prev_d[:, 1] * d[:, 0]
    rel = outer - prev_outer
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (rel[:, 0] * d[:, 1] - rel[:, 1] * d[:, 0]) / denom
    corner = prev_outer + s[:, None] * prev_d
    square_start = outer  # start[i] + t n_i: where wall i ends square
    square_end = walls.end + thickness * n
    far = ~np.isfinite(corner).all(axis=1) | (
        np.linalg.norm(corner - walls.start, axis=1) > _MAX_MITRE * thickness
    )
    footprints = []
    for i in range(len(walls)):
        j = (i + 1) % len(walls)
        a = square_start[i] if far[i] else corner[i]
        b = square_end[i] if far[j] else corner[j]
        quad = np.array([walls.start[i], walls.end[i], b, a])
        # The room is left of start -> end and the wall right of it: this ring is clockwise when sound.
        if signed_area(quad) >= 0 or not Polygon(quad).is_valid:
            quad = np.array([walls.start[i], walls.end[i], square_end[i], square_start[i]])
        footprints.append(quad[::-1].copy())
    return footprints


__all__ = [
    "DEFAULT_WALL_THICKNESS_M",
    "Walls",
    "check_thickness",
    "edge_runs",
    "format_length",
    "plan_walls",
    "reading_angle_deg",
    "wall_footprints",
]
