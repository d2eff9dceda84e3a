"""Vectorised equirectangular renderer for synthetic rooms (:mod:`gprcli.data.synth.rooms`).

Per column a ray is cast in the floor plane against the complete room polygon (wall distance, wall index,
position along the wall); per row the latitude decides floor / wall / ceiling. Texture coordinates are
world positions (floor, ceiling: floor-frame (x, y); walls: distance along the polygon outline and height)
so that all panoramas of a room see the same surfaces. Furniture boxes are ray-box tests per column.
All pixel/ray conventions come from :mod:`gprcli.geometry.equirect`.

The homes world adds, per room, a :class:`~gprcli.data.synth.light.HomeLight`
(:func:`~gprcli.data.synth.look.add_home_light`, :mod:`gprcli.data.synth.light`): light from the
windows, sun patches on the floor and walls, blown-out windows with a glow, casings around doors, and a
wider per-panorama spread of level and contrast. Rooms without one (the rooms world) render as before,
with the same random stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from gprcli.data.synth.light import casings, home_exposure, sun_on_walls, window_light
from gprcli.data.synth.look import TEX, RoomLook, SecondFloor
from gprcli.data.synth.rooms import Room
from gprcli.geometry.equirect import column_to_u, row_to_v, u_to_lon, v_to_lat
from gprcli.geometry.polygon import polygon_edges


def cast_walls(
    origin: np.ndarray, directions: np.ndarray, polygon: np.ndarray, t_min: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First wall hit of each ray: (distance (N,), wall index (N,), fraction along that wall (N,)).

    ``origin`` (2,), ``directions`` (N, 2) unit vectors, ``polygon`` (K, 2) in one frame; a ray that hits
    nothing gets distance inf (index 0, fraction 0). ``t_min`` (N,), optional: only hits farther than
    ``t_min + 1e-6`` along each ray count (a ray continued through a doorway at distance ``t_min``).
    """
    starts, vectors = polygon_edges(polygon)
    d = directions[:, None, :]
    rel = (starts - origin)[None]
    denom = d[..., 0] * vectors[None, :, 1] - d[..., 1] * vectors[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rel[..., 0] * vectors[None, :, 1] - rel[..., 1] * vectors[None, :, 0]) / denom
        s = (rel[..., 0] * d[..., 1] - rel[..., 1] * d[..., 0]) / denom
    near = 1e-9 if t_min is None else np.asarray(t_min, np.float64)[:, None] + 1e-6
    ok = (np.abs(denom) > 1e-12) & (t > near) & (s >= -1e-9) & (s <= 1 + 1e-9)
    t = np.where(ok, t, np.inf)
    k = np.argmin(t, axis=1)
    n = np.arange(len(directions))
    dist = t[n, k]
    frac = np.where(np.isfinite(dist), np.clip(s[n, k], 0.0, 1.0), 0.0)
    return dist, k, frac


def _sample(pyramid: list[np.ndarray], mx: np.ndarray, my: np.ndarray, level: int) -> np.ndarray:
    """Bilinear, wrapping lookup of texture level ``level`` at level-0 pixel coordinates (mx, my)."""
    level = int(min(max(level, 0), len(pyramid) - 1))
    scale = np.float32(0.5**level)
    return cv2.remap(
        pyramid[level],
        (mx + 0.5) * scale - 0.5,
        (my + 0.5) * scale - 0.5,
        interpolation=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_WRAP,
    )


def _sample_by_rows(
    pyramid: list[np.ndarray], mx: np.ndarray, my: np.ndarray, levels: np.ndarray
) -> np.ndarray:
    """Like :func:`_sample` with a mip level per row; runs of equal levels are sampled as one block."""
    out = np.empty(mx.shape + (3,), np.float32)
    change = np.nonzero(np.diff(levels))[0] + 1
    bounds = np.concatenate([[0], change, [len(levels)]])
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        out[a:b] = _sample(pyramid, mx[a:b], my[a:b], int(levels[a]))
    return out


