"""Horizon depth of a view's walls from its floor and ceiling boundaries."""

from __future__ import annotations

import numpy as np

from gprcli.errors import GeometryError
from gprcli.geometry.equirect import boundary_v_to_depth, ceiling_height_from_boundaries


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
