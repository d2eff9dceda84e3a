"""Panorama conventions: the one module that owns them (``shared/DESIGN.md`` section 1).

Everything else in gprcli imports these functions; nothing re-derives a sign or a half pixel.

Image: W x H with W = 2H. Column ``c`` has centre ``u = (c + 0.5) / W`` (u in [0, 1), left to right);
row ``r`` has centre ``v = 2 (r + 0.5) / H - 1`` (v in [-1, 1], top to bottom).
Longitude ``lon = (u - 0.5) 2 pi`` in [-pi, pi); latitude (up positive) ``lat = -v pi / 2``.

Camera frame: origin at the camera, **Y up**, XZ parallel to the floor.
``ray = (cos lat sin lon, sin lat, cos lat cos lon)``: u = 0.5 looks along +Z, u = 0.75 along +X, the seam
(u = 0) along -Z. Floor plane Y = -1 (camera height is the unit), ceiling plane Y = h_ceil - 1.

Handedness: moving right in a panorama turns the view clockwise seen from above, so with X right and Z
forward this frame is *left-handed* in the physical world. A plan drawn in math orientation (x right,
y up) is unmirrored with plan (x, y) = (X, Z); a right-handed Y-up 3D file needs (X, Y, -Z), see
:func:`to_right_handed`.

Every function accepts numpy arrays or torch tensors (and returns the same kind), so the network's loss
and the geometry code share one definition.
"""

from __future__ import annotations

import math
import sys
from functools import lru_cache
from types import SimpleNamespace
from typing import Any

import numpy as np

Array = Any  # numpy.ndarray or torch.Tensor

_NP = SimpleNamespace(
    sin=np.sin,
    cos=np.cos,
    tan=np.tan,
    atan=np.arctan,
    atan2=np.arctan2,
    asin=np.arcsin,
    abs=np.abs,
    clip=np.clip,
    stack=lambda xs, axis: np.stack(xs, axis=axis),
    sqrt=np.sqrt,
    sum=lambda x, axis: np.sum(x, axis=axis),
    where=np.where,
)


def _is_tensor(x: Any) -> bool:
    """Whether x is a torch tensor. Torch is imported only where one is passed in, which means it is
    already imported: the numpy path (the CLI's geometry, exports and plans) never pays for importing it.
    Only torch's own types are checked against ``torch.Tensor``: another thread may be importing torch
    (``gpr register --runtime torch`` loads the network while it measures the images), and a partly
    imported torch has no ``Tensor`` yet."""
    if not type(x).__module__.startswith("torch"):
        return False
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(x, torch.Tensor)


@lru_cache(maxsize=1)
def _torch_namespace() -> SimpleNamespace:
    import torch

    return SimpleNamespace(
        sin=torch.sin,
        cos=torch.cos,
        tan=torch.tan,
        atan=torch.atan,
        atan2=torch.atan2,
        asin=torch.asin,
        abs=torch.abs,
        clip=torch.clamp,
        stack=lambda xs, axis: torch.stack(xs, dim=axis),
        sqrt=torch.sqrt,
        sum=lambda x, axis: torch.sum(x, dim=axis),
        where=torch.where,
    )


def _xp(x: Array) -> SimpleNamespace:
    return _torch_namespace() if _is_tensor(x) else _NP


def _asarray(x: Array) -> Array:
    return x if _is_tensor(x) else np.asarray(x, dtype=np.float64)


# Smallest |latitude| a boundary may have, so that horizon depth stays finite (cot(1e-4) = 1e4 heights).
MIN_ABS_LAT = 1e-4


# --------------------------------------------------------------------------------------------------
# Pixels, (u, v), (lon, lat)
# --------------------------------------------------------------------------------------------------
def column_to_u(c: Array, width: int) -> Array:
    """Column index (float allowed) -> u. Column c's centre is u = (c + 0.5) / width."""
    return (_asarray(c) + 0.5) / width


def u_to_column(u: Array, width: int) -> Array:
    """u -> continuous column coordinate (column c's centre is at c), inverse of :func:`column_to_u`."""
    return _asarray(u) * width - 0.5


def row_to_v(r: Array, height: int) -> Array:
    """Row index (float allowed) -> v in [-1, 1], top to bottom; row r's centre is 2 (r + 0.5) / H - 1."""
    return 2.0 * (_asarray(r) + 0.5) / height - 1.0