def _lamp_light(
    gx: np.ndarray, gy: np.ndarray, lamps: np.ndarray, power: np.ndarray, height: float
) -> np.ndarray:
    """Sum over lamps of power * h^3 / (h^2 + rho^2)^1.5: a point light's falloff on a horizontal plane."""
    acc = np.zeros(np.broadcast_shapes(gx.shape, gy.shape), np.float32)
    h2 = np.float32(height * height)
    for (lx, ly), p in zip(lamps, power, strict=True):
        rho2 = (gx - np.float32(lx)) ** 2 + (gy - np.float32(ly)) ** 2
        acc += np.float32(p) * (h2 / (h2 + rho2)) ** 1.5
    return acc


def _lowres(fn, rows: np.ndarray, cols: np.ndarray, factor: int = 4) -> np.ndarray:
    """Evaluate a smooth field fn(rows (h,), cols (w,)) -> (h, w) on a coarse grid; upsample bilinearly."""
    n_r, n_c = len(rows), len(cols)
    rs = rows[::factor] if n_r > factor else rows
    cs = cols[::factor]
    coarse = np.ascontiguousarray(fn(rs, cs).astype(np.float32))
    return cv2.resize(coarse, (n_c, n_r), interpolation=cv2.INTER_LINEAR)


@dataclass
class Portal:
    """An open door or opening of a room, seen through: feature index in the room, and the space behind.

    ``room`` is the adjoining space (its own polygon, walls, floor and ceiling, same floor frame and units),
    ``feature`` its matching door/opening on the shared wall (the far face of the wall, ``thickness``
    camera heights away), ``portals`` the adjoining space's own open doors (followed to a fixed depth) and
    ``jamb`` the colour of the wall's cut faces seen inside the doorway.
    """

    feature: int
    room: Room
    look: RoomLook
    far_feature: int
    jamb: np.ndarray
    portals: list[Portal]


def render_panorama(
    room: Room,
    look: RoomLook,
    index: int,
    size: tuple[int, int],
    rng: np.random.Generator,
    portals: list[Portal] | None = None,
) -> np.ndarray:
    """Render camera ``index`` of ``room``: (H, W, 3) uint8 BGR (OpenCV order), H = size[1], W = size[0].

    ``portals``: the room's open doors and openings; a ray through one (below its top) continues into
    the space behind and renders what it hits there. None or empty: every feature is a painted decal.
    """
    width, height = size
    t = room.cameras[index]
    yaw = math.radians(float(room.yaws_deg[index]))
    lon = u_to_lon(column_to_u(np.arange(width), width))
    lat = v_to_lat(row_to_v(np.arange(height), height))
    tan_lat = np.tan(lat).astype(np.float32)
    # Camera ray (X, Z) = (sin lon, cos lon) is ZInD-local (x, y) = (-sin lon, cos lon); Rot(yaw) -> floor.
    lx, ly = -np.sin(lon), np.cos(lon)
    c, s = math.cos(yaw), math.sin(yaw)
    dirs = np.stack([c * lx - s * ly, s * lx + c * ly], -1)
    dist, edge, frac = cast_walls(t, dirs, room.complete)
    dist = np.where(np.isfinite(dist), dist, 1e3)
    out = _surfaces(room, look, t, dirs, dist, edge, frac, lat, tan_lat, width)
    if portals:
        _see_through(out, room, portals, t, dirs, dist, edge, frac, lat, tan_lat, width, depth=0)

    # ---- furniture boxes
    box_depth = np.full((height, width), np.inf, np.float32)
    for bx, btex in zip(room.boxes, look.box_textures, strict=True):
        _render_box(out, box_depth, bx, btex, t, dirs, dist, tan_lat, look)

    # ---- camera effects (the homes world: first its per-panorama level, contrast and the windows' glow)
    if look.light is not None:
        out = home_exposure(out, look.light, rng)
    return _camera_effects(out, lat, lon, rng)


MAX_PORTAL_DEPTH = 2  # doorways followed from the camera's room (a door seen through a door is followed)


