"""Raster preview of a floor plan (OpenCV): the same sheet as the SVG, for a person to look at.

Frame as in :mod:`gprcli.export.svg`: a floor-plane point (X, Z) of view 0's frame lands at image column
``(X - x0) k`` and row ``(-Z - y0) k`` (k pixels per metre), so +X is right and view 0's forward (+Z) is up;
the plan is unmirrored.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
from shapely.geometry import LinearRing, Polygon

from gprcli.atomic import write_bytes
from gprcli.errors import InputError
from gprcli.export.room_json import camera_height_note, plan_outline, signed_area, view_polygons
from gprcli.export.svg import (
    CHAR_WIDTH,
    VIEW_COLOURS,
    camera_labels,
    heading_ticks,
    legend_entries,
    place_labels,
    plan_sheet,
    tick_points,
    to_sheet,
)
from gprcli.export.walls import edge_runs, format_length, plan_walls, reading_angle_deg
from gprcli.fusion import FloorPlan
from gprcli.layout.edges import OCCLUSION, OPENING, WALL

_SHIFT = 4  # OpenCV sub-pixel bits
_ONE = 1 << _SHIFT
FLOOR_RGB = (243, 239, 230)


_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _ascii(text: str) -> str:
    return text.encode("ascii", "replace").decode("ascii")


def _text_box(text: str, scale: float) -> tuple[int, int, int]:
    """(width, height above the baseline, depth below it) of ``text`` in pixels."""
    (w, h), base = cv2.getTextSize(_ascii(text), _FONT, scale, 1)
    return w, h, base


def _rotated_text_corners(centre: np.ndarray, size: tuple[int, int], angle_deg: float) -> np.ndarray:
    """(4, 2) pixel corners of a (width, height) box centred at ``centre``, rotated clockwise on the image."""
    a = np.radians(angle_deg)
    along, across = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    w, h = size
    signs = np.array([(-1, -1), (1, -1), (1, 1), (-1, 1)], dtype=np.float64)
    return centre + signs[:, :1] * along * w / 2 + signs[:, 1:] * across * h / 2


def _draw_rotated_text(img: np.ndarray, text: str, centre: np.ndarray, angle_deg: float,
                       colour: tuple[int, int, int], scale: float) -> None:
    """Draw ``text`` centred at ``centre`` (pixels), its baseline turned ``angle_deg`` clockwise, in place."""
    w, h, base = _text_box(text, scale)
    pad = 2
    stamp = np.zeros((h + base + 2 * pad, w + 2 * pad), dtype=np.uint8)
    cv2.putText(stamp, _ascii(text), (pad, pad + h), _FONT, scale, 255, 1, cv2.LINE_AA)
    sh, sw = stamp.shape
    corners = _rotated_text_corners(np.asarray(centre, dtype=np.float64), (sw, sh), angle_deg)
    x0, y0 = np.floor(corners.min(axis=0)).astype(int)
    x1, y1 = np.ceil(corners.max(axis=0)).astype(int) + 1
    # Rotate the stamp about its centre and move that centre onto ``centre`` in the region's frame.
    m = cv2.getRotationMatrix2D(((sw - 1) / 2, (sh - 1) / 2), -angle_deg, 1.0)
    m[:, 2] += np.asarray(centre) - (x0, y0) - ((sw - 1) / 2, (sh - 1) / 2)
    alpha = cv2.warpAffine(stamp, m, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR).astype(np.float32) / 255
    # Clip the region to the image.
    ix0, iy0 = max(x0, 0), max(y0, 0)
    ix1, iy1 = min(x1, img.shape[1]), min(y1, img.shape[0])
    if ix0 >= ix1 or iy0 >= iy1:
        return
    a = alpha[iy0 - y0:iy1 - y0, ix0 - x0:ix1 - x0, None]
    region = img[iy0:iy1, ix0:ix1].astype(np.float32)
    img[iy0:iy1, ix0:ix1] = np.round(region * (1 - a) + np.asarray(colour, np.float32) * a).astype(np.uint8)


# Edge kind -> (RGB colour, width in strokes, (dash, gap) in strokes or None for a solid line), as the SVG.
EDGE_DRAWING = {WALL: ((0, 0, 0), 2, None), OPENING: ((0, 0, 0), 1, (6.0, 3.0)),
                OCCLUSION: ((136, 136, 136), 1, (1.5, 2.5))}


def _dashed_line(img: np.ndarray, a: np.ndarray, b: np.ndarray, colour, thick: int, pattern: np.ndarray) -> None:
    """A dashed segment from ``a`` to ``b`` (fixed-point pixels, ``_SHIFT`` bits), ``pattern`` (dash, gap)
    in the same units, drawn in place."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    length = float(np.linalg.norm(b - a))
    period = float(pattern.sum())
    if length <= 0 or period <= 0:
        return
    u = (b - a) / length
    for s in np.arange(0.0, length, period):
        p, q = a + u * s, a + u * min(s + float(pattern[0]), length)
        cv2.line(img, tuple(np.round(p).astype(int)), tuple(np.round(q).astype(int)), colour, max(thick, 1),
                 cv2.LINE_AA, _SHIFT)


