"""Zillow Indoor Dataset (ZInD) loader: panoramas, their layouts, ground-truth poses and same-room pairs.

The ZInD frame map and the floor-plan transformation are owned here (``shared/DESIGN.md`` section 2):

- Pano-local ZInD vertices (x, y), z up, map to our camera frame (:mod:`gprcli.geometry.equirect`) as
  **X = -x, Y = z, Z = y** (a proper rotation). A ZInD rotation Rot(alpha) (counter-clockwise on (x, y)) is
  exactly R_y(alpha) on our (X, Z).
- ``floor_plan_transformation`` places a pano in floor coordinates: g = s Rot(r) p + t, with r in degrees
  (normalised mod 360 here), s the per-floor scale and t the camera centre in floor coordinates.
- Metres = local units * s * ``scale_meters_per_coordinate[floor]``.

Everything a :class:`Panorama` holds is in its own camera frame, floor-plane (X, Z), camera-height units.

Error policy: a malformed annotation file (bad JSON, a missing structural key, a value of the wrong type)
raises :class:`~gprcli.errors.DataError` naming the file and the field; a pano that cannot be used (its
image is missing while images are required, its scale is null, it has no ``layout_complete``) is skipped
with a ``logging`` warning naming it.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gprcli.errors import DataError
from gprcli.geometry.pose import Pose

logger = logging.getLogger(__name__)

ANNOTATION_FILE = "zind_data.json"
PARTITION_FILE = "zind_partition.json"
SPLITS = ("train", "val", "test")

# Keys every pano record must have; a missing one makes the file malformed (DataError).
_REQUIRED_PANO_KEYS = ("image_path", "floor_plan_transformation", "is_inside", "camera_height",
                       "ceiling_height")
_REQUIRED_TRANSFORM_KEYS = ("rotation", "translation", "scale")
_LAYOUT_KEYS = ("layout_raw", "layout_complete", "layout_visible")
# The kinds of :attr:`Panorama.seen`, in the order of the W/D/O detector's classes (:mod:`gprcli.wdo`).
SEEN_KINDS = ("door", "window", "opening")


def zind_to_ours(points: np.ndarray) -> np.ndarray:
    """ZInD pano-local floor points (..., 2) as (x, y) -> our floor-plane (X, Z) = (-x, y)."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([-p[..., 0], p[..., 1]], -1)


def ours_to_zind(points: np.ndarray) -> np.ndarray:
    """Our floor-plane (X, Z) (..., 2) -> ZInD pano-local (x, y) = (-X, Z); undoes :func:`zind_to_ours`."""
    return zind_to_ours(points)


