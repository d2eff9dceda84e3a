"""3D room mesh (trimesh): the floor polygon extruded to the ceiling, watertight, in metres.

Output frame: right-handed, **Y up**, floor at Y = 0 and ceiling at Y = ``plan.height_m``; a floor-plane
point (X, Z) of view 0's frame goes to (X, Y, -Z) (:func:`gprcli.geometry.equirect.to_right_handed`), so seen
from above (+Y) in a viewer the model matches the unmirrored plan, and view 0's camera is at
(0, ``camera_height_m``, 0) looking along -Z (glTF's "forward"). Normals point out of the room's solid.
Format by suffix: ``.obj``, ``.glb`` or ``.ply``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh
from shapely.geometry import Polygon

from gprcli.atomic import atomic_path
from gprcli.errors import GeometryError, InputError
from gprcli.export.room_json import plan_outline
from gprcli.export.suffixes import MESH_FORMATS
from gprcli.fusion import FloorPlan
from gprcli.geometry.equirect import to_right_handed


def mesh_format(path: str | os.PathLike) -> str:
    """The trimesh file type for ``path``'s suffix (case-insensitive).

    Raises:
        InputError: the suffix is not .obj, .glb or .ply.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in MESH_FORMATS:
        raise InputError(
            f"cannot write a mesh as {suffix or 'a file without suffix'!r} ({path}); use one of "
            + ", ".join(MESH_FORMATS)
        )
    return MESH_FORMATS[suffix]


def room_mesh(plan: FloorPlan) -> trimesh.Trimesh:
    """The room as a closed prism: floor, ceiling and walls, metres, output frame in the module docstring.

    Raises:
        GeometryError: the plan's polygon cannot be extruded into a watertight solid.
    """
    s = plan.camera_height_m
    poly_m = plan_outline(plan) * s
    # extrude_polygon works in its own (x, y, z) = (X, Z, up) with the polygon at z in [0, height].
    prism = trimesh.creation.extrude_polygon(Polygon(poly_m), plan.height_m)
    x, z_plan, up = prism.vertices.T
    # (X, up, Z) is our camera frame's axes (Y up) with the origin on the floor; the swap of the last two
    # axes and to_right_handed's Z flip are two reflections, a proper rotation: face winding is kept.
    vertices = to_right_handed(np.stack([x, up, z_plan], axis=-1))
    mesh = trimesh.Trimesh(vertices=vertices, faces=prism.faces, process=True)
    if not mesh.is_watertight:
        raise GeometryError("the room mesh is not watertight (degenerate polygon?)")
    if mesh.volume < 0:
        mesh.invert()
    mesh.metadata["name"] = "room"
    return mesh


def write_mesh(plan: FloorPlan, path: str | os.PathLike) -> Path:
    """Write the room mesh (:func:`room_mesh`) to ``path`` atomically, format by suffix; returns the path.

    Raises:
        InputError: the suffix is not .obj, .glb or .ply.
        GeometryError: see :func:`room_mesh`.
    """
    file_type = mesh_format(path)
    mesh = room_mesh(plan)
    with atomic_path(path) as tmp:
        if file_type == "obj":
            # No material: a bare .obj, no .mtl or texture beside it.
            mesh.export(tmp, file_type="obj", include_normals=True, include_texture=False)
        else:
            mesh.export(tmp, file_type=file_type)
    return Path(path)
