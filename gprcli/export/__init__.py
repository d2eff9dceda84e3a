"""Exports of a fused :class:`~gprcli.fusion.FloorPlan`: mesh, SVG, DXF, room JSON and a PNG preview.

Each writer is a pure function of one plan and a path, and writes atomically (a failed run leaves no partial
file and never replaces a good file). Frames: plans are unmirrored (SVG/PNG draw (X, -Z), DXF (X, Z)); the
mesh is right-handed Y up, (X, Y, -Z). Units: metres, converted with ``plan.camera_height_m``.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gprcli.fusion import FloorPlan

PathOption = str | os.PathLike | bool | None

# The writers load on first use: trimesh and ezdxf take most of a second to import, which `gpr register`
# (it writes only the pose JSON, gprcli.export.pose_json) should not pay.
_WRITERS = {
    "write_dxf": "dxf",
    "mesh_format": "mesh",
    "write_mesh": "mesh",
    "plan_image": "png",
    "render_plan_png": "png",
    "plan_outline": "room_json",
    "read_room_json": "room_json",
    "write_room_json": "room_json",
    "write_svg": "svg",
}


def __getattr__(name: str):
    if name in _WRITERS:
        return getattr(importlib.import_module(f"gprcli.export.{_WRITERS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def side_file_path(option: PathOption, mesh_path: Path, suffix: str) -> Path | None:
    """True -> beside the mesh with the same stem; None/False -> off; a path -> that path."""
    if option is None or option is False:
        return None
    if option is True:
        return mesh_path.with_suffix(suffix)
    return Path(option)


def write_all(
    plan: FloorPlan,
    mesh_path: str | os.PathLike,
    svg: PathOption = True,
    dxf: PathOption = True,
    json: PathOption = True,
    png: PathOption = None,
    extra: dict | None = None,
) -> list[Path]:
    """Write the mesh and, beside it with the same stem, the .svg, .dxf and .json (and optionally a .png).

    Args:
        plan: the fused room.
        mesh_path: .obj, .glb or .ply.
        svg, dxf, json, png: True = beside the mesh (``<stem>.svg`` ...), None or False = off, or a path.
            The PNG preview is off unless asked for.
        extra: extra top-level keys for the room JSON.
    Returns:
        The written paths, mesh first, in the order mesh, svg, dxf, json, png.
    Raises:
        InputError: a bad mesh suffix (checked before anything is written), see the writers.
        GeometryError: the plan cannot be exported (checked before anything is written).
    """
    from gprcli.export.dxf import write_dxf
    from gprcli.export.mesh import mesh_format, write_mesh
    from gprcli.export.png import render_plan_png
    from gprcli.export.room_json import plan_outline, write_room_json
    from gprcli.export.svg import write_svg

    mesh_path = Path(mesh_path)
    mesh_format(mesh_path)
    plan_outline(plan)
    written = [write_mesh(plan, mesh_path)]
    for option, suffix, writer in (
        (svg, ".svg", write_svg),
        (dxf, ".dxf", write_dxf),
        (json, ".json", lambda p, t: write_room_json(p, t, extra)),
        (png, ".png", render_plan_png),
    ):
        target = side_file_path(option, mesh_path, suffix)
        if target is not None:
            written.append(writer(plan, target))
    return written


__all__ = [
    "mesh_format",
    "plan_image",
    "read_room_json",
    "render_plan_png",
    "write_all",
    "write_dxf",
    "write_mesh",
    "write_room_json",
    "write_svg",
]