@dataclass(frozen=True, eq=False)
class Panorama:
    """One ZInD panorama and its annotation, geometry in its own camera frame.

    Attributes:
        tour: the tour folder's name ("000").
        floor, complete_room, partial_room, pano: ZInD ids ("floor_01", "complete_room_01",
            "partial_room_01", "pano_15").
        image_path: absolute path of the image, None when the file is missing.
        is_primary, is_inside, is_ceiling_flat: ZInD flags.
        camera_height: camera height in ZInD units (1 in ZInD: every length is in camera heights).
        ceiling_height: floor-to-ceiling height, camera-height units.
        layout_raw, layout_complete, layout_visible: (K, 2) floor polygons (X, Z), or None where absent.
        complete_internal: (K_i, 2) internal polygons (islands, columns) of ``layout_complete``.
        doors, windows, openings: (M, 2, 2) segments of ``layout_complete`` (two floor-plane end points
            (X, Z) each); ZInD's third point per element (its bottom and top heights) is dropped.
        seen: what this view sees, per kind ("door", "window", "opening"): (M, 2, 2) segments, the doors,
            windows and openings of ``layout_visible`` and the openings of ``layout_raw`` (where its partial
            room joins the next one), without repeats; where the pano has no ``layout_visible``, those of
            ``layout_raw``.
        rotation_deg: ``floor_plan_transformation.rotation`` normalised into [0, 360).
        translation: (2,) camera centre in ZInD floor coordinates (x, y) (not our frame).
        scale: ``floor_plan_transformation.scale`` (floor units per local unit).
        meters_per_unit: metres per local (camera-height) unit, None when the floor's scale is unknown.
        label: the room type ZInD gives the pano ("kitchen", "hallway", "closet", ...), None if absent.
    """

    tour: str
    floor: str
    complete_room: str
    partial_room: str
    pano: str
    image_path: Path | None
    is_primary: bool
    is_inside: bool
    is_ceiling_flat: bool
    camera_height: float
    ceiling_height: float
    layout_raw: np.ndarray | None
    layout_complete: np.ndarray | None
    layout_visible: np.ndarray | None
    complete_internal: list[np.ndarray]
    doors: np.ndarray
    windows: np.ndarray
    openings: np.ndarray
    rotation_deg: float
    translation: np.ndarray
    scale: float
    meters_per_unit: float | None
    label: str | None = None
    seen: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def key(self) -> str:
        """A unique, readable name: "000/floor_01/pano_15"."""
        return f"{self.tour}/{self.floor}/{self.pano}"

    @property
    def room_key(self) -> str:
        """The complete room this pano belongs to: "000/floor_01/complete_room_01"."""
        return f"{self.tour}/{self.floor}/{self.complete_room}"

    def __repr__(self) -> str:
        return f"Panorama({self.key}, {self.complete_room}/{self.partial_room})"


@dataclass(frozen=True, eq=False)
class Pair:
    """Two panoramas of one complete room and the ground-truth pose ``a_from_b`` (DESIGN section 3)."""

    a: Panorama
    b: Panorama
    a_from_b: Pose
    same_partial_room: bool

    @property
    def key(self) -> str:
        return f"{self.a.key}--{self.b.pano}"


# --------------------------------------------------------------------------------------------------
# Ground truth
# --------------------------------------------------------------------------------------------------
def _rot2(deg: float) -> np.ndarray:
    r = math.radians(deg)
    c, s = math.cos(r), math.sin(r)
    return np.array([[c, -s], [s, c]])


def gt_pose(a: Panorama, b: Panorama) -> Pose:
    """Ground-truth ``a_from_b`` of two panos of one floor: p_A = R_y(rot) p_B + t, (X, Z), camera heights.

    From the floor-plan transformations (ZInD local, DESIGN section 2):
    p_B = Rot(r_A - r_B) p_A + Rot(-r_B)(t_A - t_B) / s,
    so p_A = Rot(r_B - r_A) p_B + Rot(-r_A)(t_B - t_A) / s.
    Rot(alpha) is R_y(alpha) in our frame; the translation (camera B's centre in A's frame) maps with
    X = -x, Z = y.

    Raises:
        DataError: the panos are on different floors or tours, or their scales differ (no rigid pose).
    """
    if (a.tour, a.floor) != (b.tour, b.floor):
        raise DataError(f"{a.key} and {b.key}: no ground-truth pose between different floors")
    if not math.isclose(a.scale, b.scale, rel_tol=1e-9):
        raise DataError(f"{a.key} and {b.key}: floor_plan_transformation.scale differs "
                        f"({a.scale} vs {b.scale}), no rigid pose")
    t_local = _rot2(-a.rotation_deg) @ (b.translation - a.translation) / a.scale
    return Pose(b.rotation_deg - a.rotation_deg, tuple(zind_to_ours(t_local)))


def find_pairs(panos: list[Panorama]) -> list[Pair]:
    """Every two panos of one complete room with ``is_inside`` true and a ``layout_visible``.

    Pairs are unordered (one per two panos) and deterministic: panos are sorted by tour, floor, complete
    room, partial room and pano number (numbers compared as numbers), and ``a`` comes before ``b``.
    """
    usable = sorted((p for p in panos if p.is_inside and p.layout_visible is not None), key=_sort_key)
    pairs = []
    for _, group in itertools.groupby(usable, key=lambda p: (p.tour, p.floor, p.complete_room)):
        for a, b in itertools.combinations(list(group), 2):
            pairs.append(Pair(a, b, gt_pose(a, b), a.partial_room == b.partial_room))
    return pairs


