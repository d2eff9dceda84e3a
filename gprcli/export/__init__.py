"""Exports of a fused :class:`~gprcli.fusion.FloorPlan`: mesh, SVG, DXF, IFC, room JSON and a PNG preview.

Each writer is a pure function of one plan and a path, and writes atomically (a failed run leaves no partial
file and never replaces a good file). Frames: plans are unmirrored (SVG/PNG draw (X, -Z), DXF and IFC
(X, Z), IFC with z up); the mesh is right-handed Y up, (X, Y, -Z). Units: metres, converted with
``plan.camera_height_m``. The walls every dimensioned export shares are :mod:`gprcli.export.walls`. The IFC
writer needs IfcOpenShell, an optional extra (``pip install "gprcli[ifc]"``).
"""

from __future__ import annotations

import importlib
import os
import threading
from pathlib import Path
from typing import TYPE_CHECKING

from gprcli.errors import InputError
from gprcli.export.suffixes import IFC_SUFFIX, MESH_FORMATS

if TYPE_CHECKING:
    from gprcli.fusion import FloorPlan

PathOption = str | os.PathLike | bool | None

# The writers load on first use: trimesh and ezdxf take most of a second to import, which `gpr register`
# (it writes only the pose JSON, gprcli.export.pose_json) should not pay.
_WRITERS = {
    "write_dxf": "dxf",
    "write_ifc": "ifc",
    "require_ifcopenshell": "ifc",
    "mesh_format": "mesh",
    "write_mesh": "mesh",
    "plan_image": "png",
    "render_plan_png": "png",
    "plan_outline": "room_json",
    "read_room_json": "room_json",
    "write_room_json": "room_json",
    "write_svg": "svg",
}


def load_writers_in_background() -> threading.Thread:
    """Import the plan and mesh writers on a thread, so that the import overlaps the long work before
    :func:`write_all` (it waits for nothing: an import another thread has begun is finished, not
    repeated, by Python's module locks)."""
    def load() -> None:
        for module in ("mesh", "dxf", "svg", "room_json", "walls"):
            importlib.import_module(f"gprcli.export.{module}")

    thread = threading.Thread(target=load, daemon=True, name="gprcli-writers")
    thread.start()
    return thread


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


def output_format(path: str | os.PathLike) -> str:
    """What ``-o`` writes for ``path``'s suffix (case-insensitive): ``"mesh"`` or ``"ifc"``.

    Raises:
        InputError: the suffix is none of .obj, .glb, .ply (a mesh) and .ifc (an IFC model).
    """
    suffix = Path(path).suffix.lower()
    if suffix == IFC_SUFFIX:
        return "ifc"
    if suffix not in MESH_FORMATS:
        raise InputError(
            f"cannot write {suffix or 'a file without suffix'!r} ({path}); use a mesh ("
            + ", ".join(MESH_FORMATS) + f") or an IFC model ({IFC_SUFFIX})"
        )
    return "mesh"


def check_formats(path: str | os.PathLike, ifc: PathOption = None) -> None:
    """Fail early, before any long work, if :func:`write_all` could not write these formats.

    Raises:
        InputError: a bad ``path`` suffix (:func:`output_format`), or an IFC model is asked for (``path``
            ends in .ifc or ``ifc`` is set) and IfcOpenShell is not installed.
    """
    if output_format(path) == "ifc" or (ifc is not None and ifc is not False):
        from gprcli.export.ifc import require_ifcopenshell

        require_ifcopenshell()


def write_all(
    plan: FloorPlan,
    mesh_path: str | os.PathLike,
    svg: PathOption = True,
    dxf: PathOption = True,
    json: PathOption = True,
    png: PathOption = None,
    extra: dict | None = None,
    *,
    ifc: PathOption = None,
    wall_thickness: float | None = None,
) -> list[Path]:
    """Write the mesh (or IFC model) and, beside it with the same stem, the .svg, .dxf and .json (and
    optionally a .png and an .ifc).

    Args:
        plan: the fused room.
        mesh_path: .obj, .glb or .ply for a mesh; .ifc for an IFC model in its place (the side files are
            written beside it all the same).
        svg, dxf, json, png, ifc: True = beside the mesh (``<stem>.svg`` ...), None or False = off, or a
            path. The PNG preview and the IFC model are off unless asked for.
        extra: extra top-level keys for the room JSON.
        wall_thickness: the IFC walls' thickness, metres (default
            :data:`gprcli.export.walls.DEFAULT_WALL_THICKNESS_M`).
    Returns:
        The written paths, mesh (or IFC) first, in the order mesh, svg, dxf, json, png, ifc.
    Raises:
        InputError: a bad mesh suffix, a bad wall thickness, or IFC asked for without IfcOpenShell (all
            checked before anything is written); see the writers.
        GeometryError: the plan cannot be exported (checked before anything is written).
    """
    from gprcli.export.dxf import write_dxf
    from gprcli.export.ifc import write_ifc
    from gprcli.export.mesh import write_mesh
    from gprcli.export.png import render_plan_png
    from gprcli.export.room_json import write_room_json
    from gprcli.export.svg import write_svg
    from gprcli.export.walls import DEFAULT_WALL_THICKNESS_M, check_thickness, plan_walls

    mesh_path = Path(mesh_path)
    thickness = DEFAULT_WALL_THICKNESS_M if wall_thickness is None else wall_thickness
    check_thickness(thickness)  # the command's own values first, then what the install lacks
    check_formats(mesh_path, ifc)
    plan_walls(plan)  # checks the plan's outline
    is_ifc = output_format(mesh_path) == "ifc"
    written = [write_ifc(plan, mesh_path, thickness) if is_ifc else write_mesh(plan, mesh_path)]
    for option, suffix, writer in (
        (svg, ".svg", write_svg),
        (dxf, ".dxf", write_dxf),
        (json, ".json", lambda p, t: write_room_json(p, t, extra)),
        (png, ".png", render_plan_png),
        (ifc, IFC_SUFFIX, lambda p, t: write_ifc(p, t, thickness)),
    ):
        target = side_file_path(option, mesh_path, suffix)
        if target is not None and target not in written:
            written.append(writer(plan, target))
    return written


__all__ = [
    "check_formats",
    "load_writers_in_background",
    "mesh_format",
    "output_format",
    "plan_image",
    "read_room_json",
    "render_plan_png",
    "require_ifcopenshell",
    "write_all",
    "write_dxf",
    "write_ifc",
    "write_mesh",
    "write_room_json",
    "write_svg",
]
