"""Fusion: per-view layouts and their poses -> one floor plan in the first view's frame."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import Polygon
from shapely.ops import unary_union

from gprcli.errors import GeometryError
from gprcli.geometry.polygon import from_shapely, largest_polygon, to_shapely
from gprcli.geometry.pose import Pose
from gprcli.layout import Layout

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
    """

    polygon: np.ndarray
    height: float
    poses: list[Pose]
    view_polygons: list[np.ndarray]
    names: list[str]
    camera_height_m: float = DEFAULT_CAMERA_HEIGHT_M
    camera_height_known: bool = False
    extra: dict = field(default_factory=dict)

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
) -> FloorPlan:
    """Fuse N >= 1 views: each view's polygon moved into view 0's frame, union, cleanup.

    Args:
        layouts: per-view layouts in their own frames.
        poses: ``view0_from_view_i`` for each view (poses[0] is normally the identity).
        names: labels per view; default "view 0", "view 1", ...
        camera_height_m: metres per camera height if known (else the 1.6 m default, flagged unknown).
    Returns:
        The fused :class:`FloorPlan`: the largest connected part of the union, without holes, slivers
        or spikes; height = mean of the views' heights.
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
    height = float(np.mean([layout.height for layout in layouts]))
    return FloorPlan(
        polygon=polygon,
        height=height,
        poses=list(poses),
        view_polygons=moved,
        names=names,
        camera_height_m=DEFAULT_CAMERA_HEIGHT_M if camera_height_m is None else float(camera_height_m),
        camera_height_known=camera_height_m is not None,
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