def _outline_position(polygon: np.ndarray, edge: np.ndarray, frac: np.ndarray) -> np.ndarray:
    """Distance along the polygon outline (from vertex 0) of the points (edge, fraction), (N,)."""
    _, vectors = polygon_edges(polygon)
    lengths = np.linalg.norm(vectors, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    return cum[edge] + frac * lengths[edge]


def _see_through(
    out: np.ndarray,
    room: Room,
    portals: list[Portal],
    t: np.ndarray,
    dirs: np.ndarray,
    dist: np.ndarray,
    edge: np.ndarray,
    frac: np.ndarray,
    lat: np.ndarray,
    tan_lat: np.ndarray,
    width: int,
    depth: int,
) -> None:
    """Replace, in place, the doorway pixels of ``out`` (H, N, 3) by the spaces behind the portals.

    ``dirs`` (N, 2), ``dist``/``edge``/``frac`` (N,): the columns' rays and their hits on ``room``'s walls.
    A pixel is in the doorway where the wall height it sees lies within the door's [z0, z1] and its column
    hits the door's span; it sees the wall's cut face (``jamb``) unless the ray also passes the far face's
    opening, and then the adjoining space (its walls, floor, ceiling, boxes and, up to
    ``MAX_PORTAL_DEPTH``, its own open doors).
    """
    pos = _outline_position(room.complete, edge, frac)
    _, vectors = polygon_edges(room.complete)
    lengths = np.linalg.norm(vectors, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    for p in portals:
        f = room.features[p.feature]
        cols = np.nonzero((edge == f.edge) & (pos >= cum[f.edge] + f.w0) & (pos <= cum[f.edge] + f.w1))[0]
        if len(cols) == 0:
            continue
        d_near = dist[cols]
        h_near = d_near[None, :].astype(np.float32) * tan_lat[:, None] + np.float32(1.0)
        door = (h_near >= f.z0) & (h_near <= f.z1)
        if not door.any():
            continue
        # through the wall: the far face is the adjoining space's first wall hit beyond this one
        far = p.room.features[p.far_feature]
        d_far, e_far, fr_far = cast_walls(t, dirs[cols], p.room.complete, t_min=d_near)
        far_pos = _outline_position(p.room.complete, e_far, fr_far)
        f_cum = _outline_position(p.room.complete, np.array([far.edge]), np.zeros(1))[0]
        clear = (
            np.isfinite(d_far)
            & (e_far == far.edge)
            & (far_pos >= f_cum + far.w0)
            & (far_pos <= f_cum + far.w1)
        )
        h_far = np.where(clear, d_far, 0.0)[None, :].astype(np.float32) * tan_lat[:, None] + np.float32(1.0)
        # a doorway from the floor (or up to the ceiling) shows the floor (ceiling) running through it
        low = (h_far >= far.z0) | (far.z0 <= 1e-9)
        high = (h_far <= far.z1) | (far.z1 >= min(room.ceiling, p.room.ceiling) - 1e-9)
        through = door & clear[None, :] & low & high
        block = out[:, cols]
        jamb = door & ~through
        if jamb.any():
            np.copyto(
                block, (p.jamb * np.float32(0.85 * p.look.ambient)).astype(np.float32), where=jamb[..., None]
            )
        sub = np.nonzero(through.any(axis=0))[0]
        if len(sub):
            sc = cols[sub]
            d2, e2, f2 = cast_walls(t, dirs[sc], p.room.complete, t_min=d_far[sub])
            d2 = np.where(np.isfinite(d2), d2, 1e3)
            img = _surfaces(p.room, p.look, t, dirs[sc], d2, e2, f2, lat, tan_lat, width)
            if depth + 1 < MAX_PORTAL_DEPTH and p.portals:
                _see_through(
                    img, p.room, p.portals, t, dirs[sc], d2, e2, f2, lat, tan_lat, width, depth=depth + 1
                )
            box_depth = np.full(img.shape[:2], np.inf, np.float32)
            for bx, btex in zip(p.room.boxes, p.look.box_textures, strict=True):
                _render_box(img, box_depth, bx, btex, t, dirs[sc], d2, tan_lat, p.look)
            part = block[:, sub]
            np.copyto(part, img, where=through[:, sub, None])
            block[:, sub] = part
        out[:, cols] = block


def _surfaces(
    room: Room,
    look: RoomLook,
    t: np.ndarray,
    dirs: np.ndarray,
    dist: np.ndarray,
    edge: np.ndarray,
    frac: np.ndarray,
    lat: np.ndarray,
    tan_lat: np.ndarray,
    width: int,
) -> np.ndarray:
    """Walls (with decals), floor and ceiling of ``room`` seen along N column rays: (H, N, 3) float32 RGB.

    ``t`` (2,) camera position, ``dirs`` (N, 2) floor-frame directions, ``dist``/``edge``/``frac`` (N,)
    the rays' wall hits (finite), ``lat``/``tan_lat`` (H,) row latitudes, ``width`` the panorama width
    (for the angular size of a column).
    """
    height = len(lat)
    hc = float(room.ceiling)
    _, vectors = polygon_edges(room.complete)
    lengths = np.linalg.norm(vectors, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    wall_w = (cum[edge] + frac * lengths[edge]).astype(np.float32)  # (W,) position along the outline
    along = frac * lengths[edge]
    corner_dist = np.minimum(along, lengths[edge] - along)
    normals = np.stack([-vectors[:, 1], vectors[:, 0]], -1) / lengths[:, None]
    incidence = np.abs(np.sum(dirs * normals[edge], -1))
    d32 = dist.astype(np.float32)

    # Per column: rows [0, n_ceil) see the ceiling, rows [first_floor, H) the floor, the rest the wall.
    row_ids = np.arange(height)
    col_ids = np.arange(len(dirs))
    n_ceil = np.searchsorted(-tan_lat, -np.float32(hc - 1.0) / d32, side="left")
    first_floor = np.searchsorted(-tan_lat, np.float32(1.0) / d32, side="right")
    wb0, wb1 = int(n_ceil.min()), int(first_floor.max())
    cb, fb = int(n_ceil.max()), int(first_floor.min())
    out = np.empty((height, len(dirs), 3), np.float32)

    # ---- walls, on the band of rows where any column sees a wall
    wrows = row_ids[wb0:wb1]
    h_wall = d32[None, :] * tan_lat[wrows, None] + np.float32(1.0)  # height above the floor
    scale_w = np.float32(TEX / look.wall_tile)
    mx = np.broadcast_to(wall_w[None, :] * scale_w, h_wall.shape)
    my = (np.float32(hc) - h_wall) * scale_w
    # One mip level for the whole wall band (walls are low-contrast; the camera blur hides the rest).
    footprint = dist * (2 * math.pi / width) * scale_w / np.maximum(incidence, 0.25)
    level = int(
        np.clip(np.floor(np.log2(max(float(np.percentile(footprint, 30)), 1e-6))), 0, len(look.wall) - 1)
    )
    wall = _sample(look.wall, np.ascontiguousarray(mx), my, level)
    foot_x = (t[0] + dirs[:, 0] * dist).astype(np.float32)
    foot_y = (t[1] + dirs[:, 1] * dist).astype(np.float32)
    col_shade = (
        look.edge_shade[edge]
        * (look.ambient + 1.4 * _lamp_light(foot_x, foot_y, room.lamps, look.lamp_power, hc * 0.7))
        * (1.0 - 0.18 * np.exp(-corner_dist / 0.12))
    ).astype(np.float32)
    light = look.light
    if light is not None:  # homes: darker corners, and the windows' light on the walls (below)
        corner = (1.0 - light.corner_dark * np.exp(-corner_dist / light.corner_width)).astype(np.float32)
        col_shade = col_shade * corner
        col_window = look.edge_shade[edge] * corner * (1.0 - 0.18 * np.exp(-corner_dist / 0.12))
        col_normal = normals[edge]

    def wall_field(rs: np.ndarray, cs: np.ndarray) -> np.ndarray:
        h = d32[None, cs] * tan_lat[rs, None] + 1.0
        ao = 1.0 - 0.22 * np.exp(-np.clip(h, 0, 10) / 0.1) - 0.15 * np.exp(-np.clip(hc - h, 0, 10) / 0.1)
        if light is not None:
            lit = window_light(
                foot_x[None, cs], foot_y[None, cs], h, (col_normal[cs, 0], col_normal[cs, 1], 0.0), light
            )
            return (col_shade[None, cs] + col_window[None, cs] * lit) * ao
        return col_shade[None, cs] * ao

    wall_shade = _lowres(wall_field, wrows, col_ids)
    if look.skirting_height > 0:
        skirt = h_wall < np.float32(look.skirting_height)
        np.copyto(wall, look.skirting, where=skirt[..., None])
        top_line = skirt & (h_wall > np.float32(look.skirting_height * 0.85))
        np.multiply(wall, np.float32(0.85), out=wall, where=top_line[..., None])
    wall *= wall_shade[..., None]
    if light is not None:
        if light.sun:
            foot = np.stack([foot_x, foot_y], -1).astype(np.float64)
            sun_on_walls(room, light, wall, h_wall, foot, edge, hc)
        casings(room, light, wall, h_wall, wall_shade, wall_w, edge, cum, hc)

    # ---- wall features (decals), per feature only on the columns it covers
    for f, decal, emissive in zip(room.features, look.decals, look.emissive, strict=True):
        w0 = cum[f.edge] + f.w0
        w1 = cum[f.edge] + f.w1
        cols = np.nonzero((edge == f.edge) & (wall_w >= w0) & (wall_w <= w1))[0]
        if len(cols) == 0 or decal is None:
            continue
        hw = h_wall[:, cols]
        inside = (hw >= f.z0) & (hw <= f.z1) & (hw <= hc) & (hw >= 0)
        if not inside.any():
            continue
        dh, dw = decal.shape[:2]
        ax = np.broadcast_to(((wall_w[cols] - w0) / (w1 - w0) * (dw - 1)).astype(np.float32)[None], hw.shape)
        ay = ((np.float32(f.z1) - hw) / np.float32(f.z1 - f.z0) * np.float32(dh - 1)).astype(np.float32)
        colour = cv2.remap(
            decal, np.ascontiguousarray(ax), ay, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        if not emissive:
            colour = colour * wall_shade[:, cols, None]
        block = wall[:, cols]
        np.copyto(block, colour, where=inside[..., None])
        wall[:, cols] = block

    # ---- floor (rows fb..H) and ceiling (rows 0..cb)
    d_lat = math.pi / height
    for rows, plane, pyr, tile, ang in (
        (row_ids[fb:], -1.0, look.floor, look.floor_tile, look.floor_angle),
        (row_ids[:cb], hc - 1.0, look.ceiling, look.ceiling_tile, 0.0),
    ):
        if len(rows) == 0:
            continue
        tl = tan_lat[rows].astype(np.float64)
        with np.errstate(divide="ignore"):
            r = np.clip(np.where(np.abs(tl) > 1e-6, plane / tl, 1e3), 0.0, 1e3)
        ca, sa = math.cos(ang), math.sin(ang)
        sc = TEX / tile
        rot = np.array([[ca, sa], [-sa, ca]]) * sc  # floor frame -> texture pixels
        tt = rot @ t
        dd = (dirs @ rot.T).astype(np.float32)
        r32 = r.astype(np.float32)
        fx = np.float32(tt[0]) + r32[:, None] * dd[None, :, 0]
        fy = np.float32(tt[1]) + r32[:, None] * dd[None, :, 1]
        abs_lat = np.abs(lat[rows])
        foot = np.sqrt(
            r * (2 * math.pi / width) * abs(plane) * d_lat / np.maximum(np.sin(abs_lat) ** 2, 1e-6)
        )
        levels = np.clip(np.floor(np.log2(np.maximum(foot * sc, 1e-6))), 0, len(pyr) - 1).astype(int)
        colour = _sample_by_rows(pyr, fx, fy, levels)
        floor = plane < 0
        if floor and look.second_floor is not None:
            colour = _second_floor(colour, look.second_floor, t, dirs, r, foot)

        def field(rs: np.ndarray, cs: np.ndarray, r=r, floor=floor) -> np.ndarray:
            gx = t[0] + r[rs, None] * dirs[None, cs, 0]
            gy = t[1] + r[rs, None] * dirs[None, cs, 1]
            gap = np.maximum(dist[None, cs] - r[rs, None], 0.0)
            if light is not None:  # homes: the windows' light, a wider darkening towards the walls
                z = 0.0 if floor else hc
                lit = window_light(gx, gy, np.float64(z), (0.0, 0.0, 1.0 if floor else -1.0), light)
                near = 1.0 - light.corner_dark * np.exp(-gap / light.corner_width)
                if floor:
                    return (
                        (look.ambient + _lamp_light(gx, gy, room.lamps, look.lamp_power, hc) + lit)
                        * (1.0 - 0.25 * np.exp(-gap / 0.1))
                        * near
                    )
                return (
                    (look.ambient * 0.95 + 0.6 * _lamp_light(gx, gy, room.lamps, look.lamp_power, 0.6) + lit)
                    * (1.0 - 0.15 * np.exp(-gap / 0.1))
                    * near
                )
            if floor:  # lamps, soft darkening near the walls
                return (look.ambient + _lamp_light(gx, gy, room.lamps, look.lamp_power, hc)) * (
                    1.0 - 0.25 * np.exp(-gap / 0.1)
                )
            return (look.ambient * 0.95 + 0.6 * _lamp_light(gx, gy, room.lamps, look.lamp_power, 0.6)) * (
                1.0 - 0.15 * np.exp(-gap / 0.1)
            )

        colour *= _lowres(field, np.arange(len(rows)), col_ids)[..., None]
        if floor and light is not None and light.sun_map is not None:
            # sun patches: the floor map sampled at each pixel's floor point (sharp: full resolution)
            res = np.float32(light.sun_res)
            d32s = dirs.astype(np.float32)
            mh, mw = light.sun_map.shape
            sx = (np.float32(t[0] - light.sun_origin[0]) + r32[:, None] * d32s[None, :, 0]) * res
            sy = (np.float32(t[1] - light.sun_origin[1]) + r32[:, None] * d32s[None, :, 1]) * res
            np.clip(sx, -4, mw + 4, out=sx)  # remap's fixed-point coordinates must stay small
            np.clip(sy, -4, mh + 4, out=sy)
            patch = cv2.remap(
                light.sun_map, sx, sy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
            )
            colour *= (1.0 + patch)[..., None]
        if not floor:
            # lamp discs and vents: only on the rows whose ceiling distance can reach them
            lamps_tex = room.lamps @ rot.T
            cam_tex = rot @ t
            r_tex = r * sc
            half_v = 0.12 / room.camera_m * sc
            spots = [(p, rad, True) for p, rad in zip(lamps_tex, look.lamp_radius * sc, strict=True)]
            spots += [(p, half_v * 1.5, False) for p in room.vents @ rot.T]
            for (px, py), rad, is_lamp in spots:
                rho = math.hypot(px - cam_tex[0], py - cam_tex[1])
                sel = np.nonzero((r_tex > rho - 1.3 * rad) & (r_tex < rho + 1.3 * rad))[0]
                if len(sel) == 0:
                    continue
                a, b = int(sel.min()), int(sel.max()) + 1
                ex, ey = fx[a:b] - np.float32(px), fy[a:b] - np.float32(py)
                blk = colour[a:b]
                if is_lamp:
                    rho2 = ex * ex + ey * ey
                    np.copyto(blk, np.float32(0.8), where=(rho2 < (rad * 1.25) ** 2)[..., None])
                    np.copyto(blk, np.float32(2.5), where=(rho2 < rad * rad)[..., None])
                else:
                    hv = np.float32(half_v)
                    vent = (np.abs(ex) < hv) & (np.abs(ey) < hv)
                    slat = vent & ((ex.astype(np.int32) % 6) < 3)
                    np.multiply(blk, np.float32(0.75), out=blk, where=vent[..., None])
                    np.multiply(blk, np.float32(0.8), out=blk, where=slat[..., None])
        out[rows] = colour
    wall_mask = (wrows[:, None] >= n_ceil[None, :]) & (wrows[:, None] < first_floor[None, :])
    np.copyto(out[wb0:wb1], wall, where=wall_mask[..., None])
    return out


def _second_floor(colour: np.ndarray, second: SecondFloor, t: np.ndarray, dirs: np.ndarray, r: np.ndarray,
                  foot: np.ndarray) -> np.ndarray:
    """``colour`` (rows, N, 3) of the floor with the second flooring's texture where the floor points (at
    distance ``r`` (rows,) along the column directions ``dirs`` (N, 2) from ``t``) lie to the left of its
    line; ``foot`` (rows,) is the pixels' footprint on the floor (camera heights), for the mip level."""
    p, q = second.line
    gx = t[0] + r[:, None] * dirs[None, :, 0]
    gy = t[1] + r[:, None] * dirs[None, :, 1]
    left = (q[0] - p[0]) * (gy - p[1]) - (q[1] - p[1]) * (gx - p[0]) > 0
    if not left.any():
        return colour
    ca, sa = math.cos(second.angle), math.sin(second.angle)
    sc = TEX / second.tile
    rot = np.array([[ca, sa], [-sa, ca]]) * sc
    tt = rot @ t
    dd = (dirs @ rot.T).astype(np.float32)
    r32 = r.astype(np.float32)
    fx = np.float32(tt[0]) + r32[:, None] * dd[None, :, 0]
    fy = np.float32(tt[1]) + r32[:, None] * dd[None, :, 1]
    levels = np.clip(np.floor(np.log2(np.maximum(foot * sc, 1e-6))), 0, len(second.floor) - 1).astype(int)
    return np.where(left[..., None], _sample_by_rows(second.floor, fx, fy, levels), colour)


def _render_box(
    out: np.ndarray,
    box_depth: np.ndarray,
    bx,
    btex: np.ndarray,
    t: np.ndarray,
    dirs: np.ndarray,
    wall_dist: np.ndarray,
    tan_lat: np.ndarray,
    look: RoomLook,
) -> None:
    """Ray-box test per column (slabs in the box's frame), then per pixel side/top hits, in place."""
    e1 = bx.axis
    e2 = np.array([-e1[1], e1[0]])
    rel = t - bx.centre
    o = np.array([rel @ e1, rel @ e2])
    d = np.stack([dirs @ e1, dirs @ e2], -1)
    half = np.array([bx.half_length, bx.half_depth])
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - o) / d
        t2 = (half - o) / d
    tmin = np.minimum(t1, t2)
    tmax = np.maximum(t1, t2)
    tin = np.nanmax(tmin, axis=1)
    tout = np.nanmin(tmax, axis=1)
    face = np.argmax(tmin, axis=1)  # 0: an end face (normal e1), 1: a long face (normal e2)
    cols = np.nonzero((tin < tout) & (tin > 0) & (tin < wall_dist))[0]
    if len(cols) == 0:
        return
    tin_c = tin[cols].astype(np.float32)
    tout_c = tout[cols].astype(np.float32)
    y_in = tin_c[None, :] * tan_lat[:, None]
    top_y = np.float32(bx.height - 1.0)
    bottom_y = np.float32(bx.bottom - 1.0)
    side = (y_in >= bottom_y) & (y_in <= top_y)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_top = top_y / tan_lat[:, None]
    top = (y_in > top_y) & (t_top >= tin_c[None]) & (t_top <= tout_c[None]) & (tan_lat[:, None] < 0)
    if bx.bottom > 0.0:  # a hanging box's underside, seen from below (it shades like a top)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_bottom = bottom_y / tan_lat[:, None]
        top = top | ((y_in < bottom_y) & (t_bottom >= tin_c[None]) & (t_bottom <= tout_c[None])
                     & (tan_lat[:, None] > 0))
        t_top = np.where(tan_lat[:, None] > 0, t_bottom, t_top)
    depth = np.where(side, tin_c[None], np.where(top, t_top, np.inf)).astype(np.float32)
    hit = (side | top) & (depth < box_depth[:, cols])
    if not hit.any():
        return
    # texture coordinates: side faces (along the face, height); top (the two box axes)
    hit_pt = t[None] + dirs[cols] * tin[cols, None]
    along = np.where(face[cols] == 0, (hit_pt - bx.centre) @ e2, (hit_pt - bx.centre) @ e1).astype(np.float32)
    size_px = btex.shape[0] / 0.8  # texture pixels per camera height
    mx = np.broadcast_to(along[None] * np.float32(size_px), hit.shape)
    my = np.where(side, (top_y - y_in) * np.float32(size_px), 0).astype(np.float32)
    colour = cv2.remap(btex, np.ascontiguousarray(mx), my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    face_shade = np.where(face[cols] == 0, 0.75, 0.92).astype(np.float32)
    ambient = look.ambient if look.light is None else look.light.box_ambient
    shade = np.where(top, np.float32(1.08), face_shade[None]) * np.float32(ambient + 0.15)
    shade = shade * np.where(side, 1.0 - 0.3 * np.exp(-np.clip(y_in + 1.0, 0, 10) / 0.06), 1.0).astype(
        np.float32
    )
    colour *= shade[..., None]
    block = out[:, cols]
    block[hit] = colour[hit]
    out[:, cols] = block
    bd = box_depth[:, cols]
    bd[hit] = depth[hit]
    box_depth[:, cols] = bd


def _camera_effects(
    img: np.ndarray, lat: np.ndarray, lon: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Blur, exposure, white balance, tone curve, tripod blob at the nadir, sensor noise -> uint8 BGR."""
    height, width = img.shape[:2]
    sigma = rng.uniform(0.3, 1.1) * width / 1024
    img = cv2.GaussianBlur(img, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)
    # Exposure and a warm-biased white balance, then quantise linear values [0, 2] to 8 bits; the tone
    # curve (soft shoulder, random gamma) is applied at the end as a LUT, so values above ~1.3 blow out.
    exposure = rng.uniform(0.75, 1.2)
    wb = 1.0 + np.array([rng.uniform(-0.03, 0.12), rng.uniform(-0.03, 0.05), rng.uniform(-0.12, 0.03)])
    disp = img * (wb * exposure * 127.5).astype(np.float32)
    shoulder = rng.uniform(1.5, 3.0)
    gamma = rng.uniform(0.95, 1.35)
    x = np.arange(256) / 127.5
    curve = (1.0 - np.exp(-shoulder * x)) / (1.0 - np.exp(-shoulder * 1.3))
    lut = np.clip(255.0 * np.clip(curve, 0, 1) ** gamma + 0.5, 0, 255).astype(np.uint8)
    # tripod: a dark blob around the nadir with a wavy outline
    rows0 = int(height * 0.88)
    edge = (
        -math.pi / 2
        + rng.uniform(0.09, 0.17)
        + 0.03 * np.sin(lon * int(rng.integers(2, 5)) + rng.uniform(0, 2 * math.pi))
    )
    alpha = (1.0 / (1.0 + np.exp((lat[rows0:, None] - edge[None, :]) / 0.01))).astype(np.float32)[..., None]
    dark = np.float32(127.5 * rng.uniform(0.02, 0.08))
    disp[rows0:] = disp[rows0:] * (1 - alpha) + dark * alpha
    # sensor noise: slightly correlated (half resolution), luminance
    noise = rng.standard_normal((height // 2, width // 2), dtype=np.float32)
    noise = cv2.resize(noise, (width, height), interpolation=cv2.INTER_LINEAR)
    disp += (noise * np.float32(127.5 * rng.uniform(0.004, 0.025)))[..., None]
    np.clip(disp, 0.0, 255.0, out=disp)
    return cv2.LUT(cv2.cvtColor(disp.astype(np.uint8), cv2.COLOR_RGB2BGR), lut)
