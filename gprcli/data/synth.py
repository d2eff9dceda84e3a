"""Domain-randomised synthetic panoramas written as ZInD tours (``gpr synth``).

Each tour holds one complete room (one or two partial rooms joined by an opening) with 2 to 5 panoramas,
annotated exactly like the Zillow Indoor Dataset: ``<tour_id>/zind_data.json`` and ``<tour_id>/panos/*.jpg``.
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
from gprcli.data.synth_render import make_look, render_panorama
from gprcli.data.synth_rooms import pano_annotations, random_room
from gprcli.errors import InputError

logger = logging.getLogger(__name__)


def tour_id(seed: int, index: int) -> str:
    """The folder name of tour ``index`` of ``seed``: ``s{seed}_{index:05d}``."""
    return f"s{seed}_{index:05d}"


def render_tour(seed: int, index: int, size: tuple[int, int] = (1024, 512)) -> tuple[dict, dict[str, bytes]]:
    """Generate one tour in memory: (zind_data dict, {relative image path: JPEG bytes})."""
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


def _write_tour(args: tuple[Path, int, int, tuple[int, int]]) -> Path:
    out, seed, index, size = args
    data, images = render_tour(seed, index, size)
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
) -> list[Path]:
    """Write ``tours`` synthetic ZInD tours under ``out`` and return their folders in index order.

    Args:
        out: output folder (created); tour folders are ``out/s{seed}_{index:05d}``.
        tours: number of tours (>= 1), each one complete room with 2 to 5 panoramas.
        seed: the data set seed; the same seed and size give the same bytes.
        size: (width, height) of the panoramas, width = 2 height.
        workers: processes; does not change the output.
        progress: called with 1 after each finished tour.
    Raises:
        InputError: bad tours, size or workers.
    """
    width, height = int(size[0]), int(size[1])
    if tours < 1:
        raise InputError(f"--tours must be at least 1, got {tours}")
    if width != 2 * height or height < 16 or height % 2:
        raise InputError(f"panorama size must be W x H with W = 2 H and H even (>= 16), got {width}x{height}")
    if workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(out, int(seed), i, (width, height)) for i in range(tours)]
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
