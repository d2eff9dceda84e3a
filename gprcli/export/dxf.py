"""DXF floor plan (ezdxf): the room in metres for CAD, unmirrored.

Coordinates are metres with DXF's math orientation (x right, y up), so a floor-plane point (X, Z) of view 0's
frame is DXF ``(x, y) = (X, Z)`` (:func:`gprcli.geometry.equirect.plan_xy`); view 0 looks along +y.
``$INSUNITS`` is 6 (metres). Layers:

- ``WALLS``: the edges that are walls the cameras saw: the room outline as one closed LWPOLYLINE when every
  edge is a wall, else an open LWPOLYLINE per stretch of walls (:mod:`gprcli.layout.edges`);
- ``OPENINGS`` (linetype DASHED) and ``OCCLUSIONS`` (DOT): the other edges, an open LWPOLYLINE per stretch,
  neither dimensioned;
- ``ROOM``: the room outline as a closed LWPOLYLINE plus a label (area, height) at its centroid;
- ``VIEWS``: each view's own layout outline, closed LWPOLYLINEs;
- ``DIMENSIONS``: one aligned DIMENSION per wall edge (:func:`gprcli.export.walls.plan_walls`) measuring it in
  metres, its dimension line outside the room, with ezdxf's rendered block so that any viewer shows it;
- ``CAMERAS``: a circle, a heading line (the view's +Z) and the view's number per camera (placed to cover
  no other number or camera), and under the plan the legend, one line ``"<number>  <file name>"`` per view;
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
from gprcli.export.svg import camera_labels, heading_ticks, place_labels, tick_points
from gprcli.export.walls import edge_runs, format_length, plan_walls
from gprcli.fusion import FloorPlan
from gprcli.geometry.equirect import plan_xy
from gprcli.layout.edges import OCCLUSION, OPENING, WALL

LAYERS = {"WALLS": 7, "OPENINGS": 7, "OCCLUSIONS": 8, "ROOM": 8, "DIMENSIONS": 3, "VIEWS": 9, "CAMERAS": 1,
          "NOTES": 7}  # name -> ACI colour
EDGE_LAYERS = {WALL: ("WALLS", "CONTINUOUS"), OPENING: ("OPENINGS", "DASHED"), OCCLUSION: ("OCCLUSIONS", "DOT")}
INSUNITS_METRES = 6


def plan_dxf(plan: FloorPlan) -> ezdxf.document.Drawing:
    """Build the DXF document of a plan (R2010; layers and frame in the module docstring)."""
    s = plan.camera_height_m
    poly = plan_xy(plan_outline(plan) * s)
    lo, hi = plan_bounds_m(plan)
    text_h = 0.03 * max(float(np.max(hi - lo)), 1.0)

    doc = ezdxf.new("R2010", setup=["linetypes"])
    doc.units = ezdxf.units.M
    doc.header["$INSUNITS"] = INSUNITS_METRES
    doc.header["$MEASUREMENT"] = 1  # metric
    linetypes = {layer: linetype for layer, linetype in EDGE_LAYERS.values()}
    for name, colour in LAYERS.items():
        doc.layers.add(name, color=colour, linetype=linetypes.get(name, "CONTINUOUS"))
    msp = doc.modelspace()

    walls = plan_walls(plan)
    ring = plan_xy(walls.start)
    kinds = np.asarray(walls.kind)
    for kind, (layer, _) in EDGE_LAYERS.items():
        for run, closed in edge_runs(kinds == kind):
            msp.add_lwpolyline([tuple(map(float, p)) for p in ring[run]], close=closed,
                               dxfattribs={"layer": layer, "const_width": 0.0})
    pts = [tuple(map(float, p)) for p in poly]
    msp.add_lwpolyline(pts, close=True, dxfattribs={"layer": "ROOM"})
    c = Polygon(poly).representative_point()
    label = f"area {abs(signed_area(poly)):.2f} m2, height {plan.height_m:.2f} m"
    msp.add_text(label, height=text_h, dxfattribs={"layer": "ROOM"}).set_placement(
        (c.x, c.y), align=TextEntityAlignment.MIDDLE_CENTER
    )

    _add_dimensions(msp, plan, text_h)

    for q in view_polygons(plan):
        if len(q):
            msp.add_lwpolyline([tuple(map(float, p)) for p in plan_xy(q * s)], close=True,
                               dxfattribs={"layer": "VIEWS"})

    labels = camera_labels(plan)
    # The drawing helpers think in drawing coordinates (y down): DXF's (x, y) is their (x, -y).
    flip = np.array([1.0, -1.0])
    centres, tips = heading_ticks(plan, 2.5 * text_h)
    sizes = np.array([[0.9 * text_h * len(t), text_h] for t in labels]).reshape(-1, 2)
    bounds = (float(lo[0]) - 5 * text_h, -float(hi[1]) - 5 * text_h, float(hi[0]) + 5 * text_h,
              -float(lo[1]) + 2 * text_h)
    spots = place_labels(centres, sizes, 0.7 * text_h, bounds, tick_points(centres, tips)) * flip
    for label, centre, tip, spot in zip(labels, centres * flip, tips * flip, spots, strict=True):
        msp.add_circle(tuple(map(float, centre)), radius=0.5 * text_h, dxfattribs={"layer": "CAMERAS"})
        msp.add_line(tuple(map(float, centre)), tuple(map(float, tip)), dxfattribs={"layer": "CAMERAS"})
        msp.add_text(label, height=text_h, dxfattribs={"layer": "CAMERAS"}).set_placement(
            tuple(map(float, spot)), align=TextEntityAlignment.MIDDLE_CENTER
        )

    y = float(lo[1] - 4 * text_h)
    msp.add_text(camera_height_note(plan), height=0.8 * text_h, dxfattribs={"layer": "NOTES"}).set_placement(
        (float(lo[0]), y)
    )
    for label, name in zip(labels, plan.names, strict=True):
        y -= 1.4 * text_h
        msp.add_text(f"{label}  {name}", height=0.8 * text_h, dxfattribs={"layer": "CAMERAS"}).set_placement(
            (float(lo[0]), y)
        )
    return doc


def _add_dimensions(msp, plan: FloorPlan, text_h: float) -> None:
    """An aligned DIMENSION per wall edge on layer DIMENSIONS: metres to the centimetre, offset out of the room."""
    walls = plan_walls(plan)
    style = {
        "dimtxt": 0.8 * text_h,  # text height
        "dimasz": 0.6 * text_h,  # arrow size
        "dimexo": 0.3 * text_h,  # extension lines start this far from the wall
        "dimexe": 0.3 * text_h,  # and run on past the dimension line by this much
        "dimgap": 0.2 * text_h,
        "dimdec": 2,
        "dimdsep": ord("."),
        "dimzin": 0,  # keep trailing zeros: 4.00 m
        "dimpost": "<> m",
        "dimtad": 1,  # text above the dimension line
        "dimlfac": 1.0,
    }
    for start, end, angle, length, is_wall in zip(plan_xy(walls.start), plan_xy(walls.end), walls.angle_deg,
                                                  walls.length, walls.is_wall, strict=True):
        if not is_wall:
            continue
        # add_aligned_dim puts the dimension line left of p1 -> p2 for a positive distance and its text along
        # p1 -> p2. The ring is counter-clockwise in (x, y) = (X, Z), room on the left: walls that run right
        # (or straight up) are measured from their start with the line on the right (outside); the others
        # from their end, so that no text is upside down, with the line on the left (outside again).
        forward = -90.0 + 1e-9 < angle <= 90.0 + 1e-9
        p1, p2 = (start, end) if forward else (end, start)
        # The text is the SVG's label, not ezdxf's own rounding of the measurement, which rounds a length of
        # 3.625 m up where Python's format rounds it to the even 3.62 m (ezdxf 1.4.5).
        msp.add_aligned_dim(
            p1=tuple(map(float, p1)), p2=tuple(map(float, p2)), distance=(-2.0 if forward else 2.0) * text_h,
            text=format_length(float(length)),
            dimstyle="Standard", override=style, dxfattribs={"layer": "DIMENSIONS"},
        ).render()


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
