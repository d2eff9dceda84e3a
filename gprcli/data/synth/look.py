"""A synthetic room's look: its textures, tile sizes, trim and decals (:func:`make_look`), a second
flooring beyond the line between two partial rooms (:func:`second_floor`), and the homes world's light
(:func:`add_home_light`). :mod:`gprcli.data.synth.render` draws a room with its look."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from gprcli.data.synth import textures as tex
from gprcli.data.synth.light import HomeLight, SunPatch, sun_floor_map, wall_frames
from gprcli.data.synth.rooms import Room

TEX = 256  # texture tile size in pixels


@dataclass
class RoomLook:
    """Per-room appearance: textures (mip pyramids), tile sizes (camera heights), light, trim and decals."""

    wall: list[np.ndarray]
    wall_tile: float
    floor: list[np.ndarray]
    floor_tile: float
    floor_angle: float  # radians: floor texture axes in the floor frame
    ceiling: list[np.ndarray]
    ceiling_tile: float
    skirting: np.ndarray  # (3,)
    skirting_height: float  # camera heights; 0 = none
    edge_shade: np.ndarray  # (K,) per wall
    lamp_power: np.ndarray  # (L,)
    lamp_radius: np.ndarray  # (L,)
    ambient: float
    decals: list[np.ndarray | None]  # per room feature
    emissive: list[bool]
    box_textures: list[np.ndarray]
    light: HomeLight | None = None  # the homes world's light and trim (light.py); None: rooms
    second_floor: SecondFloor | None = None  # another flooring beyond the line between two partial rooms


@dataclass
class SecondFloor:
    """A second flooring (carpet in the living room, wood in its dining area): floor points to the left of
    ``line`` (2, 2), from its first point to its second (floor frame), take this texture instead."""

    line: np.ndarray
    floor: list[np.ndarray]
    tile: float
    angle: float


def second_floor(room: Room, rng: np.random.Generator) -> SecondFloor:
    """A random second flooring for ``room``, beyond its cut (the line between its two partial rooms)."""
    if room.cut is None:
        raise ValueError("a second flooring needs a room of two partial rooms")
    image, tile_m = tex.floor_texture(rng, TEX)
    angle = math.radians(room.axis_deg + float(rng.choice([0.0, 90.0])))
    return SecondFloor(np.asarray(room.cut, dtype=np.float64), tex.mip_pyramid(image), tile_m / room.camera_m, angle)


def make_look(room: Room, rng: np.random.Generator, painted_open_doors: float = 0.35) -> RoomLook:
    """Draw a random appearance for ``room`` (textures scaled to the room's camera height).

    ``painted_open_doors``: share of door decals painted as open (a view into a room beyond).
    """
    unit = 1.0 / room.camera_m
    floor_img, floor_tile_m = tex.floor_texture(rng, TEX)
    decals: list[np.ndarray | None] = []
    emissive: list[bool] = []
    for f in room.features:
        wm, hm = (f.w1 - f.w0) * room.camera_m, (f.z1 - f.z0) * room.camera_m
        if f.kind == "door":
            decal, _open = tex.door_decal(rng, wm, hm, painted_open_doors)
        elif f.kind == "window":
            decal = tex.window_decal(rng, wm, hm)
        elif f.kind == "opening":
            decal = tex.opening_decal(rng, wm, hm)
        else:
            decal = tex.picture_decal(rng, wm, hm)
        decals.append(decal)
        emissive.append(f.kind == "window")
    skirting = (
        np.full(3, rng.uniform(0.8, 0.97), np.float32)
        if rng.random() < 0.6
        else tex.WOODS[rng.integers(len(tex.WOODS))] * rng.uniform(0.7, 1.1)
    )
    k = len(room.complete)
    return RoomLook(
        wall=tex.mip_pyramid(tex.wall_texture(rng, TEX)),
        wall_tile=rng.uniform(1.0, 2.5) * unit,
        floor=tex.mip_pyramid(floor_img),
        floor_tile=floor_tile_m * unit,
        floor_angle=math.radians(room.axis_deg + float(rng.choice([0.0, 90.0]))),
        ceiling=tex.mip_pyramid(ceiling := tex.ceiling_texture(rng, TEX)),
        ceiling_tile=rng.uniform(1.0, 2.0) * unit,
        skirting=np.asarray(skirting, np.float32),
        skirting_height=(rng.uniform(0.06, 0.14) * unit) if rng.random() < 0.85 else 0.0,
        edge_shade=rng.uniform(0.72, 1.08, k).astype(np.float32),
        lamp_power=rng.uniform(0.15, 0.5, len(room.lamps)).astype(np.float32),
        lamp_radius=rng.uniform(0.1, 0.25, len(room.lamps)) * unit,
        ambient=float(rng.uniform(0.6, 0.9)),
        decals=decals,
        emissive=emissive,
        box_textures=[_box_texture(rng, b, ceiling) for b in room.boxes],
    )


def _box_texture(rng: np.random.Generator, box, ceiling: np.ndarray) -> np.ndarray:
    """A box's material (:func:`~gprcli.data.synth.textures.box_texture`); a beam or soffit is mostly
    finished like the ceiling it hangs from, else wood."""
    if box.kind == "beam" and rng.random() < 0.75:
        return cv2.resize(ceiling[:64, :64], (64, 64)) * np.float32(rng.uniform(0.9, 1.02))
    return tex.box_texture(rng)


def add_home_light(room: Room, look: RoomLook, rng: np.random.Generator) -> None:
    """Give ``look`` the homes world's light and trim (``look.light``), in place.

    Lower ambient light and light let in by the windows (see :class:`HomeLight`); walls differing more in
    brightness; windows blown out (:func:`~gprcli.data.synth.textures.blown_window_decal`) with a glow;
    in 40% of the rooms with windows a sun patch (elevation 20 to 60 degrees, gain 1.6 to 3.0) through one
    window and, sometimes, the others the sun also enters by; casings 5 to 8 cm wide around most doors
    and some openings, in the skirting's colour or another trim colour, lighter or darker than the wall.
    """
    unit = 1.0 / room.camera_m
    starts, e, normals, _ = wall_frames(room.complete)
    box_ambient = look.ambient
    look.ambient *= float(rng.uniform(0.45, 0.8))
    look.edge_shade = (look.edge_shade * rng.uniform(0.8, 1.15, len(look.edge_shade))).astype(np.float32)
    windows, power, win_idx = [], [], []
    for j, f in enumerate(room.features):
        if f.kind != "window":
            continue
        wm, hm = (f.w1 - f.w0) * room.camera_m, (f.z1 - f.z0) * room.camera_m
        look.decals[j] = tex.blown_window_decal(rng, wm, hm)
        centre = starts[f.edge] + e[f.edge] * (f.w0 + f.w1) / 2
        n = normals[f.edge]
        windows.append([centre[0], centre[1], (f.z0 + f.z1) / 2, n[0], n[1], (f.w1 - f.w0) * (f.z1 - f.z0)])
        power.append(rng.uniform(0.8, 2.0))
        win_idx.append(j)
    sun: list[SunPatch] = []
    if win_idx and rng.random() < 0.4:
        first = win_idx[int(rng.integers(len(win_idx)))]
        n = normals[room.features[first].edge]
        az = math.radians(rng.uniform(-60.0, 60.0))
        travel = np.array(
            [n[0] * math.cos(az) - n[1] * math.sin(az), n[0] * math.sin(az) + n[1] * math.cos(az)]
        )
        tan_el = math.tan(math.radians(rng.uniform(20.0, 60.0)))
        gain = float(rng.uniform(1.6, 3.0))
        for j in win_idx:
            through = float(travel @ normals[room.features[j].edge]) > 0.2  # the sun enters by this window
            if j == first or (through and rng.random() < 0.6):
                sun.append(
                    SunPatch(j, travel, tan_el, float(np.clip(gain * rng.uniform(0.9, 1.1), 1.6, 3.0)))
                )
    sun_res = 128.0
    sun_map, sun_origin = sun_floor_map(room, sun, sun_res)
    if rng.random() < 0.6:
        casing_colour = look.skirting
    elif rng.random() < 0.5:
        casing_colour = np.full(3, rng.uniform(0.9, 0.98), np.float32)
    else:
        casing_colour = tex.WOODS[rng.integers(len(tex.WOODS))] * rng.uniform(0.7, 1.1)
    wall_mean = look.wall[-1].mean(axis=(0, 1))
    if abs(float(np.mean(casing_colour) - np.mean(wall_mean))) < 0.06:  # keep it visible on the wall
        casing_colour = wall_mean * (0.8 if np.mean(wall_mean) > 0.6 else 1.2)
    casing = [
        (f.kind == "door" and rng.random() < 0.9) or (f.kind == "opening" and rng.random() < 0.35)
        for f in room.features
    ]
    look.light = HomeLight(
        windows=np.asarray(windows, np.float64).reshape(-1, 6),
        window_power=np.asarray(power, np.float64),
        corner_dark=float(rng.uniform(0.1, 0.3)),
        corner_width=float(rng.uniform(0.2, 0.6) * unit),
        sun=sun,
        sun_map=sun_map,
        sun_origin=sun_origin,
        sun_res=sun_res,
        casing=casing,
        casing_colour=np.clip(np.asarray(casing_colour, np.float32), 0.0, 1.0),
        casing_width=float(rng.uniform(0.05, 0.08) * unit),
        bloom=float(rng.uniform(0.1, 0.3)),
        bloom_sigma=float(rng.uniform(10.0, 24.0)),
        brightness=(0.22, 0.55),
        contrast=(0.75, 1.4),
        box_ambient=float(box_ambient),
    )