def first_of_each_kind(pairs: list[Pair], n: int) -> list[Pair]:
    """The first ``n`` pairs within one partial room, then the first ``n`` across partial rooms."""
    return ([p for p in pairs if p.same_partial_room][:n] + [p for p in pairs if not p.same_partial_room][:n])


def _natural(s: str) -> tuple:
    return tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", s))


def _sort_key(p: Panorama) -> tuple:
    return (_natural(p.tour), _natural(p.floor), _natural(p.complete_room), _natural(p.partial_room),
            _natural(p.pano))


# --------------------------------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------------------------------
def _field(obj: Any, key: str, file: Path, where: str) -> Any:
    if not isinstance(obj, dict):
        raise DataError(f"{file}: {where} is not a JSON object")
    if key not in obj:
        raise DataError(f"{file}: {where} has no field '{key}'")
    return obj[key]


def _number(value: Any, file: Path, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise DataError(f"{file}: {where} must be a finite number, got {value!r}")
    return float(value)


def _points(value: Any, file: Path, where: str) -> np.ndarray:
    """A JSON list of [x, y] -> (K, 2) float array in ZInD local coordinates."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{file}: {where} must be a list of [x, y] points ({exc})") from None
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim != 2 or arr.shape[1] != 2 or not np.isfinite(arr).all():
        raise DataError(f"{file}: {where} must be a list of finite [x, y] points, got shape {arr.shape}")
    return arr


def _polygon(value: Any, file: Path, where: str) -> np.ndarray:
    """ZInD vertices -> (K, 2) polygon in our frame, without a repeated closing vertex."""
    pts = _points(value, file, where)
    if len(pts) > 3 and np.allclose(pts[0], pts[-1]):
        pts = pts[:-1]
    if len(pts) < 3:
        raise DataError(f"{file}: {where} needs at least 3 vertices, got {len(pts)}")
    return zind_to_ours(pts)


def _segments(value: Any, file: Path, where: str) -> np.ndarray:
    """ZInD doors/windows/openings (3 points per element: left, right, (bottom z, top z)) -> (M, 2, 2)."""
    pts = _points(value, file, where)
    if len(pts) % 3:
        raise DataError(f"{file}: {where} must hold 3 points per element, got {len(pts)} points")
    return zind_to_ours(pts.reshape(-1, 3, 2)[:, :2, :])


def _seen(record: dict, file: Path, where: str, visible: bool) -> dict[str, np.ndarray]:
    """:attr:`Panorama.seen`: ``layout_visible``'s doors, windows and openings and ``layout_raw``'s
    openings (``visible``), or ``layout_raw``'s doors, windows and openings; each segment once (end points
    within 1e-6, in either order, count as the same)."""
    found: dict[str, list[np.ndarray]] = {kind: [] for kind in SEEN_KINDS}
    first = "layout_visible" if visible else "layout_raw"
    sources = [(first, kind) for kind in SEEN_KINDS] + [("layout_raw", "opening")]
    for layout, kind in sources:
        value = (record.get(layout) or {}).get(kind + "s") or []
        for seg in _segments(value, file, f"{where}.{layout}.{kind}s"):
            if not any(np.allclose(seg, s, atol=1e-6) or np.allclose(seg[::-1], s, atol=1e-6)
                       for s in found[kind]):
                found[kind].append(seg)
    return {kind: np.asarray(segs, dtype=np.float64).reshape(-1, 2, 2) for kind, segs in found.items()}


def _parse_pano(
    record: Any, ids: tuple[str, str, str, str], tour_dir: Path, file: Path, meters_per_coordinate: Any,
    require_images: bool,
) -> Panorama | None:
    floor, complete_room, partial_room, pano = ids
    where = f"merger.{floor}.{complete_room}.{partial_room}.{pano}"
    name = f"{tour_dir.name}/{floor}/{pano}"
    for key in _REQUIRED_PANO_KEYS:
        _field(record, key, file, where)
    transform = record["floor_plan_transformation"]
    for key in _REQUIRED_TRANSFORM_KEYS:
        _field(transform, key, file, f"{where}.floor_plan_transformation")

    image_rel = record["image_path"]
    if not isinstance(image_rel, str) or not image_rel:
        raise DataError(f"{file}: {where}.image_path must be a non-empty string")
    image_path = (tour_dir / image_rel).resolve()
    if not image_path.is_file():
        if require_images:
            logger.warning("skipping %s: image %s is missing", name, image_path)
            return None
        image_path = None

    scale_value = transform["scale"]
    if scale_value is None:
        logger.warning("skipping %s: floor_plan_transformation.scale is null", name)
        return None
    scale = _number(scale_value, file, f"{where}.floor_plan_transformation.scale")
    if scale <= 0:
        raise DataError(f"{file}: {where}.floor_plan_transformation.scale must be positive, got {scale}")
    rotation = _number(transform["rotation"], file, f"{where}.floor_plan_transformation.rotation") % 360.0
    translation = _points([transform["translation"]], file,
                          f"{where}.floor_plan_transformation.translation")
    if translation.shape != (1, 2):
        raise DataError(f"{file}: {where}.floor_plan_transformation.translation must be [x, y]")

    layouts: dict[str, Any] = {}
    for key in _LAYOUT_KEYS:
        layout = record.get(key)
        if layout is None:
            layouts[key] = None
            continue
        layouts[key] = _polygon(_field(layout, "vertices", file, f"{where}.{key}"), file,
                                f"{where}.{key}.vertices")
    if layouts["layout_complete"] is None:
        logger.warning("skipping %s: it has no layout_complete", name)
        return None
    complete = record["layout_complete"]
    internal_value = complete.get("internal") or []
    if not isinstance(internal_value, list):
        raise DataError(f"{file}: {where}.layout_complete.internal must be a list of polygons")
    internal = [_polygon(poly, file, f"{where}.layout_complete.internal[{i}]")
                for i, poly in enumerate(internal_value)]
    wdo = {kind: _segments(complete.get(kind) or [], file, f"{where}.layout_complete.{kind}")
           for kind in ("doors", "windows", "openings")}
    seen = _seen(record, file, where, visible=layouts["layout_visible"] is not None)

    meters = meters_per_coordinate.get(floor) if isinstance(meters_per_coordinate, dict) else None
    meters_per_unit = None
    if meters is not None:
        meters_per_unit = scale * _number(meters, file, f"scale_meters_per_coordinate.{floor}")

    return Panorama(
        tour=tour_dir.name, floor=floor, complete_room=complete_room, partial_room=partial_room, pano=pano,
        image_path=image_path,
        is_primary=bool(record.get("is_primary", False)),
        is_inside=bool(record["is_inside"]),
        is_ceiling_flat=bool(record.get("is_ceiling_flat", True)),
        camera_height=_number(record["camera_height"], file, f"{where}.camera_height"),
        ceiling_height=_number(record["ceiling_height"], file, f"{where}.ceiling_height"),
        layout_raw=layouts["layout_raw"], layout_complete=layouts["layout_complete"],
        layout_visible=layouts["layout_visible"], complete_internal=internal,
        doors=wdo["doors"], windows=wdo["windows"], openings=wdo["openings"],
        rotation_deg=rotation, translation=translation[0], scale=scale, meters_per_unit=meters_per_unit,
        label=str(record["label"]) if isinstance(record.get("label"), str) else None,
        seen=seen,
    )


def load_tour(tour_dir: str | Path, require_images: bool = True) -> list[Panorama]:
    """Load every usable panorama of one ZInD tour folder (``zind_data.json`` + ``panos/``).

    Args:
        tour_dir: the tour folder; its name becomes :attr:`Panorama.tour`.
        require_images: skip (with a warning) panos whose image file is missing; when False they are
            kept with ``image_path=None`` (enough for geometry-only work).
    Returns:
        The panos sorted by floor, complete room, partial room and pano number.
    Raises:
        DataError: ``zind_data.json`` is missing, not valid JSON, or lacks a required field.
    """
    tour_dir = Path(tour_dir)
    file = tour_dir / ANNOTATION_FILE
    if not file.is_file():
        raise DataError(f"{file}: no such file (not a ZInD tour folder)")
    data = _read_json(file)
    merger = _field(data, "merger", file, "the top level")
    meters_per_coordinate = data.get("scale_meters_per_coordinate") or {}

    panos = []
    for floor, floor_rec in _items(merger, file, "merger"):
        for room, room_rec in _items(floor_rec, file, f"merger.{floor}"):
            for partial, partial_rec in _items(room_rec, file, f"merger.{floor}.{room}"):
                for pano, record in _items(partial_rec, file, f"merger.{floor}.{room}.{partial}"):
                    p = _parse_pano(record, (floor, room, partial, pano), tour_dir, file,
                                    meters_per_coordinate, require_images)
                    if p is not None:
                        panos.append(p)
    return sorted(panos, key=_sort_key)


def _items(obj: Any, file: Path, where: str) -> list[tuple[str, Any]]:
    if not isinstance(obj, dict):
        raise DataError(f"{file}: {where} is not a JSON object")
    return list(obj.items())


def load_root(root: str | Path, split: str | None = None, require_images: bool = True) -> list[Panorama]:
    """Load a ZInD dataset root: one tour folder (it holds ``zind_data.json``) or a folder of tours.

    Args:
        root: the tour folder or the folder of tour folders.
        split: "train", "val" or "test" to keep only the tours listed under that key of
            ``zind_partition.json`` (looked up in ``root``, and for a single tour also in its parent);
            None loads every tour.
        require_images: see :func:`load_tour`.
    Raises:
        DataError: root is not a ZInD folder, the split is unknown, or a split is asked for and no
            partition file exists or it is malformed.
    """
    root = Path(root)
    if not root.is_dir():
        raise DataError(f"{root}: no such dataset folder")
    single = (root / ANNOTATION_FILE).is_file()
    tour_dirs = [root] if single else sorted(
        (d for d in root.iterdir() if (d / ANNOTATION_FILE).is_file()), key=lambda d: _natural(d.name))
    if not tour_dirs:
        raise DataError(f"{root}: neither a ZInD tour (no {ANNOTATION_FILE}) nor a folder of tours")
    if split is not None:
        candidates = [root / PARTITION_FILE] + ([root.parent / PARTITION_FILE] if single else [])
        wanted = _read_partition(next((c for c in candidates if c.is_file()), candidates[0]), split)
        present = {d.name for d in tour_dirs}
        missing = sorted(wanted - present)
        if missing and not single:
            logger.warning("%d tours of split '%s' are not in %s (e.g. %s)", len(missing), split, root,
                           ", ".join(missing[:5]))
        tour_dirs = [d for d in tour_dirs if d.name in wanted]
    panos = []
    for d in tour_dirs:
        panos.extend(load_tour(d, require_images=require_images))
    return panos


def _read_json(file: Path) -> Any:
    try:
        return json.loads(file.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise DataError(f"{file}: not valid JSON ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{file}: cannot be read ({exc})") from None


def _read_partition(file: Path, split: str) -> set[str]:
    if split not in SPLITS:
        raise DataError(f"unknown split '{split}': use one of {', '.join(SPLITS)}")
    if not file.is_file():
        raise DataError(f"{file}: no such file, needed to select the '{split}' split")
    data = _read_json(file)
    ids = _field(data, split, file, "the top level")
    if not isinstance(ids, list):
        raise DataError(f"{file}: field '{split}' must be a list of tour ids")
    return {str(t) for t in ids}