def plan_image(plan: FloorPlan, size: int = 1000) -> np.ndarray:
    """Draw the plan: (H, W, 3) uint8 **RGB**, the longer side ``size`` pixels.

    Walls black on a light floor, openings dashed and occlusions dotted grey (:mod:`gprcli.layout.edges`),
    the walls with their lengths along them outside the room where a label fits
    the wall without covering another; each view's layout outline faint in its colour; cameras as dots
    with a heading tick (the view's +Z) and their number (placed to cover no other number or camera); a
    scale bar in metres with the camera-height note; the legend of numbers and file names; an arrow for
    view 0's forward direction in the top-left corner.
    """
    if size < 64:
        raise InputError(f"preview size must be at least 64 pixels, got {size}")
    sheet = plan_sheet(plan)
    k = size / max(sheet.width, sheet.height)
    w, h = int(round(sheet.width * k)), int(round(sheet.height * k))
    img = np.full((h, w, 3), 255, dtype=np.uint8)
    origin = np.array([sheet.x0, sheet.y0])

    def px(points_sheet: np.ndarray) -> np.ndarray:
        return np.round((np.asarray(points_sheet) - origin) * k * _ONE).astype(np.int32)

    def line(a, b, colour, thick):
        cv2.line(img, tuple(px(a)), tuple(px(b)), colour, thick, cv2.LINE_AA, _SHIFT)

    def text(s, at, colour, scale):
        p = np.round((np.asarray(at) - origin) * k).astype(int)
        cv2.putText(img, _ascii(s), (int(p[0]), int(p[1])), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1,
                    cv2.LINE_AA)

    f = sheet.font
    font_scale = max(f * k / 22.0, 0.35)
    thick = max(int(round(sheet.stroke * k)), 1)
    poly_m = plan_outline(plan) * plan.camera_height_m
    walls = px(to_sheet(poly_m))
    cv2.fillPoly(img, [walls], FLOOR_RGB, cv2.LINE_AA, _SHIFT)

    for i, q in enumerate(view_polygons(plan)):
        if len(q):
            faint = tuple(int(255 - 0.5 * (255 - c)) for c in VIEW_COLOURS[i % len(VIEW_COLOURS)])
            cv2.polylines(img, [px(to_sheet(q * plan.camera_height_m))], True, faint, thick, cv2.LINE_AA, _SHIFT)
    edges = plan_walls(plan)
    ring = px(to_sheet(edges.start))
    for kind, (colour, width, pattern) in EDGE_DRAWING.items():
        for run, closed in edge_runs(np.asarray(edges.kind) == kind):
            if pattern is None:
                cv2.polylines(img, [ring[run]], closed, colour, int(width * thick), cv2.LINE_AA, _SHIFT)
                continue
            for a, b in zip(ring[run][:-1], ring[run][1:], strict=True):
                _dashed_line(img, a, b, colour, int(width * thick), np.asarray(pattern) * thick * _ONE)

    _draw_wall_lengths(img, plan, sheet, k, origin, 0.75 * font_scale)

    labels = camera_labels(plan)
    centres, tips = heading_ticks(plan, 2.5 * f)
    label_scale = 1.1 * font_scale
    boxes = np.array([_text_box(t, label_scale)[:2] for t in labels], dtype=np.float64).reshape(-1, 2) / k
    spots = place_labels(centres, boxes + 0.1 * f, 0.45 * f,
                         (sheet.x0, sheet.y0, sheet.x0 + sheet.width, sheet.footer_y - f), tick_points(centres, tips))
    for i, (c, tip) in enumerate(zip(centres, tips, strict=True)):
        colour = VIEW_COLOURS[i % len(VIEW_COLOURS)]
        line(c, tip, colour, thick)
        cv2.circle(img, tuple(px(c)), int(round(0.3 * f * k * _ONE)), colour, -1, cv2.LINE_AA, _SHIFT)
    for i, (label, spot) in enumerate(zip(labels, spots, strict=True)):
        tw, th, _ = _text_box(label, label_scale)
        at = (spot - origin) * k + (-tw / 2, th / 2)
        cv2.putText(img, label, (int(round(at[0])), int(round(at[1]))), _FONT, label_scale,
                    VIEW_COLOURS[i % len(VIEW_COLOURS)], max(thick, 2), cv2.LINE_AA)

    legend_scale = 0.75 * font_scale
    for i, (label, name) in enumerate(legend_entries(plan)):
        x, y = sheet.legend_at(i)
        text(label, (x, y), VIEW_COLOURS[i % len(VIEW_COLOURS)], legend_scale)
        text(name, (x + (len(label) + 1) * CHAR_WIDTH * sheet.legend_font, y), (60, 60, 60), legend_scale)

    bx, by, L = sheet.x0 + 0.08 * sheet.extent, sheet.footer_y, sheet.scale_len
    line((bx, by), (bx + L, by), (0, 0, 0), thick)
    line((bx, by - 0.4 * f), (bx, by), (0, 0, 0), thick)
    line((bx + L, by - 0.4 * f), (bx + L, by), (0, 0, 0), thick)
    text(f"{L:g} m", (bx + L + 0.5 * f, by + 0.35 * f), (0, 0, 0), font_scale)
    area = abs(signed_area(poly_m))
    grey = (60, 60, 60)
    text(camera_height_note(plan), (bx, by + 1.8 * f), grey, 0.75 * font_scale)
    text(f"area {area:.2f} m^2, floor to ceiling {plan.height_m:.2f} m", (bx, by + 2.9 * f), grey,
         0.75 * font_scale)

    ax, ay = sheet.x0 + 0.05 * sheet.extent, sheet.y0 + 0.11 * sheet.extent
    cv2.arrowedLine(img, tuple(px((ax, ay))), tuple(px((ax, ay - 2.6 * f))), (0, 0, 0), thick, cv2.LINE_AA,
                    _SHIFT, 0.3)
    text("+Z: view 0 forward", (ax + 0.6 * f, ay - 0.8 * f), (0, 0, 0), 0.75 * font_scale)
    return img


