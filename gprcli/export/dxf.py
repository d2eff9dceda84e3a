"""DXF floor plan (ezdxf): the room in metres for CAD, unmirrored.

Coordinates are metres with DXF's math orientation (x right, y up), so a floor-plane point (X, Z) of view 0's
frame is DXF ``(x, y) = (X, Z)`` (:func:`gprcli.geometry.equirect.plan_xy`); view 0 looks along +y.
``$INSUNITS`` is 6 (metres). Layers:

- ``WALLS``: the room outline as a closed LWPOLYLINE (the walls);
- ``ROOM``: the room outline as a closed LWPOLYLINE plus a label (area, height) at its centroid;
- ``VIEWS``: each view's own layout outline, closed LWPOLYLINEs;
- ``CAMERAS``: a circle, a heading line (the view's +Z) and the name per camera;
- ``NOTES``: the scale note (measured camera height or the 1.6 m default).
"""

from __future__ import annotations

import os
from pathlib import Path

import ezdxf
import numpy as np
from ezdxf.enums import TextEntityAlignment
from shapely.geometry import Polygon

from gprcli.atomic import atomic_path
from gprcli.export.room_json import (
    camera_height_note,
    plan_bounds_m,
    plan_outline,
    signed_area,
    view_polygons,
)
from gprcli.fusion import FloorPlan
from gprcli.geometry.equirect import plan_xy, rotate_xz

LAYERS = {"WALLS": 7, "ROOM": 8, "VIEWS": 9, "CAMERAS": 1, "NOTES": 7}  # name -> ACI colour
INSUNITS_METRES = 6


def plan_dxf(plan: FloorPlan) -> ezdxf.document.Drawing:
    """Build the DXF document of a plan (R2010; layers and frame in the module docstring)."""
    s = plan.camera_height_m
    poly = plan_xy(plan_outline(plan) * s)
    lo, hi = plan_bounds_m(plan)
    text_h = 0.03 * max(float(np.max(hi - lo)), 1.0)

    doc = ezdxf.new("R2010")
    doc.units = ezdxf.units.M
    doc.header["$INSUNITS"] = INSUNITS_METRES
    doc.header["$MEASUREMENT"] = 1  # metric
    for name, colour in LAYERS.items():
        doc.layers.add(name, color=colour)
    msp = doc.modelspace()

    pts = [tuple(map(float, p)) for p in poly]
    msp.add_lwpolyline(pts, close=True, dxfattribs={"layer": "WALLS", "const_width": 0.0})
    msp.add_lwpolyline(pts, close=True, dxfattribs={"layer": "ROOM"})
    c = Polygon(poly).representative_point()
    label = f"area {abs(signed_area(poly)):.2f} m2, height {plan.height_m:.2f} m"
    msp.add_text(label, height=text_h, dxfattribs={"layer": "ROOM"}).set_placement(
        (c.x, c.y), align=TextEntityAlignment.MIDDLE_CENTER
    )

    for q in view_polygons(plan):
        if len(q):
            msp.add_lwpolyline([tuple(map(float, p)) for p in plan_xy(q * s)], close=True,
                               dxfattribs={"layer": "VIEWS"})

    for name, pose in zip(plan.names, plan.poses, strict=True):
        centre = plan_xy(pose.t * s)
        tip = centre + plan_xy(rotate_xz(np.array([0.0, 1.0]), pose.rotation_rad)) * 2.5 * text_h
        msp.add_circle(tuple(map(float, centre)), radius=0.5 * text_h, dxfattribs={"layer": "CAMERAS"})
        msp.add_line(tuple(map(float, centre)), tuple(map(float, tip)), dxfattribs={"layer": "CAMERAS"})
        msp.add_text(str(name), height=text_h, dxfattribs={"layer": "CAMERAS"}).set_placement(
            (float(centre[0] + 0.8 * text_h), float(centre[1] - 1.5 * text_h))
        )

    msp.add_text(camera_height_note(plan), height=0.8 * text_h, dxfattribs={"layer": "NOTES"}).set_placement(
        (float(lo[0]), float(lo[1] - 3 * text_h))
    )
    return doc


def write_dxf(plan: FloorPlan, path: str | os.PathLike) -> Path:
    """Write the plan's DXF (metres, ``$INSUNITS`` 6, unmirrored) atomically; returns the path.

    Raises:
        GeometryError, InputError: the plan cannot be drawn (see
            :func:`gprcli.export.room_json.plan_outline`).
    """
    doc = plan_dxf(plan)
    with atomic_path(path) as tmp:
        doc.saveas(tmp)
    return Path(path)
