"""Layout of one view: per-column floor and ceiling boundaries -> floor polygon and room height."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from gprcli.errors import InputError
from gprcli.geometry.equirect import column_centres, depth_to_points
from gprcli.layout.depth import horizon_depth_from_boundaries
from gprcli.layout.edges import layout_edge_kinds
from gprcli.layout.openings import OpeningConfig
from gprcli.layout.polygon import manhattan_polygon, raw_polygon
from gprcli.layout.walls import WallConfig, WallFit, fit_walls

POLYGONS = ("walls", "manhattan", "raw")


@dataclass(frozen=True)
class Layout:
    """One view's room layout in its own camera frame (camera-height units).

    Attributes:
        u: (N,) columns of the boundaries.
        ceiling_v, floor_v: (N,) boundaries.
        depth: (N,) horizon depth per column, fused from both boundaries.
        height: floor-to-ceiling height (camera heights).
        raw_polygon: (K', 2) the simplified polygon through the per-column boundary points.
        config, direction: how :attr:`polygon` is made from the points (``config.polygon``) and the wall
            direction it is regularised along (None: estimated from the boundaries).

    :attr:`polygon` and :attr:`walls` are fitted when first asked for: registration reads only the depths
    and ``raw_polygon``, so the pairs of a many-view reconstruction, whose plan takes each view's layout
    from its median boundaries, never pay for their own wall fits (two a pair, about 25 ms each).
    """

    u: np.ndarray
    ceiling_v: np.ndarray
    floor_v: np.ndarray
    depth: np.ndarray
    height: float
    raw_polygon: np.ndarray
    config: LayoutConfig | None = field(default=None, repr=False)
    direction: float | None = None

    @cached_property
    def _outline(self) -> tuple[np.ndarray, WallFit | None]:
        config = LayoutConfig() if self.config is None else self.config
        polygon, walls = None, None
        if config.polygon == "walls":
            noise = math.radians(config.boundary_noise_deg) * (1.0 + self.depth**2)
            walls = fit_walls(depth_to_points(self.depth, self.u), self.direction, noise, config.walls)
            polygon = None if walls is None else walls.polygon
        elif config.polygon == "manhattan":
            polygon = manhattan_polygon(self.depth, self.u, self.direction, simplify=config.simplify,
                                        merge=config.merge)
        return (self.raw_polygon if polygon is None else polygon), walls

    @property
    def polygon(self) -> np.ndarray:
        """(K, 2) the room outline (X, Z) used downstream, as :attr:`LayoutConfig.polygon` says."""
        return self._outline[0]

    @property
    def walls(self) -> WallFit | None:
        """The wall fit behind :attr:`polygon` when it is one ("walls" mode and the fit succeeded)."""
        return self._outline[1]

    @property
    def points(self) -> np.ndarray:
        """(N, 2) per-column boundary points (X, Z)."""
        return depth_to_points(self.depth, self.u)

    @property
    def edge_kinds(self) -> tuple[str, ...]:
        """What each edge of :attr:`polygon` is, "wall" or "occlusion" (:func:`~gprcli.layout.edges.layout_edge_kinds`)."""
        return layout_edge_kinds(self.polygon, self.walls)


@dataclass(frozen=True)
class LayoutConfig:
    """How a view's boundaries become a polygon.

    Attributes:
        polygon: which outline :attr:`Layout.polygon` is (the one every export, fusion and metric uses):
            ``"walls"`` (the default) straight walls meeting at corners, snapped to the wall direction
            where the points support it and left at their own angle elsewhere
            (:func:`gprcli.layout.walls.fit_walls`; the raw outline where the fit fails);
            ``"manhattan"`` every wall along the wall direction or its perpendicular
            (:func:`~gprcli.layout.polygon.manhattan_polygon`); ``"raw"`` the per-column outline
            (:func:`~gprcli.layout.polygon.raw_polygon`), for research.
        walls: the wall fit's settings ("walls").
        boundary_noise_deg: the angular standard deviation of a boundary, which makes the standard
            deviation of a point at horizon depth d along its ray ``noise (1 + d^2)`` ("walls"): 0.7 deg
            is 2 pixels of a 512-row panorama.
        simplify: Douglas-Peucker tolerance of the Manhattan fit, as a fraction of the room's size
            (square root of the raw polygon's area) ("manhattan").
        merge: Manhattan walls parallel and closer than this fraction of the room's size are one wall.
        max_depth: horizon depths beyond this (camera heights) are clamped: a boundary at the horizon
            means "very far", not infinity.
        openings: where a view's boundary runs on through an opening, with a network that has an open
            boundary head (:func:`gprcli.layout.openings.through_openings`).
    """

    polygon: str = "walls"
    walls: WallConfig = WallConfig()
    boundary_noise_deg: float = 0.7
    simplify: float = 0.03
    merge: float = 0.04
    max_depth: float = 30.0
    openings: OpeningConfig = OpeningConfig()

    def __post_init__(self):
        if self.polygon not in POLYGONS:
            raise InputError(f"unknown layout polygon {self.polygon!r}; choose one of {', '.join(POLYGONS)}")

    @property
    def uses_wall_direction(self) -> bool:
        """Whether the polygon is regularised along the room's wall direction ("walls", "manhattan"), so a
        direction measured from the image (:mod:`gprcli.layout.manhattan`) is worth passing."""
        return self.polygon != "raw"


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
    return Layout(u, ceiling_v, np.asarray(floor_v, dtype=np.float64), depth, height, raw, config, direction)