def _draw_wall_lengths(img: np.ndarray, plan: FloorPlan, sheet, k: float, origin: np.ndarray,
                       scale: float) -> None:
    """Each wall's length along it, outside the room, longest walls first; a label that is longer than
    its wall, leaves the picture, would cover a label already drawn or crosses a wall (another part of a
    room that turns back on itself) is left out (the SVG has them all).
    """
    walls = plan_walls(plan)
    gap = (0.35 * sheet.font + sheet.stroke) * k  # pixels between the wall's centre line and the label
    outline = LinearRing((to_sheet(np.asarray(walls.start)) - origin) * k)
    taken: list[Polygon] = []
    frame = Polygon([(0, 0), (img.shape[1], 0), (img.shape[1], img.shape[0]), (0, img.shape[0])])
    for i in np.argsort(-walls.length, kind="stable"):
        if not walls.is_wall[i]:
            continue  # an opening or an occlusion has no length to build to
        label = format_length(walls.length[i])
        w, h, base = _text_box(label, scale)
        if w > 0.95 * walls.length[i] * k:
            continue
        angle = float(reading_angle_deg(to_sheet(walls.direction[i])))
        out = to_sheet(walls.normal[i])
        centre = (to_sheet(walls.midpoint[i]) - origin) * k + out * (gap + 0.5 * (h + base))
        box = Polygon(_rotated_text_corners(centre, (w + 4, h + base + 4), angle))
        if not frame.contains(box) or box.intersects(outline) or any(box.intersects(t) for t in taken):
            continue
        taken.append(box)
        _draw_rotated_text(img, label, centre, angle, (0, 0, 0), scale)


def render_plan_png(plan: FloorPlan, path: str | os.PathLike, size: int = 1000) -> Path:
    """Write :func:`plan_image` as a PNG (or any OpenCV format by suffix) atomically; returns the path.

    Raises:
        InputError: OpenCV cannot encode an image with that suffix.
    """
    path = Path(path)
    image = cv2.cvtColor(plan_image(plan, size), cv2.COLOR_RGB2BGR)
    try:
        ok, buf = cv2.imencode(path.suffix or ".png", image)
    except cv2.error:
        ok = False
    if not ok:
        raise InputError(f"cannot encode a plan image as {path.suffix!r} for {path}")
    write_bytes(path, buf.tobytes())
    return path
