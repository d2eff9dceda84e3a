"""SVG floor plan: an unmirrored drawing of a :class:`~gprcli.fusion.FloorPlan` in metres.

SVG's y axis points down, so a floor-plane point (X, Z) of view 0's frame is drawn at SVG user coordinates
``(x, y) = (X, -Z)`` in metres (:func:`gprcli.geometry.equirect.plan_xy`, then y negated): +X is to the right
and view 0's forward direction (+Z) is up. The drawing holds

- ``<path id="room">``: the room's floor, filled, its outline as one closed path (one ``M``/``L`` vertex per
  polygon vertex);
- ``<path id="walls">``: the edges that are walls the cameras saw, solid (one closed path when every edge is
  a wall, else a ``M``/``L`` run per stretch of walls); ``<path id="openings">``, dashed, and
  ``<path id="occlusions">``, dotted grey, the others (:mod:`gprcli.layout.edges`), where there are any;
- ``<g id="views">``: each view's own layout outline, faint and dashed;
- ``<g id="wall-lengths">``: one ``<text class="wall-length">`` per wall edge (:func:`gprcli.export.walls.plan_walls`),
  its length such as ``3.42 m``, centred on the wall just outside the room and rotated to run along it,
  never upside down;
- ``<g id="cameras">``: a dot, a heading tick (the view's +Z) and the view's number (0 for view 0, as in
  the room JSON's ``views``) per camera, each number placed where it covers no other number or camera;
- ``<g id="legend">``: number -> file name (long names shortened in the middle), in columns under the plan;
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
from gprcli.export.walls import edge_runs, format_length, plan_walls, reading_angle_deg
from gprcli.fusion import FloorPlan
from gprcli.geometry.equirect import plan_xy, rotate_xz
from gprcli.layout.edges import OCCLUSION, OPENING, WALL

SVG_NS = "http://www.w3.org/2000/svg"
# Per-view colours (RGB), shared with the PNG preview.
VIEW_COLOURS = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (255, 127, 14), (23, 190, 207)]


def to_sheet(points_xz: np.ndarray) -> np.ndarray:
    """Floor-plane points (..., 2) (X, Z), any unit -> drawing coordinates (..., 2) (x right, y down): (X, -Z)."""
    return plan_xy(points_xz) * np.array([1.0, -1.0])


# Legend entries keep at most this many characters of a file name (the middle goes).
LEGEND_NAME_CHARS = 32
# Text sizes: the font is this fraction of the plan's extent; the legend's font and row pitch are in fonts.
_FONT = 0.035
_LEGEND_FONT = 0.75
_LEGEND_ROW = 1.4
# A conservative width of one character, in font sizes, for laying out text on the sheet (the PNG's
# Hershey font is wider than SVG's sans-serif).
CHAR_WIDTH = 0.75


@dataclass(frozen=True)
class PlanSheet:
    """Where things go on a plan drawing, in drawing coordinates (metres, x right, y down).

    Attributes:
        x0, y0, width, height: the viewBox (plan, margin, header and footer).
        extent: the larger side of the plan's bounding box (m), at least 1 m; sizes derive from it.
        footer_y: y of the scale bar's baseline.
        scale_len: scale-bar length (m), a round number.
        legend_y: baseline of the legend's first row (under the notes).
        legend_columns: camera legend entries per row; entry i is in column i % columns, row i // columns.
        legend_column_width: width of one legend column (m).
    """

    x0: float
    y0: float
    width: float
    height: float
    extent: float
    footer_y: float
    scale_len: float
    legend_y: float = 0.0
    legend_columns: int = 1
    legend_column_width: float = 0.0

    @property
    def font(self) -> float:
        return _FONT * self.extent

    @property
    def stroke(self) -> float:
        return 0.008 * self.extent

    @property
    def legend_font(self) -> float:
        return _LEGEND_FONT * self.font

    @property
    def legend_row(self) -> float:
        """Baseline-to-baseline distance of legend rows."""
        return _LEGEND_ROW * self.legend_font

    @property
    def legend_x(self) -> float:
        """x of the legend's left edge (the scale bar's)."""
        return self.x0 + 0.08 * self.extent

    def legend_at(self, i: int) -> tuple[float, float]:
        """(x, baseline y) of legend entry i."""
        row, col = divmod(i, self.legend_columns)
        return self.legend_x + col * self.legend_column_width, self.legend_y + row * self.legend_row


def short_name(name: str, max_chars: int = LEGEND_NAME_CHARS) -> str:
    """``name`` cut to ``max_chars`` characters by dropping the middle (file names differ at the end)."""
    name = str(name)
    if len(name) <= max_chars:
        return name
    head = (max_chars - 3) // 3
    return name[:head] + "..." + name[len(name) - (max_chars - 3 - head):]


def camera_labels(plan: FloorPlan) -> list[str]:
    """The short label drawn at each camera: its view number, 0 for view 0 (the room JSON's order)."""
    return [str(i) for i in range(len(plan.poses))]


def legend_entries(plan: FloorPlan) -> list[tuple[str, str]]:
    """(camera label, shortened file name) per view, the legend's rows."""
    return [(label, short_name(name)) for label, name in zip(camera_labels(plan), plan.names, strict=True)]


def plan_sheet(plan: FloorPlan) -> PlanSheet:
    """Lay out a plan drawing: the bounds of the outline, view outlines and cameras, a margin (room for the
    wall lengths), a header for the forward arrow and a footer for the scale bar, the notes and the camera
    legend (in as many columns as fit the sheet's width). The sheet is at least as wide as the plan's
    larger side, so the notes fit under a narrow plan.
    """
    lo, hi = plan_bounds_m(plan)
    extent = max(float(np.max(hi - lo)), 1.0)
    margin, header = 0.08 * extent, 0.13 * extent
    pad = max(extent - float(hi[0] - lo[0]), 0.0) / 2
    x0 = float(lo[0]) - margin - pad
    y0 = -float(hi[1]) - margin - header
    width = float(hi[0] - lo[0]) + 2 * (margin + pad)
    footer_y = -float(lo[1]) + margin + 0.05 * extent
    scale_len = nice_length(0.3 * extent)

    f = _FONT * extent
    legend_font = _LEGEND_FONT * f
    entries = legend_entries(plan)
    chars = max((len(label) + 1 + len(name) for label, name in entries), default=1)
    column_width = chars * CHAR_WIDTH * legend_font + 2.0 * legend_font
    usable = width - 2 * 0.08 * extent
    columns = max(1, min(len(entries), int(usable // column_width)))
    rows = -(-len(entries) // columns)
    legend_y = footer_y + 4.3 * f
    bottom = legend_y + (rows - 1) * _LEGEND_ROW * legend_font + 1.5 * f
    height = bottom - y0
    return PlanSheet(x0, y0, width, height, extent, footer_y, scale_len, legend_y, columns, column_width)


def heading_ticks(plan: FloorPlan, length: float) -> tuple[np.ndarray, np.ndarray]:
    """Each camera's centre and the end of its heading tick (the view's +Z, ``length`` long), (V, 2) each,
    in drawing coordinates (metres, x right, y down)."""
    centres = to_sheet(plan.camera_positions * plan.camera_height_m)
    forward = np.array([rotate_xz(np.array([0.0, 1.0]), p.rotation_rad) for p in plan.poses]).reshape(-1, 2)
    return centres, centres + to_sheet(forward) * length


def tick_points(centres: np.ndarray, tips: np.ndarray) -> np.ndarray:
    """(3 V, 2) points along the ticks from ``centres`` to ``tips``: obstacles for :func:`place_labels`."""
    return np.concatenate([centres + t * (tips - centres) for t in (1 / 3, 2 / 3, 1.0)], axis=0)


def place_labels(
    anchors: np.ndarray, sizes: np.ndarray, clearance: float, bounds: tuple[float, float, float, float],
    obstacles: np.ndarray | None = None,
) -> np.ndarray:
    """Centres for labels next to points, so that no label covers another label or any of the points.

    Each label tries eight places round its point (right, left, above, below, then the diagonals), at
    ``clearance`` from it, then the same eight one and two label sizes further out, and takes the first
    that is free and inside ``bounds``; where none is, the one that overlaps least. Labels are placed in
    order, so earlier ones keep their first choice.

    Args:
        anchors: (N, 2) points (drawing coordinates).
        sizes: (N, 2) label box (width, height), same units.
        clearance: gap between a point and its label's box; points count as squares of this half-side.
        bounds: (x0, y0, x1, y1) the labels must stay within.
        obstacles: (M, 2) more points to keep clear of (the cameras' heading ticks, say).
    Returns:
        (N, 2) label box centres.
    """
    anchors = np.asarray(anchors, dtype=np.float64).reshape(-1, 2)
    sizes = np.asarray(sizes, dtype=np.float64).reshape(-1, 2)
    ring = np.array([(1, 0), (-1, 0), (0, -1), (0, 1), (1, -1), (-1, -1), (1, 1), (-1, 1)], dtype=np.float64)
    placed: list[np.ndarray] = []  # (x0, y0, x1, y1) of labels placed so far
    extra = np.zeros((0, 2)) if obstacles is None else np.asarray(obstacles, dtype=np.float64).reshape(-1, 2)
    dots = np.concatenate([anchors - clearance, anchors + clearance], axis=1)
    more = np.concatenate([extra - 0.5 * clearance, extra + 0.5 * clearance], axis=1)
    lo_b, hi_b = np.array(bounds[:2]), np.array(bounds[2:])
    out = np.zeros_like(anchors)
    for i, (a, size) in enumerate(zip(anchors, sizes, strict=True)):
        step = 0.5 * size + 1.5 * clearance
        centres = np.concatenate([a + ring * (step + r * size) for r in range(3)], axis=0)
        boxes = np.concatenate([centres - 0.5 * size, centres + 0.5 * size], axis=1)
        others = np.concatenate([np.delete(dots, i, axis=0), more, np.array(placed).reshape(-1, 4)], axis=0)
        w = np.clip(np.minimum(boxes[:, None, 2], others[None, :, 2])
                    - np.maximum(boxes[:, None, 0], others[None, :, 0]), 0, None)
        h = np.clip(np.minimum(boxes[:, None, 3], others[None, :, 3])
                    - np.maximum(boxes[:, None, 1], others[None, :, 1]), 0, None)
        overlap = (w * h).sum(axis=1)
        outside = np.clip(lo_b - boxes[:, :2], 0, None).sum(1) + np.clip(boxes[:, 2:] - hi_b, 0, None).sum(1)
        cost = overlap + outside * size.max() + 1e-12 * np.arange(len(centres))  # ties: the earlier place
        best = int(np.argmin(cost))
        out[i] = centres[best]
        placed.append(boxes[best])
    return out


def _fmt(v: float) -> str:
    s = f"{v:.4f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _points_attr(pts: np.ndarray) -> str:
    return " ".join(f"{_fmt(x)},{_fmt(y)}" for x, y in pts)


def walls_path_d(points: np.ndarray) -> str:
    """SVG path data of a closed ring: ``M x,y L x,y ... Z`` with one coordinate pair per vertex."""
    head, *rest = [f"{_fmt(x)},{_fmt(y)}" for x, y in points]
    return "M " + head + "".join(f" L {p}" for p in rest) + " Z"


def edges_path_d(points: np.ndarray, chosen: np.ndarray) -> str:
    """SVG path data of the chosen edges of a closed ring (:func:`gprcli.export.walls.edge_runs`): the
    closed ring when all are chosen, else one ``M x,y L x,y ...`` per stretch of them; "" if none."""
    parts = []
    for run, closed in edge_runs(chosen):
        if closed:
            return walls_path_d(points[run])
        head, *rest = [f"{_fmt(x)},{_fmt(y)}" for x, y in points[run]]
        parts.append("M " + head + "".join(f" L {p}" for p in rest))
    return " ".join(parts)


# Edge kind -> (stroke colour, width in strokes, dash pattern in strokes or None); path ids by kind.
EDGE_STYLES = {WALL: ("black", 2.0, None), OPENING: ("black", 1.2, (6.0, 3.0)), OCCLUSION: ("#888888", 1.0, (1.5, 2.5))}
EDGE_PATH_IDS = {WALL: "walls", OPENING: "openings", OCCLUSION: "occlusions"}


def _dashes(pattern: tuple[float, float] | None, sw: float) -> dict[str, str]:
    return {} if pattern is None else {"stroke-dasharray": " ".join(_fmt(p * sw) for p in pattern)}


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
        "id": "room", "d": walls_path_d(to_sheet(poly_m)), "fill": "#f3efe6", "fill-opacity": "0.6",
        "stroke": "none",
    })
    walls = plan_walls(plan)
    ring = to_sheet(walls.start)
    kinds = np.asarray(walls.kind)
    for kind, style in EDGE_STYLES.items():
        d = edges_path_d(ring, kinds == kind)
        if d:
            ET.SubElement(root, "path", {
                "id": EDGE_PATH_IDS[kind], "class": kind, "d": d, "fill": "none", "stroke-linejoin": "miter",
                "stroke-width": _fmt(style[1] * sw), **_dashes(style[2], sw), "stroke": style[0],
            })

    lengths = ET.SubElement(root, "g", {"id": "wall-lengths", "fill": "black", "text-anchor": "middle"})
    wall_font = 0.75 * f
    for i, (mid, d, n, length, kind) in enumerate(zip(walls.midpoint, walls.direction, walls.normal, walls.length,
                                                      walls.kind, strict=True)):
        if kind != WALL:
            continue  # an opening or an occlusion is not a wall: no length to build to
        label = format_length(length)
        # Shrink the text of a wall too short for it (down to a floor), so neighbours' labels stay apart.
        size = max(min(wall_font, 0.9 * length / (0.6 * len(label))), 0.3 * f)
        angle = float(reading_angle_deg(to_sheet(d)))
        up = np.array([np.sin(np.radians(angle)), -np.cos(np.radians(angle))])  # the text's "up" on the sheet
        centre = to_sheet(mid + n * (0.35 * f + sw)) + to_sheet(n) * 0.5 * size  # outside, clear of the wall
        base = centre - up * 0.35 * size  # the baseline lies below the digits' middle
        ET.SubElement(lengths, "text", {
            "id": f"wall-length-{i}", "class": "wall-length", "x": _fmt(base[0]), "y": _fmt(base[1]),
            "font-size": _fmt(size), "transform": f"rotate({_fmt(angle)} {_fmt(base[0])} {_fmt(base[1])})",
        }).text = label

    cams = ET.SubElement(root, "g", {"id": "cameras", "font-size": _fmt(f), "text-anchor": "middle"})
    labels = camera_labels(plan)
    centres, tips = heading_ticks(plan, 2.5 * f)
    boxes = np.array([[CHAR_WIDTH * f * len(t) * 0.8, f] for t in labels]).reshape(-1, 2)
    spots = place_labels(centres, boxes, 0.45 * f,
                         (sheet.x0, sheet.y0, sheet.x0 + sheet.width, sheet.footer_y - f), tick_points(centres, tips))
    for i, (name, c, tip, spot) in enumerate(zip(plan.names, centres, tips, spots, strict=True)):
        colour = _hex(VIEW_COLOURS[i % len(VIEW_COLOURS)])
        g = ET.SubElement(cams, "g", {"id": f"camera-{i}"})
        ET.SubElement(g, "title").text = str(name)
        ET.SubElement(g, "line", {"x1": _fmt(c[0]), "y1": _fmt(c[1]), "x2": _fmt(tip[0]), "y2": _fmt(tip[1]),
                                  "stroke": colour, "stroke-width": _fmt(sw)})
        ET.SubElement(g, "circle", {"cx": _fmt(c[0]), "cy": _fmt(c[1]), "r": _fmt(0.3 * f), "fill": colour})
        ET.SubElement(g, "text", {"x": _fmt(spot[0]), "y": _fmt(spot[1] + 0.35 * f), "fill": colour,
                                  "font-weight": "bold"}).text = labels[i]

    legend = ET.SubElement(root, "g", {"id": "legend", "font-size": _fmt(sheet.legend_font)})
    for i, (label, name) in enumerate(legend_entries(plan)):
        x, y = sheet.legend_at(i)
        colour = _hex(VIEW_COLOURS[i % len(VIEW_COLOURS)])
        ET.SubElement(legend, "text", {"id": f"legend-label-{i}", "x": _fmt(x), "y": _fmt(y), "fill": colour,
                                       "font-weight": "bold"}).text = label
        name_x = x + (len(label) + 1) * CHAR_WIDTH * sheet.legend_font
        ET.SubElement(legend, "text", {"id": f"legend-name-{i}", "x": _fmt(name_x), "y": _fmt(y),
                                       "fill": "#3c3c3c"}).text = name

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


__all__ = [
    "PlanSheet",
    "VIEW_COLOURS",
    "camera_labels",
    "heading_ticks",
    "legend_entries",
    "place_labels",
    "plan_sheet",
    "plan_svg",
    "short_name",
    "tick_points",
    "to_sheet",
    "walls_path_d",
    "write_svg",
]
