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

from gprcli.atomic import write_bytes
from gprcli.errors import InputError
from gprcli.export.room_json import camera_height_note, plan_outline, signed_area, view_polygons
from gprcli.export.svg import VIEW_COLOURS, plan_sheet, to_sheet
from gprcli.fusion import FloorPlan
from gprcli.geometry.equirect import rotate_xz

_SHIFT = 4  # OpenCV sub-pixel bits
_ONE = 1 << _SHIFT
FLOOR_RGB = (243, 239, 230)


def _ascii(text: str) -> str:
    return text.encode("ascii", "replace").decode("ascii")


def plan_image(plan: FloorPlan, size: int = 1000) -> np.ndarray:
    """Draw the plan: (H, W, 3) uint8 **RGB**, the longer side ``size`` pixels.

    Walls black on a light floor, each view's layout outline faint in its colour, cameras as dots with a
    heading tick (the view's +Z) and their names, a scale bar in metres with the camera-height note, and an
    arrow for view 0's forward direction in the top-left corner.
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
    cv2.polylines(img, [walls], True, (0, 0, 0), 2 * thick, cv2.LINE_AA, _SHIFT)

    for i, (name, pose) in enumerate(zip(plan.names, plan.poses, strict=True)):
        colour = VIEW_COLOURS[i % len(VIEW_COLOURS)]
        c = to_sheet(pose.t * plan.camera_height_m)
        tip = c + to_sheet(rotate_xz(np.array([0.0, 1.0]), pose.rotation_rad)) * 2.5 * f
        line(c, tip, colour, thick)
        cv2.circle(img, tuple(px(c)), int(round(0.3 * f * k * _ONE)), colour, -1, cv2.LINE_AA, _SHIFT)
        text(str(name), c + np.array([0.5 * f, 1.2 * f]), colour, font_scale)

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
