"""Domain-randomised synthetic panoramas written as ZInD tours (``gpr synth``).

Two worlds. "rooms" (the default, what the shipped weights were trained on): each tour holds one complete
room (one or two partial rooms joined by an opening) with 2 to 5 panoramas, doors and openings painted
on its walls. "homes" (:mod:`gprcli.data.synth.homes`): a main room and the closets, hallways and rooms
behind its doors and openings, rendered see-through, several of them complete rooms with cameras.
Both are annotated exactly like the Zillow Indoor Dataset: ``<tour_id>/zind_data.json`` and ``<tour_id>/panos/*.jpg``.
Floor coordinates are in camera heights (``floor_plan_transformation.scale`` = 1), so
``scale_meters_per_coordinate`` is the camera height in metres. Doors, windows and openings are ZInD's flat
lists of triples: two end points and [bottom z, top z] relative to the camera.

Determinism: tour ``i`` of seed ``s`` draws everything from ``numpy.random.default_rng([s, i])`` and JPEGs
are encoded by OpenCV at a quality drawn from that generator, so the same seed gives the same bytes
whatever the number of workers.
"""

from __future__ import annotations

import hashlib
import json
import logging
import multiprocessing
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from gprcli.atomic import write_bytes, write_text
from gprcli.data.synth.homes import Home, random_home
from gprcli.data.synth.look import RoomLook, add_home_light, make_look, second_floor
from gprcli.data.synth.merge import merged_room, opening_groups
from gprcli.data.synth.render import Portal, render_panorama
from gprcli.data.synth.rooms import pano_annotations, random_room
from gprcli.data.synth.textures import leaf_texture
from gprcli.errors import InputError

logger = logging.getLogger(__name__)


def tour_id(seed: int, index: int) -> str:
    """The folder name of tour ``index`` of ``seed``: ``s{seed}_{index:05d}``."""
    return f"s{seed}_{index:05d}"


WORLDS = ("rooms", "homes")
DEFAULT_WORLD = "rooms"
SECOND_FLOOR_CHANCE = 0.5  # homes: a room of two partial rooms has another flooring beyond the line between them


def _encode(bgr: np.ndarray, rng: np.random.Generator, path: str) -> bytes:
    quality = int(rng.integers(75, 96))
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:  # pragma: no cover - OpenCV always encodes a uint8 image
        raise RuntimeError(f"JPEG encoding failed for {path}")
    return buf.tobytes()


def render_tour(
    seed: int, index: int, size: tuple[int, int] = (1024, 512), world: str = DEFAULT_WORLD
) -> tuple[dict, dict[str, bytes]]:
    """Generate one tour in memory: (zind_data dict, {relative image path: JPEG bytes}).

    ``world``: "rooms" (one room per tour, doors painted on the walls) or "homes" (a main room and the
    spaces behind its doors and openings, seen through them; see :mod:`gprcli.data.synth.homes`).
    """
    if world == "homes":
        return render_home_tour(seed, index, size)
    if world != "rooms":
        raise InputError(f"--world must be one of {', '.join(WORLDS)}, got {world!r}")
    rng = np.random.default_rng([seed, index])
    room = random_room(rng)
    look = make_look(room, rng)
    paths = [
        f"panos/floor_01_partial_room_{int(k) + 1:02d}_pano_{i + 1}.jpg"
        for i, k in enumerate(room.camera_partial)
    ]
    images: dict[str, bytes] = {}
    for i, path in enumerate(paths):
        bgr = render_panorama(room, look, i, size, rng)
        quality = int(rng.integers(75, 96))
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])
        if not ok:  # pragma: no cover - OpenCV always encodes a uint8 image
            raise RuntimeError(f"JPEG encoding failed for {path}")
        images[path] = buf.tobytes()
    merger = pano_annotations(room, paths)
    for partial in merger["complete_room_01"].values():
        for pano in partial.values():
            pano["checksum"] = hashlib.md5(images[pano["image_path"]]).hexdigest()
    data = {
        "scale_meters_per_coordinate": {"floor_01": float(room.camera_m)},
        "merger": {"floor_01": merger},
        "redraw": {},
        "floorplan_to_redraw_transformation": {},
    }
    return data, images


def render_home_tour(
    seed: int, index: int, size: tuple[int, int] = (1024, 512)
) -> tuple[dict, dict[str, bytes]]:
    """One tour of the "homes" world: every space with cameras, with the spaces joined to it by openings,
    is a complete room of the tour (:mod:`gprcli.data.synth.merge`).

    Open doors and openings are rendered see-through (the space behind them, its walls, floor, ceiling
    and furniture); each view's visible layout runs on through openings and stops at doors, as ZInD's.
    """
    rng = np.random.default_rng([seed, index])
    home = random_home(rng)
    looks = home_looks(home, rng)
    merger, images = render_home(home, looks, size, rng)
    data = {
        "scale_meters_per_coordinate": {"floor_01": float(home.camera_m)},
        "merger": {"floor_01": merger},
        "redraw": {},
        "floorplan_to_redraw_transformation": {},
    }
    return data, images


