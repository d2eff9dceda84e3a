"""The homes world's light and trim, on top of a room's :class:`~gprcli.data.synth.look.RoomLook`.

Real photos of empty homes are lit by their windows: bright near them, falling off across the room,
window walls backlit, corners dark, sun patches on the floor, windows blown out with a glow around them,
and the exposure differs a lot from one panorama to the next. The homes world therefore gives each room
a :class:`HomeLight` (:func:`add_home_light`): light from the windows, sun patches on the floor and walls,
blown-out windows with a glow, casings around doors, and a wider per-panorama spread of level and
contrast. The renderer (:mod:`gprcli.data.synth.render`) calls :func:`window_light`,
:func:`sun_on_walls`, :func:`casings` and :func:`home_exposure` and samples the floor's sun map
(:func:`sun_floor_map`) only for rooms that have one; rooms without one (the rooms world,
``RoomLook.light`` None) render as before, with the same random stream.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from gprcli.data.synth.rooms import Room
from gprcli.geometry.polygon import polygon_edges


@dataclass
class SunPatch:
    """Direct sunlight through window ``feature``: a parallel beam travelling along ``travel`` (2,), a unit
    floor-frame vector into the room, descending ``tan_elevation`` camera heights per camera height of
    horizontal travel; the surfaces it reaches are multiplied by ``gain``."""

    feature: int
    travel: np.ndarray
    tan_elevation: float
    gain: float


@dataclass
class HomeLight:
    """Light and trim of a room in the homes world, on top of its :class:`~gprcli.data.synth.look.RoomLook`.

    Real photos of empty homes are lit by their windows: bright near them, falling off across the room,
    window walls backlit, corners dark, sun patches on the floor, windows blown out with a glow around
    them, and the exposure differs a lot from one panorama to the next. The rooms world has none of this
    (``RoomLook.light`` is None) and renders exactly as before.

    ``windows`` (W, 6): per window its centre (x, y), centre height, inward wall normal (x, y) and area
    (camera heights); ``window_power`` (W,) the diffuse light it lets in. ``sun_map``: the floor's sun
    patches, gain - 1 (0 outside), sampled at floor-frame (x, y) as pixel ((x, y) - ``sun_origin``) *
    ``sun_res``. ``casing`` per feature: whether a door or opening has a trim around it, ``casing_width``
    camera heights wide. ``brightness``/``contrast``: ranges of the per-panorama mean level and contrast.
    """

    windows: np.ndarray
    window_power: np.ndarray
    corner_dark: float
    corner_width: float
    sun: list[SunPatch]
    sun_map: np.ndarray | None
    sun_origin: np.ndarray
    sun_res: float
    casing: list[bool]
    casing_colour: np.ndarray
    casing_width: float
    bloom: float
    bloom_sigma: float  # camera-height-independent: pixels at 1024 wide
    box_ambient: float  # the furniture's light (boxes are shaded flat: the room's light before the cut)
    brightness: tuple[float, float]
    contrast: tuple[float, float]


def wall_frames(polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per edge of a counter-clockwise polygon: start (K, 2), unit direction (K, 2), inward normal (K, 2),
    length (K,)."""
    starts, vectors = polygon_edges(polygon)
    lengths = np.linalg.norm(vectors, axis=1)
    e = vectors / lengths[:, None]
    return starts, e, np.stack([-e[:, 1], e[:, 0]], -1), lengths


