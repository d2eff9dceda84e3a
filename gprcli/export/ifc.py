"""IFC model (IfcOpenShell, an optional extra: ``pip install "gprcli[ifc]"``): the room for BIM tools.

IFC4, lengths in metres. Spatial tree: IfcProject -> IfcSite -> IfcBuilding -> IfcBuildingStorey (all
aggregated), the room as an IfcSpace aggregated into the storey, and one IfcWall per wall edge of the plan
(:func:`gprcli.export.walls.plan_walls`) contained in the storey; an opening or an occlusion
(:mod:`gprcli.layout.edges`) is the space's boundary but no wall. Geometry, "Body" SweptSolid
representations (IfcExtrudedAreaSolid of an IfcArbitraryClosedProfileDef, extruded up):

- the space: the floor polygon, extruded from the floor (z = 0) to the ceiling (``plan.height_m``);
- each wall: its footprint (:func:`gprcli.export.walls.wall_footprints`), ``thickness`` metres thick
  outside the room line and mitred at the corners, extruded to the room's height; the wall's placement
  is its start with local x along the wall, and its "Axis" representation the wall's centre line.

Each wall carries Qto_WallBaseQuantities (Length, Width, Height), the space Qto_SpaceBaseQuantities
(NetFloorArea, NetPerimeter, Height); the project's description says where the metre scale comes from.

Frame: IFC's (x, y, z) = (X, Z, up) in metres, with view 0's camera above the origin. z up and the plan in
math orientation (:func:`gprcli.geometry.equirect.plan_xy`): seen from above the model is the unmirrored
plan, the same as the DXF's.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path

import numpy as np

from gprcli.atomic import atomic_path
from gprcli.errors import InputError
from gprcli.export.room_json import camera_height_note, plan_outline, signed_area
from gprcli.export.walls import DEFAULT_WALL_THICKNESS_M, plan_walls, wall_footprints
from gprcli.fusion import FloorPlan
from gprcli.geometry.equirect import plan_xy

IFC_SCHEMA = "IFC4"
MISSING_MESSAGE = 'IFC export needs IfcOpenShell: pip install "gprcli[ifc]"'


_API_MODULES = ("aggregate", "context", "geometry", "project", "pset", "root", "spatial", "unit")


def require_ifcopenshell():
    """Import and return ``ifcopenshell.api`` with the modules the export uses.

    Raises:
        InputError: IfcOpenShell is not installed (one line saying how to install it).
    """
    try:
        for name in _API_MODULES:
            importlib.import_module(f"ifcopenshell.api.{name}")
    except ImportError:
        raise InputError(MISSING_MESSAGE) from None
    return importlib.import_module("ifcopenshell.api")


def _closed(points: np.ndarray) -> list[tuple[float, float]]:
    pts = [tuple(map(float, p)) for p in points]
    return pts + pts[:1]


def plan_ifc(plan: FloorPlan, thickness: float = DEFAULT_WALL_THICKNESS_M):
    """Build the IFC model of a plan (an ``ifcopenshell.file``; content and frame in the module docstring).

    Args:
        plan: the room.
        thickness: wall thickness, metres (> 0); walls lie outside the room line.
    Raises:
        InputError: IfcOpenShell is missing, or the thickness is not positive.
        GeometryError: the plan cannot be exported (see :func:`gprcli.export.room_json.plan_outline`).
    """
    api = require_ifcopenshell()
    walls = plan_walls(plan)
    footprints = wall_footprints(walls, thickness)
    height = float(plan.height_m)
    floor = plan_xy(plan_outline(plan) * plan.camera_height_m)

    model = api.project.create_file(version=IFC_SCHEMA)
    project = api.root.create_entity(model, ifc_class="IfcProject", name="gprcli room")
    project.Description = camera_height_note(plan)
    units = [api.unit.add_si_unit(model, unit_type=t) for t in ("LENGTHUNIT", "AREAUNIT", "VOLUMEUNIT")]
    units.append(api.unit.add_si_unit(model, unit_type="PLANEANGLEUNIT"))  # radians
    api.unit.assign_unit(model, units=units)
    model3d = api.context.add_context(model, context_type="Model")
    body = api.context.add_context(model, context_type="Model", context_identifier="Body",
                                   target_view="MODEL_VIEW", parent=model3d)
    plan2d = api.context.add_context(model, context_type="Plan")
    axis = api.context.add_context(model, context_type="Plan", context_identifier="Axis",
                                   target_view="GRAPH_VIEW", parent=plan2d)

    site = api.root.create_entity(model, ifc_class="IfcSite", name="site")
    building = api.root.create_entity(model, ifc_class="IfcBuilding", name="building")
    storey = api.root.create_entity(model, ifc_class="IfcBuildingStorey", name="storey")
    api.aggregate.assign_object(model, products=[site], relating_object=project)
    api.aggregate.assign_object(model, products=[building], relating_object=site)
    api.aggregate.assign_object(model, products=[storey], relating_object=building)
    for element in (site, building, storey):
        api.geometry.edit_object_placement(model, product=element)  # the identity, at the floor
    storey.Elevation = 0.0

    space = api.root.create_entity(model, ifc_class="IfcSpace", name="room", predefined_type="INTERNAL")
    space.LongName = "room from panoramas: " + ", ".join(map(str, plan.names))
    api.aggregate.assign_object(model, products=[space], relating_object=storey)
    api.geometry.edit_object_placement(model, product=space)
    api.geometry.assign_representation(model, product=space, representation=api.geometry.add_slab_representation(
        model, context=body, depth=height, polyline=_closed(floor)))
    area = abs(signed_area(floor))
    _quantities(api, model, space, "Qto_SpaceBaseQuantities",
                {"NetFloorArea": area, "NetPerimeter": float(walls.length.sum()), "Height": height})

    products = []
    for i, (start, direction, length, footprint, is_wall) in enumerate(zip(
            plan_xy(walls.start), plan_xy(walls.direction), walls.length, footprints, walls.is_wall, strict=True)):
        if not is_wall:
            continue
        wall = api.root.create_entity(model, ifc_class="IfcWall", name=f"wall {i}", predefined_type="STANDARD")
        matrix = np.eye(4)
        matrix[:2, 0] = direction  # local x along the wall
        matrix[:2, 1] = (-direction[1], direction[0])  # local y into the room
        matrix[:2, 3] = start
        api.geometry.edit_object_placement(model, product=wall, matrix=matrix)
        local = (plan_xy(footprint) - start) @ matrix[:2, :2]  # footprint in the wall's (x, y)
        api.geometry.assign_representation(model, product=wall, representation=api.geometry.add_slab_representation(
            model, context=body, depth=height, polyline=_closed(local)))
        centre_y = -0.5 * thickness
        api.geometry.assign_representation(model, product=wall, representation=api.geometry.add_axis_representation(
            model, context=axis, axis=((0.0, centre_y), (float(length), centre_y))))
        _quantities(api, model, wall, "Qto_WallBaseQuantities",
                    {"Length": float(length), "Width": float(thickness), "Height": height})
        products.append(wall)
    api.spatial.assign_container(model, products=products, relating_structure=storey)
    return model


def _quantities(api, model, product, name: str, values: dict[str, float]) -> None:
    qto = api.pset.add_qto(model, product=product, name=name)
    api.pset.edit_qto(model, qto=qto, properties=values)


def write_ifc(plan: FloorPlan, path: str | os.PathLike, thickness: float = DEFAULT_WALL_THICKNESS_M) -> Path:
    """Write the plan's IFC model (:func:`plan_ifc`) to ``path`` atomically; returns the path.

    Raises:
        InputError: IfcOpenShell is missing, or the thickness is not positive (nothing is written then).
        GeometryError: see :func:`plan_ifc`.
    """
    model = plan_ifc(plan, thickness)
    model.header.file_name.name = Path(path).name  # else the STEP header names a scratch path
    with atomic_path(path) as tmp:
        model.write(str(tmp), format=".ifc")
    return Path(path)


__all__ = ["IFC_SCHEMA", "MISSING_MESSAGE", "plan_ifc", "require_ifcopenshell", "write_ifc"]
