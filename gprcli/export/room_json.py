"""Room JSON export (``gpr-room/1``) and the plan checks every export shares.

Every export is a pure function of one :class:`~gprcli.fusion.FloorPlan`. The plan lives in view 0's camera
frame, floor-plane (X, Z), camera-height units; see :mod:`gprcli.geometry.equirect` for the frame. Metres are
camera heights times ``plan.camera_height_m`` (1.6 m unless it was measured: ``camera_height_known``).

File layout (keys in this order; extra keys allowed, these always present)::

    {"format": "gpr-room/1", "units": "camera_height",
     "frame": "...",                       # a sentence naming the frame
     "camera_height_m": 1.6, "camera_height_known": false,
     "polygon": [[X, Z], ...],             # counter-clockwise in (X, Z), not closed, camera heights
     "polygon_m": [[X, Z], ...],           # the same in metres
     "edge_kinds": ["wall", ...],          # edge i runs from polygon[i] to polygon[i + 1]: "wall" (seen),
                                           # "opening" or "occlusion" (along a camera ray, not seen)
     "height": 1.56, "height_m": 2.5,      # floor to ceiling
     "area": 7.8, "area_m2": 20.0, "perimeter_m": 18.2,
     "views": [{"name": "a.jpg",
                "a_from_view": {"rotation_deg": 0.0, "translation": [0.0, 0.0]},  # view0_from_view_i
                "position_m": [0.0, 0.0],
                "polygon": [[X, Z], ...],   # that view's own layout, in view 0's frame (camera heights)
                "edge_kinds": [...]}]}      # what each edge of it is, as the view saw it
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from shapely.geometry import Polygon

from gprcli.atomic import write_text
from gprcli.errors import GeometryError, InputError
from gprcli.fusion import FloorPlan
from gprcli.geometry.pose import Pose
from gprcli.layout.edges import EDGE_KINDS, WALL, outline_edge_kinds

ROOM_FORMAT = "gpr-room/1"
FRAME_NOTE = (
    "view 0's camera frame: floor-plane (X, Z) with X right and Z forward (view 0 looks along +Z at u = 0.5); "
    "an unmirrored plan in math orientation (x right, y up) is (x, y) = (X, Z)"
)
_REQUIRED_KEYS = (
    "format", "units", "frame", "camera_height_m", "camera_height_known", "polygon", "polygon_m", "edge_kinds",
    "height", "height_m", "area", "area_m2", "perimeter_m", "views",
)


def signed_area(polygon: np.ndarray) -> float:
    """Shoelace signed area of a (K, 2) polygon in (X, Z); positive when counter-clockwise in (X, Z)."""
    p = np.asarray(polygon, dtype=np.float64)
    x, z = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(z, -1) - np.roll(x, -1) * z))


def plan_outline(plan: FloorPlan) -> np.ndarray:
    """The plan's room polygon, checked and counter-clockwise: (K, 2) (X, Z), camera heights, not closed.

    A repeated closing vertex is dropped; a clockwise ring is reversed (the vertices are kept as they are).
    Raises:
        GeometryError: fewer than 3 vertices, non-finite values, zero area or a self-intersecting ring
            (exports do not repair a broken plan), or a non-positive height.
        InputError: a non-positive or non-finite ``camera_height_m``.
    """
    p = np.asarray(plan.polygon, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise GeometryError(f"the plan's polygon must be (K, 2) (X, Z) vertices, got shape {p.shape}")
    if len(p) > 1 and np.allclose(p[0], p[-1]):
        p = p[:-1]
    if len(p) < 3:
        raise GeometryError(f"the plan's polygon needs at least 3 vertices, got {len(p)}")
    if not np.isfinite(p).all():
        raise GeometryError("the plan's polygon has non-finite vertices")
    area = signed_area(p)
    if abs(area) < 1e-9:
        raise GeometryError("the plan's polygon has zero area")
    if not Polygon(p).is_valid:
        raise GeometryError("the plan's polygon intersects itself; exports need a simple polygon")
    if not (math.isfinite(plan.height) and plan.height > 0):
        raise GeometryError(f"the plan's height must be a positive number of camera heights, got {plan.height}")
    if not (math.isfinite(plan.camera_height_m) and plan.camera_height_m > 0):
        raise InputError(f"camera height must be a positive number of metres, got {plan.camera_height_m}")
    _check_views(plan)
    return p if area > 0 else p[::-1].copy()


def _check_views(plan: FloorPlan) -> None:
    n = len(plan.poses)
    if len(plan.names) != n:
        raise GeometryError(f"the plan has {n} poses but {len(plan.names)} view names")
    if len(plan.view_polygons) not in (0, n):
        raise GeometryError(f"the plan has {n} poses but {len(plan.view_polygons)} view polygons")
    if plan.view_edge_kinds:
        if len(plan.view_edge_kinds) != len(plan.view_polygons):
            raise GeometryError(f"the plan has {len(plan.view_polygons)} view polygons but "
                                f"{len(plan.view_edge_kinds)} lists of edge kinds")
        for i, (q, kinds) in enumerate(zip(plan.view_polygons, plan.view_edge_kinds, strict=True)):
            if len(kinds) not in (0, len(q)):
                raise GeometryError(f"view {i} has {len(q)} edges but {len(kinds)} edge kinds")
            if not set(kinds) <= set(EDGE_KINDS):
                raise GeometryError(f"view {i} has edge kinds other than {', '.join(EDGE_KINDS)}")


def view_edge_kinds(plan: FloorPlan) -> list[tuple[str, ...]]:
    """Each view's edge kinds, aligned with :func:`view_polygons` (every edge a wall where the plan has none)."""
    given = plan.view_edge_kinds or [()] * len(plan.poses)
    return [tuple(kinds) if len(kinds) and len(q) else (WALL,) * len(q)
            for q, kinds in zip(view_polygons(plan), given, strict=True)]


