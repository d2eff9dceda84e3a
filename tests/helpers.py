"""Shared test fixtures: hand-made rooms and their exact boundaries."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gprcli.geometry import equirect as eq
from gprcli.geometry.polygon import horizon_depth

ROOMS = {
    "convex": [(-2.0, -1.5), (3.0, -1.5), (3.0, 2.0), (-2.0, 2.0)],
    "L": [(-2.0, -2.0), (3.0, -2.0), (3.0, 0.5), (0.5, 0.5), (0.5, 3.0), (-2.0, 3.0)],
    "T": [(-3.0, -0.7), (-3.0, 0.8), (3.0, 0.8), (3.0, -0.7), (0.8, -0.7), (0.8, -4.7), (-0.8, -4.7), (-0.8, -0.7)],
    "U": [(-3.0, -3.0), (3.0, -3.0), (3.0, 2.0), (1.5, 2.0), (1.5, 1.0), (-1.5, 1.0), (-1.5, 2.0), (-3.0, 2.0)],
}


def room(name: str, degrees: float = 0.0) -> np.ndarray:
    """A hand-made room polygon (X, Z) around a camera at the origin, rotated by ``degrees``."""
    return eq.rotate_xz(np.array(ROOMS[name]), math.radians(degrees))


def boundaries(polygon: np.ndarray, height: float, n: int = 256):
    """Exact ceiling and floor boundary v of a polygon seen from the origin, at n columns."""
    u = eq.column_centres(n)
    depth = horizon_depth(polygon, u)
    return (
        u,
        eq.depth_to_boundary_v(depth, height - 1.0, floor=False),
        eq.depth_to_boundary_v(depth, 1.0, floor=True),
    )


def visible_polygon(polygon: np.ndarray, rays: int = 8192) -> np.ndarray:
    """The part of a room seen from the origin, densely ray cast."""
    u = eq.column_centres(rays)
    return eq.depth_to_points(horizon_depth(polygon, u), u)


def needs_ifcopenshell():
    """IfcOpenShell, or the test skips: it comes with the optional extra, which the README's install leaves out
    and CI adds (``python -m pytest -m ifc``)."""
    return pytest.importorskip("ifcopenshell", reason='needs the ifc extra: pip install -e ".[ifc]"')