def _crossings(a: np.ndarray, b: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(N, K) whether segment a[i]-b[i] crosses edge k of ``polygon`` strictly between its own ends."""
    starts, vectors = polygon_edges(polygon)
    d = (b - a)[:, None, :]
    rel = starts[None] - a[:, None, :]
    denom = d[..., 0] * vectors[None, :, 1] - d[..., 1] * vectors[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rel[..., 0] * vectors[None, :, 1] - rel[..., 1] * vectors[None, :, 0]) / denom
        s = (rel[..., 0] * d[..., 1] - rel[..., 1] * d[..., 0]) / denom
    return (np.abs(denom) > 1e-12) & (t > 1e-6) & (t < 1 - 1e-6) & (s >= 0.0) & (s <= 1.0)


def sun_floor_map(room: Room, sun: list[SunPatch], res: float) -> tuple[np.ndarray | None, np.ndarray]:
    """The floor's sun patches as a map, (map, floor-frame position of its pixel (0, 0)).

    A floor point is lit by window f when the line from it towards the sun meets f's wall inside the
    window's rectangle (along [w0, w1], at a height in [z0, z1]) without crossing another wall first:
    each patch is the window's parallel projection onto the floor, clipped by the room (an L-shaped room
    shades its other arm). Hard-edged, blurred by under a map pixel (1/128 camera height).
    """
    if not sun:
        return None, np.zeros(2)
    starts, e, normals, _ = wall_frames(room.complete)
    corners = []
    for sp in sun:
        f = room.features[sp.feature]
        for w in (f.w0, f.w1):
            for z in (f.z0, f.z1):
                corners.append(starts[f.edge] + e[f.edge] * w + sp.travel * (z / sp.tan_elevation))
    lo = np.maximum(np.min(corners, axis=0), room.complete.min(axis=0)) - 4 / res
    hi = np.minimum(np.max(corners, axis=0), room.complete.max(axis=0)) + 4 / res
    nx, ny = (np.maximum(np.ceil((hi - lo) * res), 1)).astype(int)
    gx, gy = np.meshgrid(lo[0] + np.arange(nx) / res, lo[1] + np.arange(ny) / res)
    pts = np.stack([gx.ravel(), gy.ravel()], -1)
    acc = np.zeros(nx * ny, np.float32)
    for sp in sun:
        f = room.features[sp.feature]
        p0, n = starts[f.edge], normals[f.edge]
        s = ((pts - p0) @ n) / float(sp.travel @ n)  # horizontal distance back to the window's wall
        foot = pts - s[:, None] * sp.travel
        u = (foot - p0) @ e[f.edge]
        z = s * sp.tan_elevation
        idx = np.nonzero((s > 0) & (u >= f.w0) & (u <= f.w1) & (z >= f.z0) & (z <= f.z1))[0]
        if len(idx) == 0:
            continue
        cross = _crossings(pts[idx], foot[idx], room.complete)
        cross[:, f.edge] = False
        lit = idx[~cross.any(axis=1)]
        acc[lit] += np.float32(sp.gain - 1.0)
    sun_map = cv2.GaussianBlur(acc.reshape(ny, nx), (0, 0), 0.7)
    return sun_map, lo


def window_light(
    px: np.ndarray, py: np.ndarray, pz: np.ndarray, normal: tuple, light: HomeLight
) -> np.ndarray:
    """Diffuse light from the windows at points (px, py, pz) of a surface with normal ``normal`` (3 arrays
    or floats, unit): per window power * area * cos(out of the window) * cos(onto the surface) /
    (d^2 + area), the solid angle a window fills, so at most about ``power`` right in front of it and
    falling off with the square of the distance across the room."""
    shape = np.broadcast_shapes(np.shape(px), np.shape(py), np.shape(pz))
    acc = np.zeros(shape, np.float32)
    mx, my, mz = normal
    for (cx, cy, cz, nx, ny, area), p in zip(light.windows, light.window_power, strict=True):
        dx, dy, dz = px - cx, py - cy, pz - cz
        d2 = dx * dx + dy * dy + dz * dz
        inv = 1.0 / np.sqrt(d2 + 1e-9)
        cos_w = np.maximum((dx * nx + dy * ny) * inv, 0.0)
        cos_r = np.maximum(-(dx * mx + dy * my + dz * mz) * inv, 0.0)
        acc += (p * area * cos_w * cos_r / (d2 + area)).astype(np.float32)
    return acc


def sun_on_walls(
    room: Room,
    light: HomeLight,
    wall: np.ndarray,
    h_wall: np.ndarray,
    foot: np.ndarray,
    edge: np.ndarray,
    hc: float,
) -> None:
    """Multiply, in place, the wall band ``wall`` (rows, N, 3) by the sun patches that reach the walls.

    ``h_wall`` (rows, N) heights, ``foot`` (N, 2) and ``edge`` (N,) the columns' wall points and walls. A
    wall point is lit when the line from it towards the sun meets the window's rectangle without
    crossing another wall (as on the floor); soft edges of about 1 cm.
    """
    starts, e, normals, _ = wall_frames(room.complete)
    eps = np.float32(0.012)
    for sp in light.sun:
        f = room.features[sp.feature]
        p0, n = starts[f.edge], normals[f.edge]
        s = ((foot - p0) @ n) / float(sp.travel @ n)
        back = foot - s[:, None] * sp.travel
        u = (back - p0) @ e[f.edge]
        lo = f.z0 - s * sp.tan_elevation
        hi = f.z1 - s * sp.tan_elevation
        cand = (
            (edge != f.edge)
            & (s > 1e-6)
            & (normals[edge] @ sp.travel < -1e-6)
            & (u > f.w0 - 0.02)
            & (u < f.w1 + 0.02)
            & (hi > 0)
            & (lo < hc)
        )
        cols = np.nonzero(cand)[0]
        if len(cols) == 0:
            continue
        cross = _crossings(foot[cols], back[cols], room.complete)
        cross[:, f.edge] = False
        cross[np.arange(len(cols)), edge[cols]] = False
        cols = cols[~cross.any(axis=1)]
        if len(cols) == 0:
            continue
        hw = h_wall[:, cols]
        along = np.clip(np.minimum(u[cols] - f.w0, f.w1 - u[cols]) / eps + 0.5, 0, 1).astype(np.float32)
        inside = (
            np.clip((hw - lo[cols].astype(np.float32)) / eps + 0.5, 0, 1)
            * np.clip((hi[cols].astype(np.float32) - hw) / eps + 0.5, 0, 1)
            * along[None]
        )
        wall[:, cols] *= (1.0 + np.float32(sp.gain - 1.0) * inside)[..., None]


def casings(
    room: Room,
    light: HomeLight,
    wall: np.ndarray,
    h_wall: np.ndarray,
    wall_shade: np.ndarray,
    wall_w: np.ndarray,
    edge: np.ndarray,
    cum: np.ndarray,
    hc: float,
) -> None:
    """Paint, in place, a trim ``casing_width`` wide around the doors and openings that have one: both
    sides from the floor and across the top, over the skirting, with a darker line on its outer edge."""
    c = light.casing_width
    colour = light.casing_colour
    for f, has in zip(room.features, light.casing, strict=True):
        if not has:
            continue
        w0, w1 = cum[f.edge] + f.w0, cum[f.edge] + f.w1
        cols = np.nonzero((edge == f.edge) & (wall_w >= w0 - c) & (wall_w <= w1 + c))[0]
        if len(cols) == 0:
            continue
        hw = h_wall[:, cols]
        ww = wall_w[cols][None]
        outer = np.minimum(np.minimum(ww - (w0 - c), (w1 + c) - ww), f.z1 + c - hw)  # depth into the trim
        inside = (ww > w0) & (ww < w1) & (hw < f.z1)
        trim = (outer >= 0) & ~inside & (hw >= 0) & (hw <= hc)
        if not trim.any():
            continue
        shade = wall_shade[:, cols] * np.where(outer < 0.15 * c, np.float32(0.8), np.float32(1.0))
        block = wall[:, cols]
        np.copyto(block, colour * shade[..., None], where=trim[..., None])
        wall[:, cols] = block


def home_exposure(img: np.ndarray, light: HomeLight, rng: np.random.Generator) -> np.ndarray:
    """Per panorama: bring the mean level (windows clipped) to a random target, scale the contrast about
    it, then add the windows' glow (bloom: the excess over 1.2, blurred, wrapping around in longitude)."""
    height, width = img.shape[:2]
    level = float(np.minimum(img[::8, ::8], 1.2).mean())
    gain = np.clip(rng.uniform(*light.brightness) / max(level, 1e-3), 0.4, 2.0)
    contrast = rng.uniform(*light.contrast)
    img = (img - np.float32(level)) * np.float32(contrast * gain) + np.float32(level * gain)
    np.maximum(img, 0.0, out=img)
    small = cv2.resize(img, (width // 4, height // 4), interpolation=cv2.INTER_AREA)
    excess = np.clip(small - np.float32(1.2), 0.0, 1.0)
    sigma = light.bloom_sigma * width / 1024 / 4
    pad = min(int(3 * sigma) + 1, width // 4)
    padded = np.concatenate([excess[:, -pad:], excess, excess[:, :pad]], axis=1)
    glow = cv2.GaussianBlur(padded, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)[:, pad:-pad]
    img += np.float32(light.bloom) * cv2.resize(glow, (width, height), interpolation=cv2.INTER_LINEAR)
    return img