def plan_edge_kinds(plan: FloorPlan) -> tuple[str, ...]:
    """What each edge of :func:`plan_outline` is, from the views' edges along it
    (:func:`gprcli.layout.edges.outline_edge_kinds`); every edge a wall where the plan has no views' kinds."""
    ring = plan_outline(plan)
    if not plan.view_edge_kinds:
        return (WALL,) * len(ring)
    return outline_edge_kinds(ring, view_polygons(plan), view_edge_kinds(plan))


def view_polygons(plan: FloorPlan) -> list[np.ndarray]:
    """Each view's layout polygon (K_i, 2) (X, Z) in view 0's frame, camera heights; empty arrays if absent.

    Degenerate (non-finite or fewer than 3 vertices) ones come back as empty (0, 2) arrays, so exports draw
    only what there is.
    """
    out = []
    for i in range(len(plan.poses)):
        q = np.asarray(plan.view_polygons[i], dtype=np.float64) if plan.view_polygons else np.zeros((0, 2))
        ok = q.ndim == 2 and q.shape[1:] == (2,) and len(q) >= 3 and np.isfinite(q).all()
        out.append(q if ok else np.zeros((0, 2)))
    return out


def plan_bounds_m(plan: FloorPlan) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) (2,) of the outline, view polygons and camera positions, as (X, Z) in metres."""
    s = plan.camera_height_m
    pts = [plan_outline(plan) * s, plan.camera_positions * s]
    pts += [q * s for q in view_polygons(plan) if len(q)]
    allp = np.concatenate([p.reshape(-1, 2) for p in pts], axis=0)
    return allp.min(axis=0), allp.max(axis=0)


def nice_length(target: float) -> float:
    """The largest of 1, 2, 5 x 10^k not above ``target`` (> 0): a round scale-bar length."""
    unit = 10.0 ** math.floor(math.log10(target) + 1e-12)
    return max(m * unit for m in (1.0, 2.0, 5.0) if m * unit <= target * (1 + 1e-12))


def camera_height_note(plan: FloorPlan) -> str:
    """One line saying where the metre scale comes from."""
    how = "measured" if plan.camera_height_known else "default, not measured"
    return f"camera height {plan.camera_height_m:.2f} m: {how}"


def room_dict(plan: FloorPlan, extra: dict | None = None) -> dict[str, Any]:
    """The ``gpr-room/1`` document of a plan as a JSON-ready dict (see the module docstring).

    ``plan.extra`` and then ``extra`` are merged in at the top level; neither may replace a required key.
    Raises:
        InputError: an extra key clashes with a required key.
    """
    poly = plan_outline(plan)
    s = plan.camera_height_m
    area = abs(signed_area(poly))
    perimeter = float(np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1).sum())
    views = []
    for name, pose, q, kinds in zip(plan.names, plan.poses, view_polygons(plan), view_edge_kinds(plan), strict=True):
        views.append(
            {
                "name": str(name),
                "a_from_view": pose.to_dict(),
                "position_m": [float(x) * s for x in pose.translation],
                "polygon": q.tolist(),
                "edge_kinds": list(kinds),
            }
        )
    doc: dict[str, Any] = {
        "format": ROOM_FORMAT,
        "units": "camera_height",
        "frame": FRAME_NOTE,
        "camera_height_m": float(s),
        "camera_height_known": bool(plan.camera_height_known),
        "polygon": poly.tolist(),
        "polygon_m": (poly * s).tolist(),
        "edge_kinds": list(plan_edge_kinds(plan)),
        "height": float(plan.height),
        "height_m": float(plan.height_m),
        "area": area,
        "area_m2": area * s * s,
        "perimeter_m": perimeter * s,
        "views": views,
    }
    for source in (plan.extra or {}, extra or {}):
        clash = sorted(set(source) & set(_REQUIRED_KEYS))
        if clash:
            raise InputError(f"extra room JSON keys may not replace required keys: {', '.join(clash)}")
        doc.update(source)
    return doc


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def write_room_json(plan: FloorPlan, path: str | os.PathLike, extra: dict | None = None) -> Path:
    """Write the plan as ``gpr-room/1`` JSON to ``path`` atomically; returns the path.

    Raises:
        GeometryError, InputError: see :func:`plan_outline` and :func:`room_dict`; InputError also when an
            extra value is not JSON serialisable (nothing is written then).
    """
    try:
        text = json.dumps(room_dict(plan, extra), indent=2, default=_json_default, allow_nan=False)
    except (TypeError, ValueError) as err:
        raise InputError(f"room JSON for {path}: {err}") from err
    write_text(path, text + "\n")
    return Path(path)


def read_room_json(path: str | os.PathLike) -> FloorPlan:
    """Read a ``gpr-room/1`` file back into a :class:`FloorPlan` (keys beyond the required ones -> ``extra``).

    Raises:
        InputError: the file is missing, not JSON, not ``gpr-room/1`` or lacks a field (named in the message).
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise InputError(f"cannot read room JSON {path}: {err}") from err
    except json.JSONDecodeError as err:
        raise InputError(f"{path} is not JSON: {err}") from err
    if not isinstance(doc, dict) or doc.get("format") != ROOM_FORMAT:
        raise InputError(f"{path} is not a {ROOM_FORMAT} file")
    try:
        views = doc["views"]
        plan = FloorPlan(
            polygon=np.asarray(doc["polygon"], dtype=np.float64).reshape(-1, 2),
            height=float(doc["height"]),
            poses=[Pose.from_dict(v["a_from_view"]) for v in views],
            view_polygons=[np.asarray(v["polygon"], dtype=np.float64).reshape(-1, 2) for v in views],
            view_edge_kinds=[tuple(v.get("edge_kinds", ())) for v in views],
            names=[str(v["name"]) for v in views],
            camera_height_m=float(doc["camera_height_m"]),
            camera_height_known=bool(doc["camera_height_known"]),
            extra={k: v for k, v in doc.items() if k not in _REQUIRED_KEYS},
        )
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(f"{path}: malformed {ROOM_FORMAT} file ({type(err).__name__}: {err})") from err
    return plan