def v_to_row(v: Array, height: int) -> Array:
    """v -> continuous row coordinate, inverse of :func:`row_to_v`."""
    return (_asarray(v) + 1.0) * height / 2.0 - 0.5


def column_centres(n: int) -> np.ndarray:
    """The u of the centres of n equally spaced columns: (arange(n) + 0.5) / n, shape (n,)."""
    return (np.arange(n, dtype=np.float64) + 0.5) / n


def u_to_lon(u: Array) -> Array:
    """u in [0, 1) -> longitude in [-pi, pi): lon = (u - 0.5) 2 pi."""
    return (_asarray(u) - 0.5) * (2.0 * math.pi)


def lon_to_u(lon: Array) -> Array:
    """Longitude (radians, any value) -> u, not wrapped (use :func:`wrap_u` to bring it into [0, 1))."""
    return _asarray(lon) / (2.0 * math.pi) + 0.5


def v_to_lat(v: Array) -> Array:
    """v in [-1, 1] -> latitude, up positive: lat = -v pi / 2 (top row looks up)."""
    return -_asarray(v) * (math.pi / 2.0)


def lat_to_v(lat: Array) -> Array:
    """Latitude (radians, up positive) -> v."""
    return -_asarray(lat) * (2.0 / math.pi)


def wrap_u(u: Array) -> Array:
    """Bring u into [0, 1) (cyclic)."""
    return _asarray(u) % 1.0


def cyclic_u_difference(u1: Array, u0: Array) -> Array:
    """Signed cyclic difference u1 - u0 in [-0.5, 0.5)."""
    return (_asarray(u1) - _asarray(u0) + 0.5) % 1.0 - 0.5


# --------------------------------------------------------------------------------------------------
# Rays
# --------------------------------------------------------------------------------------------------
def lonlat_to_ray(lon: Array, lat: Array) -> Array:
    """Unit ray (..., 3) = (cos lat sin lon, sin lat, cos lat cos lon) in the camera frame (Y up)."""
    lon, lat = _asarray(lon), _asarray(lat)
    xp = _xp(lon)
    return xp.stack([xp.cos(lat) * xp.sin(lon), xp.sin(lat), xp.cos(lat) * xp.cos(lon)], -1)


def ray_to_lonlat(p: Array) -> tuple[Array, Array]:
    """Point or ray (..., 3) in the camera frame -> (lon, lat): lon = atan2(X, Z), lat = asin(Y / |p|)."""
    p = _asarray(p)
    xp = _xp(p)
    norm = xp.sqrt(xp.sum(p * p, -1))
    return xp.atan2(p[..., 0], p[..., 2]), xp.asin(xp.clip(p[..., 1] / norm, -1.0, 1.0))


def uv_to_ray(u: Array, v: Array) -> Array:
    """(u, v) -> unit ray (..., 3)."""
    return lonlat_to_ray(u_to_lon(u), v_to_lat(v))


def ray_to_uv(p: Array) -> tuple[Array, Array]:
    """Point or ray (..., 3) -> (u in [0, 1), v in [-1, 1])."""
    lon, lat = ray_to_lonlat(p)
    return wrap_u(lon_to_u(lon)), lat_to_v(lat)


# --------------------------------------------------------------------------------------------------
# Boundaries, horizon depth and floor-plane points
# --------------------------------------------------------------------------------------------------
def boundary_v_to_depth(v: Array, plane_distance: Array | float = 1.0) -> Array:
    """Boundary v -> horizon depth d = h cot|lat| (camera-height units).

    Args:
        v: boundary v (...,); the floor boundary lies below the horizon (v > 0), the ceiling above (v < 0).
        plane_distance: vertical distance h from the camera to the plane: 1 for the floor boundary,
            h_ceil - 1 for the ceiling boundary.
    Returns:
        Horizontal distance from the camera to the boundary point, same shape as v. |lat| is clamped to at
        least ``MIN_ABS_LAT`` so that a boundary at the horizon gives a large, finite depth.
    """
    lat = v_to_lat(v)
    xp = _xp(lat)
    abs_lat = xp.clip(xp.abs(lat), MIN_ABS_LAT, math.pi / 2)
    return plane_distance / xp.tan(abs_lat)


def depth_to_boundary_v(depth: Array, plane_distance: Array | float = 1.0, *, floor: bool = True) -> Array:
    """Horizon depth -> boundary v (inverse of :func:`boundary_v_to_depth`).

    ``floor=True`` gives the floor boundary (below the horizon, v > 0), otherwise the ceiling boundary.
    """
    depth = _asarray(depth)
    xp = _xp(depth)
    abs_lat = xp.atan(plane_distance / depth)
    return lat_to_v(-abs_lat if floor else abs_lat)


