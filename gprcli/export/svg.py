"""SVG floor plan: an unmirrored drawing of a :class:`~gprcli.fusion.FloorPlan` in metres.

SVG's y axis points down, so a floor-plane point (X, Z) of view 0's frame is drawn at SVG user coordinates
``(x, y) = (X, -Z)`` in metres (:func:`gprcli.geometry.equirect.plan_xy`, then y negated): +X is to the right
and view 0's forward direction (+Z) is up. The drawing holds

- ``<path id="walls">``: the room outline as one closed path (one ``M``/``L`` vertex per polygon vertex);
- ``<g id="views">``: each view's own layout outline, faint and dashed;
- ``<g id="cameras">``: a dot, a heading tick (the view's +Z) and the name per camera;
- ``<g id="scale-bar">`` in metres and ``<text id="scale-note">`` saying whether the camera height that
  converts camera heights to metres was measured or is the 1.6 m default;
- ``<g id="forward-arrow">``: view 0's forward direction.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gprcli.atomic import write_text
from gprcli.export.room_json import (
    camera_height_note,
    nice_length,
    plan_bounds_m,
    plan_outline,
    signed_area,
    view_polygons,
)
from gprcli.fusion import FloorPlan
from gprcli.geometry.equirect import plan_xy, rotate_xz

SVG_NS = "http://www.w3.org/2000/svg"
# Per-view colours (RGB), shared with the PNG preview.
VIEW_COLOURS = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (255, 127, 14), (23, 190, 207)]


def to_sheet(points_xz: np.ndarray) -> np.ndarray:
    """Floor-plane points (..., 2) (X, Z), any unit -> drawing coordinates (..., 2) (x right, y down): (X, -Z)."""
    return plan_xy(points_xz) * np.array([1.0, -1.0])


@dataclass(frozen=True)
class PlanSheet:
    """Where things go on a plan drawing, in drawing coordinates (metres, x right, y down).

    Attributes:
        x0, y0, width, height: the viewBox (plan, margin, header and footer).
        extent: the larger side of the plan's bounding box (m), at least 1 m; sizes derive from it.
        footer_y: y of the scale bar's baseline.
        scale_len: scale-bar length (m), a round number.
    """

    x0: float
    y0: float
    width: float
    height: float
    extent: float
    footer_y: float
    scale_len: float

    @property
    def font(self) -> float:
        return 0.035 * self.extent

    @property
    def stroke(self) -> float:
        return 0.008 * self.extent


def plan_sheet(plan: FloorPlan) -> PlanSheet:
    """Lay out a plan drawing: the bounds of the outline, view outlines and cameras, a margin, a header for
    the forward arrow and a footer for the scale bar and notes. The sheet is at least as wide as the plan's
    larger side, so the notes fit under a narrow plan.
    """
    lo, hi = plan_bounds_m(plan)
    extent = max(float(np.max(hi - lo)), 1.0)
    margin, header, footer = 0.06 * extent, 0.13 * extent, 0.2 * extent
    pad = max(extent - float(hi[0] - lo[0]), 0.0) / 2
    x0 = float(lo[0]) - margin - pad
    y0 = -float(hi[1]) - margin - header
    width = float(hi[0] - lo[0]) + 2 * (margin + pad)
    height = float(hi[1] - lo[1]) + 2 * margin + header + footer
    footer_y = -float(lo[1]) + margin + 0.25 * footer
    scale_len = nice_length(0.3 * extent)
    return PlanSheet(x0, y0, width, height, extent, footer_y, scale_len)


def _fmt(v: float) -> str:
    s = f"{v:.4f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _points_attr(pts: np.ndarray) -> str:
    return " ".join(f"{_fmt(x)},{_fmt(y)}" for x, y in pts)


def walls_path_d(points: np.ndarray) -> str:
    """SVG path data of a closed ring: ``M x,y L x,y ... Z`` with one coordinate pair per vertex."""
    head, *rest = [f"{_fmt(x)},{_fmt(y)}" for x, y in points]
    return "M " + head + "".join(f" L {p}" for p in rest) + " Z"


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def plan_svg(plan: FloorPlan) -> str:
    """The SVG document of a plan (see the module docstring for its content and frame)."""
    poly_m = plan_outline(plan) * plan.camera_height_m
    sheet = plan_sheet(plan)
    f, sw = sheet.font, sheet.stroke
    area = abs(signed_area(poly_m))

    ET.register_namespace("", SVG_NS)
    px_per_m = 1000.0 / max(sheet.width, sheet.height)
    root = ET.Element(
        f"{{{SVG_NS}}}svg",
        {
            "version": "1.1",
            "viewBox": " ".join(_fmt(v) for v in (sheet.x0, sheet.y0, sheet.width, sheet.height)),
            "width": _fmt(sheet.width * px_per_m),
            "height": _fmt(sheet.height * px_per_m),
            "font-family": "sans-serif",
        },
    )
    ET.SubElement(root, "title").text = "gprcli floor plan"
    ET.SubElement(root, "desc").text = (
        f"Units: metres. x = X (right), y = -Z (view 0 forward is up); unmirrored plan. "
        f"Room area {area:.2f} m2, floor-to-ceiling height {plan.height_m:.2f} m. {camera_height_note(plan)}."
    )
    ET.SubElement(root, "rect", {
        "x": _fmt(sheet.x0), "y": _fmt(sheet.y0), "width": _fmt(sheet.width), "height": _fmt(sheet.height),
        "fill": "white",
    })

    views = ET.SubElement(root, "g", {"id": "views", "fill": "none", "stroke-width": _fmt(sw * 0.6),
                                      "stroke-dasharray": f"{_fmt(4 * sw)} {_fmt(2 * sw)}", "opacity": "0.5"})
    for i, q in enumerate(view_polygons(plan)):
        if len(q):
            ET.SubElement(views, "polygon", {
                "id": f"view-{i}", "stroke": _hex(VIEW_COLOURS[i % len(VIEW_COLOURS)]),
                "points": _points_attr(to_sheet(q * plan.camera_height_m)),
            })

    ET.SubElement(root, "path", {
        "id": "walls", "d": walls_path_d(to_sheet(poly_m)), "fill": "#f3efe6", "fill-opacity": "0.6",
        "stroke": "black", "stroke-width": _fmt(2 * sw), "stroke-linejoin": "miter",
    })

    cams = ET.SubElement(root, "g", {"id": "cameras", "font-size": _fmt(f)})
    for i, (name, pose) in enumerate(zip(plan.names, plan.poses, strict=True)):
        colour = _hex(VIEW_COLOURS[i % len(VIEW_COLOURS)])
        c = to_sheet(pose.t * plan.camera_height_m)
        tip = c + to_sheet(rotate_xz(np.array([0.0, 1.0]), pose.rotation_rad)) * 2.5 * f
        g = ET.SubElement(cams, "g", {"id": f"camera-{i}"})
        ET.SubElement(g, "line", {"x1": _fmt(c[0]), "y1": _fmt(c[1]), "x2": _fmt(tip[0]), "y2": _fmt(tip[1]),
                                  "stroke": colour, "stroke-width": _fmt(sw)})
        ET.SubElement(g, "circle", {"cx": _fmt(c[0]), "cy": _fmt(c[1]), "r": _fmt(0.3 * f), "fill": colour})
        ET.SubElement(g, "text", {"x": _fmt(c[0] + 0.5 * f), "y": _fmt(c[1] + 1.2 * f), "fill": colour}).text = (
            str(name)
        )

    # Scale bar with end ticks, in the footer below the plan.
    bar = ET.SubElement(root, "g", {"id": "scale-bar", "stroke": "black", "stroke-width": _fmt(sw),
                                    "font-size": _fmt(f)})
    bx, by, L = sheet.x0 + 0.08 * sheet.extent, sheet.footer_y, sheet.scale_len
    for x1, y1, x2, y2 in ((bx, by, bx + L, by), (bx, by - 0.4 * f, bx, by), (bx + L, by - 0.4 * f, bx + L, by)):
        ET.SubElement(bar, "line", {"x1": _fmt(x1), "y1": _fmt(y1), "x2": _fmt(x2), "y2": _fmt(y2)})
    ET.SubElement(bar, "text", {"x": _fmt(bx + L + 0.5 * f), "y": _fmt(by + 0.35 * f), "stroke": "none"}).text = (
        f"{_fmt(L)} m"
    )
    notes = ET.SubElement(root, "g", {"id": "notes", "font-size": _fmt(0.75 * f), "fill": "#3c3c3c"})
    ET.SubElement(notes, "text", {"id": "scale-note", "x": _fmt(bx), "y": _fmt(by + 1.8 * f)}).text = (
        camera_height_note(plan)
    )
    ET.SubElement(notes, "text", {"id": "room-note", "x": _fmt(bx), "y": _fmt(by + 2.9 * f)}).text = (
        f"area {area:.2f} m\u00b2, floor to ceiling {plan.height_m:.2f} m"
    )

    # View 0's forward direction (+Z, up on the sheet), in the header above the plan's top-left corner.
    ax, ay = sheet.x0 + 0.05 * sheet.extent, sheet.y0 + 0.11 * sheet.extent
    arrow = ET.SubElement(root, "g", {"id": "forward-arrow", "font-size": _fmt(0.75 * f)})
    ET.SubElement(arrow, "line", {"x1": _fmt(ax), "y1": _fmt(ay), "x2": _fmt(ax), "y2": _fmt(ay - 2 * f),
                                  "stroke": "black", "stroke-width": _fmt(sw)})
    head = np.array([[ax, ay - 2.6 * f], [ax - 0.35 * f, ay - 1.8 * f], [ax + 0.35 * f, ay - 1.8 * f]])
    ET.SubElement(arrow, "polygon", {"points": _points_attr(head), "fill": "black"})
    ET.SubElement(arrow, "text", {"x": _fmt(ax + 0.6 * f), "y": _fmt(ay - 0.8 * f)}).text = "+Z: view 0 forward"

    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_svg(plan: FloorPlan, path: str | os.PathLike) -> Path:
    """Write the plan's SVG (metres, unmirrored, see the module docstring) atomically; returns the path.

    Raises:
        GeometryError, InputError: the plan cannot be drawn (see
            :func:`gprcli.export.room_json.plan_outline`).
    """
    write_text(path, plan_svg(plan))
    return Path(path)


__all__ = ["PlanSheet", "VIEW_COLOURS", "plan_sheet", "plan_svg", "to_sheet", "walls_path_d", "write_svg"]