def home_looks(home: Home, rng: np.random.Generator) -> list[RoomLook]:
    """One look per space of ``home``; doorway features get no decal (they are seen through).

    Each look gets the homes world's light and trim (:func:`~gprcli.data.synth.look.add_home_light`:
    window light, sun patches, blown-out windows, casings); the parts of one piece of furniture
    (``Box.kind`` "part": a sofa's back and arms) share the texture of the box before them. Half of the
    rooms of two partial rooms change flooring at the line between them
    (:class:`~gprcli.data.synth.look.SecondFloor`), as ZInD's open plans often do (carpet in the living
    room, wood in the dining area).
    """
    looks = [make_look(room, rng, painted_open_doors=0.0) for room in home.rooms]
    for room, look in zip(home.rooms, looks, strict=True):
        for j, bx in enumerate(room.boxes):
            if bx.kind == "leaf":
                look.box_textures[j] = leaf_texture(rng)
            elif bx.kind == "part" and j > 0:
                look.box_textures[j] = look.box_textures[j - 1]
    for link in home.links:
        looks[link.a].decals[link.feature_a] = None
        looks[link.b].decals[link.feature_b] = None
    for room, look in zip(home.rooms, looks, strict=True):
        if room.cut is not None and rng.random() < SECOND_FLOOR_CHANCE:
            look.second_floor = second_floor(room, rng)
        add_home_light(room, look, rng)
    return looks


def render_home(
    home: Home, looks: list[RoomLook], size: tuple[int, int], rng: np.random.Generator
) -> tuple[dict, dict[str, bytes]]:
    """Render every camera of ``home``: (ZInD ``merger`` floor subtree, {image path: JPEG bytes}).

    Complete rooms, partial rooms and panos are numbered across the tour in room order.
    """
    portals: list[list[Portal]] = [[] for _ in home.rooms]
    for link in home.links:
        jamb = np.asarray(looks[link.a].wall[-1].mean(axis=(0, 1)), np.float32)
        portals[link.a].append(
            Portal(link.feature_a, home.rooms[link.b], looks[link.b], link.feature_b, jamb, portals[link.b])
        )
        portals[link.b].append(
            Portal(link.feature_b, home.rooms[link.a], looks[link.a], link.feature_a, jamb, portals[link.a])
        )
    # Number the complete rooms (spaces joined by openings are one: merge.py), their partial rooms and panos.
    groups = [g for g in opening_groups(home) if any(len(home.rooms[r].cameras) for r in g)]
    paths: dict[int, list[str]] = {}
    numbers = []  # per group: (complete id, first partial id, first pano id)
    complete_id, partial_id, pano_id = 1, 1, 1
    for group in groups:
        numbers.append((complete_id, partial_id, pano_id))
        for r in group:
            room = home.rooms[r]
            paths[r] = [f"panos/floor_01_partial_room_{int(k) + partial_id:02d}_pano_{i + pano_id}.jpg"
                        for i, k in enumerate(room.camera_partial)]
            partial_id += len(room.partials)
            pano_id += len(room.cameras)
        complete_id += 1
    images: dict[str, bytes] = {}
    for r, (room, look) in enumerate(zip(home.rooms, looks, strict=True)):  # rendered in room order
        for i, path in enumerate(paths.get(r, [])):
            bgr = render_panorama(room, look, i, size, rng, portals[r])
            images[path] = _encode(bgr, rng, path)
    merger: dict = {}
    for group, (complete_id, partial_id, pano_id) in zip(groups, numbers, strict=True):
        room, annotation = merged_room(home, group)
        merger.update(pano_annotations(room, [p for r in group for p in paths[r]], complete_id, partial_id,
                                       pano_id, **annotation))
    for complete in merger.values():
        for partial in complete.values():
            for pano in partial.values():
                pano["checksum"] = hashlib.md5(images[pano["image_path"]]).hexdigest()
    return merger, images


def _write_tour(args: tuple[Path, int, int, tuple[int, int], str]) -> Path:
    out, seed, index, size, world = args
    data, images = render_tour(seed, index, size, world)
    tour_dir = out / tour_id(seed, index)
    (tour_dir / "panos").mkdir(parents=True, exist_ok=True)
    for rel, blob in images.items():
        write_bytes(tour_dir / rel, blob)
    write_text(tour_dir / "zind_data.json", json.dumps(data, indent=1))
    return tour_dir


def synthesize(
    out: Path,
    tours: int,
    seed: int,
    size: tuple[int, int] = (1024, 512),
    workers: int = 1,
    progress: Callable[[int], None] | None = None,
    world: str = DEFAULT_WORLD,
) -> list[Path]:
    """Write ``tours`` synthetic ZInD tours under ``out`` and return their folders in index order.

    Args:
        out: output folder (created); tour folders are ``out/s{seed}_{index:05d}``.
        tours: number of tours (>= 1), each one complete room with 2 to 5 panoramas.
        seed: the data set seed; the same seed and size give the same bytes.
        size: (width, height) of the panoramas, width = 2 height.
        workers: processes; does not change the output.
        progress: called with 1 after each finished tour.
        world: "rooms" (the default: one room per tour, painted doors) or "homes" (rooms joined by
            see-through doors and openings, several complete rooms per tour).
    Raises:
        InputError: bad tours, size, workers or world.
    """
    width, height = int(size[0]), int(size[1])
    if tours < 1:
        raise InputError(f"--tours must be at least 1, got {tours}")
    if width != 2 * height or height < 16 or height % 2:
        raise InputError(f"panorama size must be W x H with W = 2 H and H even (>= 16), got {width}x{height}")
    if workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    if world not in WORLDS:
        raise InputError(f"--world must be one of {', '.join(WORLDS)}, got {world!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(out, int(seed), i, (width, height), world) for i in range(tours)]
    results: list[Path] = []
    if workers == 1:
        for job in jobs:
            results.append(_write_tour(job))
            if progress is not None:
                progress(1)
        return results
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(processes=workers) as pool:
        for path in pool.imap(_write_tour, jobs):
            results.append(path)
            if progress is not None:
                progress(1)
    return results