def depth_to_points(depth: Array, u: Array) -> Array:
    """Horizon depth at columns u -> floor-plane points (..., 2) as (X, Z) = d (sin lon, cos lon)."""
    depth, lon = _asarray(depth), u_to_lon(u)
    xp = _xp(depth)
    return xp.stack([depth * xp.sin(lon), depth * xp.cos(lon)], -1)


def points_to_depth(points: Array) -> tuple[Array, Array]:
    """Floor-plane points (..., 2) as (X, Z) -> (u in [0, 1), horizontal depth)."""
    points = _asarray(points)
    xp = _xp(points)
    lon = xp.atan2(points[..., 0], points[..., 1])
    return wrap_u(lon_to_u(lon)), xp.sqrt(points[..., 0] ** 2 + points[..., 1] ** 2)


def ceiling_height_from_boundaries(ceiling_v: Array, floor_v: Array) -> Array:
    """Floor-to-ceiling height (camera-height units) from a ceiling and a floor boundary (LED2-Net).

    Per column, a = cot|lat_ceiling| and b = cot|lat_floor| are the horizontal distances of the two
    boundary points at unit height; the ceiling is R = sum(a b) / sum(a a) above the camera (least
    squares of R a = b), so the room is R + 1 tall. Reduces over the last axis.
    """
    a = boundary_v_to_depth(ceiling_v, 1.0)
    b = boundary_v_to_depth(floor_v, 1.0)
    xp = _xp(a)
    return xp.sum(a * b, -1) / xp.sum(a * a, -1) + 1.0


# --------------------------------------------------------------------------------------------------
# Yaw
# --------------------------------------------------------------------------------------------------
def yaw_matrix(beta: float) -> np.ndarray:
    """R_y(beta) acting on (X, Z) column vectors: (X, Z) -> (X cos b + Z sin b, -X sin b + Z cos b).

    It adds beta to the longitude of every point.
    """
    c, s = math.cos(beta), math.sin(beta)
    return np.array([[c, s], [-s, c]])


def rotate_xz(points: Array, beta: Array | float) -> Array:
    """Apply R_y(beta) to points (..., 2) given as (X, Z); adds beta (radians) to their longitude."""
    points = _asarray(points)
    xp = _xp(points)
    if not _is_tensor(beta):
        beta = np.asarray(beta, dtype=np.float64)
        if xp is not _NP:
            beta = sys.modules["torch"].as_tensor(beta, dtype=points.dtype, device=points.device)
    c, s = xp.cos(beta), xp.sin(beta)
    x, z = points[..., 0], points[..., 1]
    return xp.stack([x * c + z * s, -x * s + z * c], -1)


def yaw_to_columns(beta: float, width: int) -> float:
    """A yaw of beta radians is a circular shift of the image by beta / 2pi * width columns to the right."""
    return beta / (2.0 * math.pi) * width


def roll_image(image: np.ndarray, beta: float) -> np.ndarray:
    """Yaw a panorama (H, W, ...) by beta radians; beta must be a whole number of columns."""
    width = image.shape[1]
    shift = yaw_to_columns(beta, width)
    k = int(round(shift))
    if abs(shift - k) > 1e-6:
        raise ValueError(f"yaw of {math.degrees(beta)} deg is not a whole number of the {width} columns")
    return np.roll(image, k, axis=1)


# --------------------------------------------------------------------------------------------------
# Export frames
# --------------------------------------------------------------------------------------------------
def to_right_handed(points: np.ndarray) -> np.ndarray:
    """Camera-frame points (..., 3) -> a right-handed Y-up frame for 3D files (glTF, OBJ): (X, Y, -Z).

    Seen from above in such a viewer, the model matches the unmirrored plan of :func:`plan_xy`.
    """
    points = np.asarray(points, dtype=np.float64)
    return points * np.array([1.0, 1.0, -1.0])


def plan_xy(points_xz: np.ndarray) -> np.ndarray:
    """Floor-plane points (X, Z) -> unmirrored plan coordinates in math orientation (x right, y up).

    With this frame's handedness that is the identity; drawing in an image (y down) negates y.
    """
    return np.asarray(points_xz, dtype=np.float64)
