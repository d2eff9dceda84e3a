"""Pictures to look at instead of numbers: boundaries on panoramas, correspondences, top-down plans.

Everything draws with OpenCV on uint8 **RGB** images (H, W, 3); :func:`write_png` converts to BGR on write.
Panorama coordinates come from :mod:`gprcli.geometry.equirect` (u -> column, v -> row). Plans are drawn
unmirrored: a floor-plane point (X, Z) of view A's (view 0's) frame goes to image coordinates (X, -Z)
(:func:`gprcli.export.svg.to_sheet`), so +X is right and A's forward direction (+Z, the panorama centre
u = 0.5) is up.

- :func:`draw_boundaries`: ceiling and floor boundary lines on a panorama, wrap-aware.
- :func:`pair_figure`: two panoramas, their boundaries, covisible spans, sample correspondences and a plan.
- :func:`inspect_pair`: that figure for a ZInD pair's ground truth, written to a PNG.
- :func:`reconstruction_figure`: every panorama of a reconstruction with its boundaries, and the fused plan.
- :func:`layout_figure`: one panorama with its room's outline drawn back on it, and the room's plan.

Plans label cameras with their view numbers (0 for view 0) and list number -> file name in a legend, so
that labels stay inside the picture and apart at any number of views.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from shapely.ops import unary_union

from gprcli.atomic import atomic_path
from gprcli.data.zind import Pair
from gprcli.errors import DataError, GeometryError, InputError
from gprcli.export.room_json import nice_length
from gprcli.export.svg import VIEW_COLOURS, short_name, to_sheet
from gprcli.fusion import FloorPlan, clean_polygon
from gprcli.geometry.equirect import (
    boundary_v_to_depth,
    column_to_u,
    depth_to_boundary_v,
    depth_to_points,
    points_to_depth,
    rotate_xz,
    u_to_column,
    v_to_row,
)
from gprcli.geometry.polygon import horizon_depth, to_shapely
from gprcli.geometry.pose import Pose
from gprcli.image import read_panorama
from gprcli.layout import layout_from_boundaries
from gprcli.types import Prediction

Colour = tuple[int, int, int]

PREDICTION_COLOUR: Colour = (255, 215, 0)  # yellow
GT_COLOUR: Colour = (0, 230, 118)  # green
COVISIBLE_COLOUR: Colour = (0, 200, 90)
NOT_COVISIBLE_COLOUR: Colour = (70, 70, 70)
FEATURE_COLOURS: dict[str, Colour] = {
    "doors": (230, 120, 0), "windows": (0, 150, 230), "openings": (180, 0, 180),
}
INSPECT_SIZE = (1024, 512)  # (W, H) panoramas are read at for inspection

_SHIFT = 4  # OpenCV sub-pixel bits
_ONE = 1 << _SHIFT
_FONT = cv2.FONT_HERSHEY_SIMPLEX


# --------------------------------------------------------------------------------------------------
# Small drawing helpers
# --------------------------------------------------------------------------------------------------
def to_uint8(image: np.ndarray) -> np.ndarray:
    """A panorama as a new contiguous uint8 RGB (H, W, 3) array.

    Float images are taken to be in [0, 1] (as :func:`gprcli.image.read_panorama` returns them); uint8
    images are copied.

    Raises:
        InputError: not an (H, W, 3) image of uint8 or float values.
    """
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3:
        raise InputError(f"expected an (H, W, 3) RGB image, got shape {image.shape}")
    if image.dtype == np.uint8:
        return np.ascontiguousarray(image).copy()
    if np.issubdtype(image.dtype, np.floating):
        return np.ascontiguousarray(np.clip(np.round(image * 255.0), 0, 255).astype(np.uint8))
    raise InputError(f"expected a uint8 or float image, got dtype {image.dtype}")


def _fixed(points: np.ndarray) -> np.ndarray:
    """Float pixel coordinates (..., 2) -> OpenCV fixed-point int32 with ``_SHIFT`` fractional bits."""
    return np.round(np.asarray(points, dtype=np.float64) * _ONE).astype(np.int32)


def _thickness(width: int) -> int:
    return max(1, int(round(width / 512)))


def _text(img: np.ndarray, s: str, at: tuple[float, float], colour: Colour, scale: float = 0.5,
          background: Colour | None = (0, 0, 0)) -> None:
    """Text with its baseline's left end at ``at`` (pixels), on a filled box for legibility."""
    s = s.encode("ascii", "replace").decode("ascii")
    thick = max(1, int(round(scale * 2)))
    (w, h), base = cv2.getTextSize(s, _FONT, scale, thick)
    x, y = int(round(at[0])), int(round(at[1]))
    if background is not None:
        cv2.rectangle(img, (x - 3, y - h - 3), (x + w + 3, y + base + 1), background, -1)
    cv2.putText(img, s, (x, y), _FONT, scale, colour, thick, cv2.LINE_AA)


def distinct_colours(n: int) -> list[Colour]:
    """n saturated RGB colours with evenly spaced hues."""
    if n <= 0:
        return []
    hsv = np.zeros((1, n, 3), dtype=np.uint8)
    hsv[0, :, 0] = (np.arange(n) * 180 // n).astype(np.uint8)
    hsv[0, :, 1] = 255
    hsv[0, :, 2] = 255
    rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0]
    return [tuple(int(c) for c in col) for col in rgb]


def _interp_cyclic(u_query: np.ndarray, u: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of per-column values at u_query, cyclic in u (period 1)."""
    return np.interp(np.asarray(u_query, dtype=np.float64) % 1.0, u, values, period=1.0)


# --------------------------------------------------------------------------------------------------
# Boundaries on a panorama
# --------------------------------------------------------------------------------------------------
def _boundary_segments(
    u: np.ndarray, v: np.ndarray, width: int, height: int, max_gap: float
) -> list[np.ndarray]:
    """Wrap-aware 2-point polylines (fixed point) joining cyclically consecutive samples of a boundary.

    Samples are sorted by u; each one is joined to the next (the last to the first across the seam) along
    the shorter way round, unless they are more than ``max_gap`` apart in u. A segment that crosses the
    seam is drawn twice, shifted by one image width either way, so both halves appear.
    """
    u = np.asarray(u, dtype=np.float64).ravel() % 1.0
    v = np.asarray(v, dtype=np.float64).ravel()
    ok = np.isfinite(u) & np.isfinite(v)
    u, v = u[ok], v[ok]
    if len(u) < 2:
        return []
    order = np.argsort(u, kind="stable")
    u, v = u[order], v[order]
    u_next, v_next = np.roll(u, -1), np.roll(v, -1)
    du = (u_next - u + 0.5) % 1.0 - 0.5  # signed shortest cyclic step
    keep = np.abs(du) <= max_gap
    if len(u) == 2:  # two samples: one segment, not the same one twice
        keep[1] = False
    x0 = u_to_column(u[keep], width)
    x1 = x0 + du[keep] * width
    y0 = v_to_row(v[keep], height)
    y1 = v_to_row(v_next[keep], height)
    seg = np.stack([np.stack([x0, y0], -1), np.stack([x1, y1], -1)], 1)  # (S, 2, 2)
    crosses = (np.minimum(x0, x1) < -0.5) | (np.maximum(x0, x1) > width - 0.5)
    wrapped = seg[crosses].copy()
    shift = np.where(np.minimum(wrapped[:, 0, 0], wrapped[:, 1, 0]) < -0.5, width, -width)
    wrapped[:, :, 0] += shift[:, None]
    return list(_fixed(np.concatenate([seg, wrapped], 0)))


def draw_boundaries(
    image: np.ndarray,
    prediction_or_arrays: Prediction | tuple[np.ndarray, np.ndarray, np.ndarray],
    view: int = 0,
    color: Colour = PREDICTION_COLOUR,
    thickness: int | None = None,
    max_gap: float = 0.1,
) -> np.ndarray:
    """Draw a view's ceiling and floor boundaries on its panorama, in place; returns the image.

    Args:
        image: (H, W, 3) uint8 panorama (any W; u and v are resolution-free).
        prediction_or_arrays: a :class:`Prediction` (its ``view`` row is drawn) or a tuple
            (u, ceiling_v, floor_v) of (N,) arrays. Non-finite samples are left out.
        view: 0 (A) or 1 (B), used with a Prediction.
        color: RGB line colour.
        thickness: line width in pixels; default one per 512 columns.
        max_gap: samples more than this far apart in u (cyclically) are not joined, so sparse or partial
            boundaries do not get long straight chords. Joins take the short way round: a boundary that
            crosses the seam (u = 0) continues on the other side, never as a line across the image.
    Raises:
        InputError: the image is not uint8 (H, W, 3), or the arrays do not match.
    """
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise InputError(f"draw_boundaries needs a uint8 (H, W, 3) image, got {image.dtype} {image.shape}")
    if isinstance(prediction_or_arrays, Prediction):
        if view not in (0, 1):
            raise InputError(f"view must be 0 or 1, got {view}")
        p = prediction_or_arrays
        u, ceiling_v, floor_v = p.u, p.ceiling_v[view], p.floor_v[view]
    else:
        u, ceiling_v, floor_v = (np.asarray(a, dtype=np.float64) for a in prediction_or_arrays)
        if not (u.shape == ceiling_v.shape == floor_v.shape) or u.ndim != 1:
            raise InputError(
                "u, ceiling_v and floor_v must be equal 1-D arrays, got "
                f"{u.shape}, {ceiling_v.shape}, {floor_v.shape}"
            )
    h, w = image.shape[:2]
    thick = _thickness(w) if thickness is None else int(thickness)
    segments = _boundary_segments(u, ceiling_v, w, h, max_gap) + _boundary_segments(u, floor_v, w, h, max_gap)
    if segments:
        cv2.polylines(image, segments, False, tuple(int(c) for c in color), thick, cv2.LINE_AA, _SHIFT)
    return image


def draw_covisibility_bar(covisibility: np.ndarray, u: np.ndarray, width: int, height: int,
                          threshold: float = 0.5) -> np.ndarray:
    """A (height, width, 3) uint8 strip: green where the per-column covisibility >= threshold, else grey.

    Each image column takes the value of the nearest of the N columns ``u`` (cyclic).
    """
    u = np.asarray(u, dtype=np.float64)
    cols_u = column_to_u(np.arange(width), width)
    nearest = np.argmin(np.abs((cols_u[:, None] - u[None, :] + 0.5) % 1.0 - 0.5), axis=1)
    seen = np.asarray(covisibility, dtype=np.float64)[nearest] >= threshold
    bar = np.empty((height, width, 3), dtype=np.uint8)
    yes, no = np.array(COVISIBLE_COLOUR, np.uint8), np.array(NOT_COVISIBLE_COLOUR, np.uint8)
    bar[:] = np.where(seen[:, None], yes, no)
    return bar


def _draw_features_on_pano(image: np.ndarray, features: Mapping[str, np.ndarray], pose: Pose | None) -> None:
    """Mark doors/windows/openings end points: a vertical tick at each end's floor boundary point.

    ``features`` are (M, 2, 2) floor-plane segments in A's frame; ``pose`` maps A's frame into the view's
    frame (None for view A itself).
    """
    h, w = image.shape[:2]
    thick = _thickness(w)
    for kind, seg in features.items():
        seg = np.asarray(seg, dtype=np.float64).reshape(-1, 2)
        if len(seg) == 0:
            continue
        pts = pose.apply(seg) if pose is not None else seg
        u, d = points_to_depth(pts)
        row = v_to_row(depth_to_boundary_v(np.maximum(d, 1e-6), 1.0, floor=True), h)
        col = u_to_column(u, w)
        tick = 0.06 * h
        lines = _fixed(np.stack([np.stack([col, row - tick], -1), np.stack([col, row + tick], -1)], 1))
        cv2.polylines(image, list(lines), False, FEATURE_COLOURS.get(kind, (255, 255, 255)), 2 * thick,
                      cv2.LINE_AA, _SHIFT)


# --------------------------------------------------------------------------------------------------
# Top-down plan panel
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlanCamera:
    """A camera on a plan: centre (X, Z) in the plan's frame, yaw of its forward (+Z) direction, label."""

    position: np.ndarray
    rotation_rad: float
    colour: Colour
    label: str


def plan_panel(
    size: int,
    *,
    fused: np.ndarray | None = None,
    views: Sequence[tuple[np.ndarray, Colour]] = (),
    cameras: Sequence[PlanCamera] = (),
    points: Sequence[tuple[np.ndarray, Colour, bool]] = (),
    links: Sequence[tuple[np.ndarray, np.ndarray, Colour]] = (),
    features: Mapping[str, np.ndarray] | None = None,
    outline: np.ndarray | None = None,
    metres_per_unit: float = 1.0,
    unit_note: str = "",
    title: str = "",
    forward_label: str = "+Z (A forward)   +X right",
) -> np.ndarray:
    """A square top-down plan (size, size, 3) uint8 RGB, unmirrored: (X, Z) drawn at (X, -Z).

    Args:
        size: side in pixels.
        fused: (K, 2) fused polygon (X, Z), filled light and outlined black.
        views: (polygon (K, 2), colour) per view layout, outlined.
        cameras: camera dots with a forward arrow (the panorama centre, u = 0.5) and a label.
        points: (point (2,), colour, filled) markers; filled dots for A's points, rings for B's.
        links: (p, q, colour) thin lines, e.g. between matched points.
        features: kind -> (M, 2, 2) segments (doors, windows, openings), drawn thick.
        outline: (K, 2) reference outline (e.g. the complete room), thin grey.
        metres_per_unit: metres per camera height, for the scale bar.
        unit_note: text under the scale bar (where the metre scale comes from).
        title: text at the top.
        forward_label: text beside the frame's forward (+Z) arrow in the top-left corner.
    All coordinates are in camera-height units in one frame (view A's).
    """
    img = np.full((size, size, 3), 255, dtype=np.uint8)
    everything = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in
                  [*(poly for poly, _ in views), *(c.position for c in cameras), *(p for p, _, _ in points)]
                  + ([fused] if fused is not None else []) + ([outline] if outline is not None else [])
                  + ([np.asarray(s).reshape(-1, 2) for s in features.values()] if features else [])]
    allp = np.concatenate([p for p in everything if len(p)] or [np.zeros((1, 2))], 0)
    allp = allp[np.isfinite(allp).all(1)]
    sheet = to_sheet(allp) if len(allp) else np.zeros((1, 2))
    lo, hi = sheet.min(0), sheet.max(0)
    extent = max(float(np.max(hi - lo)), 1.0)
    header, footer, margin = 0.07 * size, 0.11 * size, 0.04 * size
    k = (size - 2 * margin - max(header, footer) * 2) / extent  # pixels per camera height
    centre = 0.5 * (lo + hi)
    offset = np.array([size / 2.0, size / 2.0]) - centre * k

    def px(xz: np.ndarray) -> np.ndarray:
        return to_sheet(np.asarray(xz, dtype=np.float64)) * k + offset

    thick = max(1, size // 400)
    if fused is not None and len(fused) >= 3:
        ring = _fixed(px(fused))
        cv2.fillPoly(img, [ring], (243, 239, 230), cv2.LINE_AA, _SHIFT)
    if outline is not None and len(outline) >= 3:
        cv2.polylines(img, [_fixed(px(outline))], True, (160, 160, 160), thick, cv2.LINE_AA, _SHIFT)
    if fused is not None and len(fused) >= 3:
        cv2.polylines(img, [_fixed(px(fused))], True, (0, 0, 0), 4 * thick, cv2.LINE_AA, _SHIFT)
    for poly, colour in views:  # on top of the fused outline, thinner: both stay visible where they agree
        if len(poly) >= 3:
            cv2.polylines(img, [_fixed(px(poly))], True, colour, thick, cv2.LINE_AA, _SHIFT)
    if features:
        for kind, seg in features.items():
            seg = np.asarray(seg, dtype=np.float64).reshape(-1, 2, 2)
            if len(seg):
                cv2.polylines(img, list(_fixed(px(seg))), False, FEATURE_COLOURS.get(kind, (0, 0, 0)),
                              4 * thick, cv2.LINE_AA, _SHIFT)
    for p, q, colour in links:
        cv2.line(img, tuple(_fixed(px(p))), tuple(_fixed(px(q))), colour, thick, cv2.LINE_AA, _SHIFT)
    radius = max(3, size // 160)
    for p, colour, filled in points:
        c = tuple(_fixed(px(p)))
        if filled:
            cv2.circle(img, c, radius * _ONE, colour, -1, cv2.LINE_AA, _SHIFT)
            cv2.circle(img, c, radius * _ONE, (0, 0, 0), 1, cv2.LINE_AA, _SHIFT)
        else:
            cv2.circle(img, c, int(1.6 * radius * _ONE), colour, 2 * thick, cv2.LINE_AA, _SHIFT)
    for cam in cameras:
        c = px(cam.position)
        forward = rotate_xz(np.array([0.0, 1.0]), cam.rotation_rad)  # the view's +Z in the plan frame
        tip = px(np.asarray(cam.position) + forward * 0.08 * extent)
        cv2.arrowedLine(img, tuple(_fixed(c)), tuple(_fixed(tip)), cam.colour, 2 * thick, cv2.LINE_AA, _SHIFT,
                        0.3)
        cv2.circle(img, tuple(_fixed(c)), int(1.5 * radius * _ONE), cam.colour, -1, cv2.LINE_AA, _SHIFT)
        cv2.circle(img, tuple(_fixed(c)), int(1.5 * radius * _ONE), (0, 0, 0), 1, cv2.LINE_AA, _SHIFT)
        _text(img, cam.label, (c[0] + 2 * radius, c[1] + 4 * radius), cam.colour, 0.5, (255, 255, 255))

    # Scale bar (metres) and notes.
    scale_m = nice_length(0.25 * extent * metres_per_unit)
    bar = scale_m / metres_per_unit * k
    x0, y0 = margin, size - footer * 0.6
    cv2.line(img, (int(x0), int(y0)), (int(x0 + bar), int(y0)), (0, 0, 0), 2 * thick, cv2.LINE_AA)
    for x in (x0, x0 + bar):
        cv2.line(img, (int(x), int(y0 - 6)), (int(x), int(y0)), (0, 0, 0), 2 * thick, cv2.LINE_AA)
    _text(img, f"{scale_m:g} m", (x0 + bar + 8, y0 + 4), (0, 0, 0), 0.5, None)
    if unit_note:
        _text(img, unit_note, (x0, y0 + 0.4 * footer), (80, 80, 80), 0.4, None)
    # Forward arrow of view A, top left.
    ax, ay = margin, header + 0.06 * size
    cv2.arrowedLine(img, (int(ax), int(ay)), (int(ax), int(ay - 0.05 * size)), (0, 0, 0), thick, cv2.LINE_AA,
                    0, 0.3)
    _text(img, forward_label, (ax + 8, ay - 0.025 * size), (0, 0, 0), 0.4, None)
    if title:
        _text(img, title, (margin, 0.6 * header), (0, 0, 0), 0.55, None)
    return img


# --------------------------------------------------------------------------------------------------
# Pair figure
# --------------------------------------------------------------------------------------------------
def sample_columns(prediction: Prediction, count: int, threshold: float = 0.5) -> np.ndarray:
    """Indices of up to ``count`` of A's columns, evenly spread over the covisible ones.

    Covisible: ``covisibility[0] >= threshold``.
    """
    covisible = np.flatnonzero(np.asarray(prediction.covisibility[0]) >= threshold)
    if count <= 0 or len(covisible) == 0:
        return np.zeros(0, dtype=int)
    picks = np.unique(np.round(np.linspace(0, len(covisible) - 1, min(count, len(covisible)))).astype(int))
    return covisible[picks]


def pair_figure(
    image_a: np.ndarray,
    image_b: np.ndarray,
    prediction: Prediction,
    plan: FloorPlan | None = None,
    gt: Prediction | None = None,
    columns: int = 12,
    *,
    names: tuple[str, str] = ("A", "B"),
    label: str = "prediction",
    features: Mapping[str, np.ndarray] | None = None,
    outline: np.ndarray | None = None,
    title: str = "",
) -> np.ndarray:
    """One picture of a registered pair: (H, W, 3) uint8 RGB.

    Left: panorama A over panorama B (B resized to A's size), each with its ceiling and floor boundaries
    (``prediction`` yellow, ``gt`` green), a bar under it marking its covisible columns (covisibility
    >= 0.5; a second, thinner bar for ``gt``), and ``columns`` sample correspondences: lines from A's
    floor boundary at a covisible column u to B's floor boundary at the matched u, one colour each.
    Right: a square top-down plan in A's frame (unmirrored: (X, -Z) in image coordinates): each view's
    layout (``plan.view_polygons``), the fused polygon, both cameras with their forward arrows, the
    sample columns' floor points in their line colours (A's filled, B's matched point as a ring; a
    consistent correspondence puts them on top of each other), a scale bar.

    Args:
        image_a, image_b: panoramas, uint8 or float in [0, 1], (H, W, 3).
        prediction: per-column output for the pair (view 0 = A).
        plan: the pair's fused plan (its poses[1] places B in A's frame); None: the plan shows A's layout
            from ``prediction`` only.
        gt: ground-truth targets to draw beside the prediction.
        columns: number of sample correspondences.
        names: labels of the two panoramas.
        label: what ``prediction`` is, for the legend ("prediction", "GT", ...).
        features: kind -> (M, 2, 2) floor-plane segments in A's frame (ZInD doors, windows, openings):
            drawn on the plan and as ticks on both panoramas (on B through ``plan.poses[1]``).
        outline: (K, 2) reference outline in A's frame (e.g. the complete room), thin grey on the plan.
        title: a line of text over the plan.
    """
    a = to_uint8(image_a)
    h, w = a.shape[:2]
    b = to_uint8(image_b)
    if b.shape[:2] != (h, w):
        b = cv2.resize(b, (w, h), interpolation=cv2.INTER_AREA)
    pose_b = plan.poses[1] if plan is not None and len(plan.poses) > 1 else None

    for view, img in ((0, a), (1, b)):
        if gt is not None:
            draw_boundaries(img, gt, view, GT_COLOUR)
        draw_boundaries(img, prediction, view, PREDICTION_COLOUR)
    if features:
        _draw_features_on_pano(a, features, None)
        if pose_b is not None:
            _draw_features_on_pano(b, features, pose_b.inverse())

    bar_h = max(8, h // 40)
    gap = max(6, h // 60)

    def bars(view: int) -> np.ndarray:
        parts = [draw_covisibility_bar(prediction.covisibility[view], prediction.u, w, bar_h)]
        if gt is not None:
            parts.append(np.full((2, w, 3), 255, np.uint8))
            parts.append(draw_covisibility_bar(gt.covisibility[view], gt.u, w, bar_h // 2))
        return np.concatenate(parts, 0)

    bars_a, bars_b = bars(0), bars(1)
    white = np.full((gap, w, 3), 255, np.uint8)
    left = np.concatenate([a, bars_a, white, b, bars_b], 0)
    y_b = h + bars_a.shape[0] + gap  # top of panorama B in ``left``

    # Sample correspondences A -> B at the floor boundaries.
    idx = sample_columns(prediction, columns)
    colours = distinct_colours(len(idx))
    u_a = prediction.u[idx]
    fv_a = prediction.floor_v[0, idx]
    u_b = np.asarray(prediction.correspondence[0, idx], dtype=np.float64) % 1.0
    fv_b = _interp_cyclic(u_b, prediction.u, prediction.floor_v[1])
    pa = np.stack([u_to_column(u_a, w), v_to_row(fv_a, h)], -1)
    pb = np.stack([u_to_column(u_b, w), v_to_row(fv_b, h) + y_b], -1)
    thick = _thickness(w)
    for p, q, colour in zip(pa, pb, colours, strict=True):
        cv2.line(left, tuple(_fixed(p)), tuple(_fixed(q)), colour, thick, cv2.LINE_AA, _SHIFT)
        for end in (p, q):
            cv2.circle(left, tuple(_fixed(end)), (3 * thick + 1) * _ONE, colour, -1, cv2.LINE_AA, _SHIFT)

    legend = f"{label}: yellow" + ("   GT: green" if gt is not None else "")
    legend += "   bar: covisible (green)" + (", thin bar GT" if gt is not None else "")
    _text(left, f"A: {names[0]}", (8, 22), (255, 255, 255), 0.6)
    _text(left, legend, (8, 48), (255, 255, 255), 0.45)
    _text(left, f"B: {names[1]}", (8, y_b + 22), (255, 255, 255), 0.6)
    if features:
        kinds = ", ".join(f"{k} {_colour_name(k)}" for k, s in features.items() if len(np.asarray(s)))
        _text(left, f"ticks: {kinds}", (8, y_b + 48), (255, 255, 255), 0.45)

    # Plan in A's frame.
    side = left.shape[0]
    points_a = depth_to_points(boundary_v_to_depth(fv_a, 1.0), u_a)
    marks = [(p, c, True) for p, c in zip(points_a, colours, strict=True)]
    links = []
    cams = [PlanCamera(np.zeros(2), 0.0, VIEW_COLOURS[0], "A")]
    if plan is not None:
        views = [(np.asarray(q), VIEW_COLOURS[i % len(VIEW_COLOURS)])
                 for i, q in enumerate(plan.view_polygons[:2])]
        fused = np.asarray(plan.polygon)
        metres, note = plan.camera_height_m, _unit_note(plan)
    else:
        views, fused = [], None
        metres, note = 1.6, "camera height 1.60 m: default, not measured"
        try:
            la = layout_from_boundaries(prediction.ceiling_v[0], prediction.floor_v[0], prediction.u)
            views = [(la.polygon, VIEW_COLOURS[0])]
        except GeometryError:
            pass
    if pose_b is not None:
        points_b = pose_b.apply(depth_to_points(boundary_v_to_depth(fv_b, 1.0), u_b))
        marks += [(p, c, False) for p, c in zip(points_b, colours, strict=True)]
        links = [(p, q, c) for p, q, c in zip(points_a, points_b, colours, strict=True)]
        cams.append(PlanCamera(pose_b.t, pose_b.rotation_rad, VIEW_COLOURS[1], "B"))
    right = plan_panel(side, fused=fused, views=views, cameras=cams, points=marks, links=links,
                       features=features, outline=outline, metres_per_unit=metres, unit_note=note,
                       title=title or "plan in A's frame (unmirrored, A forward up)")
    return np.concatenate([left, right], 1)


def _colour_name(kind: str) -> str:
    return {"doors": "orange", "windows": "blue", "openings": "purple"}.get(kind, "")


def _unit_note(plan: FloorPlan) -> str:
    how = "measured" if plan.camera_height_known else "default, not measured"
    return f"camera height {plan.camera_height_m:.2f} m ({how}); dots A, rings B's match"


# --------------------------------------------------------------------------------------------------
# ZInD inspection
# --------------------------------------------------------------------------------------------------
def gt_plan(pair: Pair) -> FloorPlan:
    """The ground-truth plan of a ZInD pair in A's frame: both ``layout_visible`` polygons, their union.

    Raises:
        DataError: a pano has no ``layout_visible``.
    """
    for pano in (pair.a, pair.b):
        if pano.layout_visible is None:
            raise DataError(f"{pano.key} has no layout_visible")
    poses = [Pose.identity(), pair.a_from_b]
    polys = [pair.a.layout_visible, pair.a_from_b.apply(pair.b.layout_visible)]
    fused = clean_polygon(unary_union([to_shapely(p) for p in polys]))
    known = pair.a.meters_per_unit is not None
    return FloorPlan(
        polygon=fused,
        height=0.5 * (pair.a.ceiling_height + pair.b.ceiling_height),
        poses=poses,
        view_polygons=polys,
        names=[pair.a.pano, pair.b.pano],
        camera_height_m=pair.a.meters_per_unit * pair.a.camera_height if known else 1.6,
        camera_height_known=known,
    )


def inspect_pair(pair: Pair, out_png: str | os.PathLike, columns: int = 256, samples: int = 12) -> Path:
    """Write a figure of a ZInD pair's ground truth: boundaries, covisibility, correspondences, GT plan.

    Both images are read at 1024 x 512; the per-column targets (:func:`gprcli.data.targets.pair_targets`,
    ``columns`` columns, visible layouts) are drawn as the figure's boundaries; the plan shows both
    ``layout_visible`` polygons in A's frame with the GT pose, their union, the complete room (grey), and
    the room's doors, windows and openings (also ticked on the panoramas).

    Returns:
        The written path.
    Raises:
        DataError: a pano's image is missing or it has no visible layout.
        InputError: an image cannot be read, or the PNG cannot be written.
    """
    from gprcli.data.targets import pair_targets  # targets imports the ZInD loader; keep import light

    for pano in (pair.a, pair.b):
        if pano.image_path is None:
            raise DataError(f"{pano.key}: its image is missing")
    image_a = read_panorama(pair.a.image_path, INSPECT_SIZE)
    image_b = read_panorama(pair.b.image_path, INSPECT_SIZE)
    targets = pair_targets(pair, n=columns, layout="visible")
    plan = gt_plan(pair)
    features = {"doors": pair.a.doors, "windows": pair.a.windows, "openings": pair.a.openings}
    rot, (tx, tz) = pair.a_from_b.rotation_deg, pair.a_from_b.translation
    title = f"{pair.key}  GT a_from_b: rot {rot:.1f} deg, t ({tx:.2f}, {tz:.2f})"
    figure = pair_figure(image_a, image_b, targets, plan=plan, gt=None, columns=samples,
                         names=(pair.a.key, pair.b.key), label="GT", features=features,
                         outline=pair.a.layout_complete, title=title)
    return write_png(out_png, figure)


# --------------------------------------------------------------------------------------------------
# Reconstruction preview
# --------------------------------------------------------------------------------------------------
def reconstruction_figure(images: Sequence[np.ndarray], reconstruction, names: Sequence[str]) -> np.ndarray:
    """Preview of ``gpr reconstruct``: each panorama with its boundaries and the fused plan, (H, W, 3) RGB.

    Left, one panorama per row (resized to a common width): thin lines are the boundaries each pair
    estimate predicted for this view (``estimates[(i, j)].prediction``, view 0 for i, view 1 for j); the
    thick line in the view's colour is the view's layout (their median) when there is one; each row is
    labelled with its view number and name. Right: the fused plan (:func:`gprcli.export.png.plan_image`:
    cameras labelled with their numbers, a legend of ``names``), or, when some view was not registered,
    the registered views' layouts and cameras (numbered as the rows) with a note naming the others.

    Args:
        images: V panoramas, uint8 or float in [0, 1].
        reconstruction: a :class:`gprcli.multiview.Reconstruction` of those views.
        names: a label per view.
    Raises:
        InputError: the numbers of images, names and the reconstruction's views differ.
    """
    v = len(images)
    if len(names) != v or len(reconstruction.poses) != v:
        raise InputError(
            f"{v} images, {len(names)} names and {len(reconstruction.poses)} views: they must match"
        )
    width = 1024 if v <= 3 else 768
    height = width // 2
    gap = 6
    rows = []
    for k in range(v):
        img = to_uint8(images[k])
        if img.shape[:2] != (height, width):
            img = cv2.resize(img, (width, height), interpolation=cv2.INTER_AREA)
        colour = VIEW_COLOURS[k % len(VIEW_COLOURS)]
        for (i, j), est in reconstruction.estimates.items():
            if k in (i, j):
                draw_boundaries(img, est.prediction, 0 if k == i else 1, (255, 255, 255), thickness=1)
        if k < len(reconstruction.layouts) and reconstruction.layouts[k] is not None:
            lay = reconstruction.layouts[k]
            draw_boundaries(img, (lay.u, lay.ceiling_v, lay.floor_v), 0, colour,
                            thickness=2 * _thickness(width))
        status = "" if reconstruction.poses[k] is not None else "  (not registered)"
        _text(img, f"{k}: {short_name(names[k], 56)}{status}", (8, 24), (255, 255, 255), 0.6, colour)
        rows += [img, np.full((gap, width, 3), 255, np.uint8)]
    left = np.concatenate(rows[:-1], 0)
    side = max(left.shape[0], 512)
    right = _reconstruction_plan(reconstruction, list(names), side)
    if left.shape[0] < side:
        left = np.concatenate([left, np.full((side - left.shape[0], width, 3), 255, np.uint8)], 0)
    return np.concatenate([left, right], 1)


def _reconstruction_plan(reconstruction, names: list[str], side: int) -> np.ndarray:
    """The plan panel (side, side, 3): the export preview of the fused plan, or a partial plan."""
    plan = reconstruction.plan
    if plan is not None and len(plan.poses) == len(names):  # every view in the plan
        try:
            return _plan_canvas(dataclasses.replace(plan, names=list(names)), side, side)
        except (GeometryError, InputError):
            pass
    views, cams = [], []
    for k, pose in enumerate(reconstruction.poses):
        if pose is None or k >= len(reconstruction.layouts):
            continue
        colour = VIEW_COLOURS[k % len(VIEW_COLOURS)]
        views.append((pose.apply(reconstruction.layouts[k].polygon), colour))
        cams.append(PlanCamera(pose.t, pose.rotation_rad, colour, str(k)))
    missing = [names[k] for k in reconstruction.unregistered]
    title = "not registered: " + ", ".join(missing) if missing else "plan"
    return plan_panel(side, views=views, cameras=cams, title=title, forward_label="+Z (view 0 forward)",
                      unit_note="camera height 1.60 m: default, not measured", metres_per_unit=1.6)


def _plan_canvas(plan: FloorPlan, width: int, height: int) -> np.ndarray:
    """:func:`gprcli.export.png.plan_image` as large as fits, centred on a white (height, width, 3) canvas.

    Raises:
        GeometryError, InputError: the plan cannot be drawn.
    """
    from gprcli.export.png import plan_image

    sheet_img = plan_image(plan, size=max(width, height))
    scale = min(width / sheet_img.shape[1], height / sheet_img.shape[0], 1.0)
    if scale < 1.0:
        sheet_img = plan_image(plan, size=int(max(sheet_img.shape[:2]) * scale))
    canvas = np.full((height, width, 3), 255, dtype=np.uint8)
    h, w = sheet_img.shape[:2]
    y, x = (height - h) // 2, (width - w) // 2
    canvas[y:y + h, x:x + w] = sheet_img
    return canvas


def layout_figure(image: np.ndarray, plan: FloorPlan, width: int = 1024) -> np.ndarray:
    """Preview of ``gpr layout``: the panorama with its room drawn back on it, over the room's plan.

    Top: the panorama (resized to ``width`` x ``width / 2``) with the floor and ceiling lines of the plan's
    outline as the camera sees them (view 0 at the origin of the plan: ray-cast per column, the floor at
    one camera height below, the ceiling at ``plan.height - 1`` above), so the walls the exports hold can
    be checked against the photo; labelled with the view's number and name. Bottom: the plan
    (:func:`gprcli.export.png.plan_image`) at the same width.

    Args:
        image: the panorama, uint8 or float in [0, 1], (H, W, 3).
        plan: that panorama's room (``gprcli.pipeline.layout_file``), in its own frame.
        width: figure width in pixels.
    Returns:
        (H, width, 3) uint8 RGB.
    Raises:
        InputError: not an RGB image, or the plan has no views.
        GeometryError: the plan cannot be drawn.
    """
    if not plan.poses:
        raise InputError("the plan has no views to draw")
    pano = to_uint8(image)
    height = width // 2
    if pano.shape[:2] != (height, width):
        pano = cv2.resize(pano, (width, height), interpolation=cv2.INTER_AREA)
    u = column_to_u(np.arange(width), width)
    depth = horizon_depth(np.asarray(plan.polygon, dtype=np.float64), u)  # camera heights, inf: no wall
    depth = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan)
    floor_v = depth_to_boundary_v(depth, 1.0, floor=True)
    ceiling_v = depth_to_boundary_v(depth, max(plan.height - 1.0, 1e-6), floor=False)
    colour = VIEW_COLOURS[0]
    draw_boundaries(pano, (u, ceiling_v, floor_v), 0, colour, thickness=2 * _thickness(width), max_gap=0.01)
    _text(pano, f"0: {short_name(plan.names[0], 72)}", (8, 24), (255, 255, 255), 0.6, colour)
    plan_img = _plan_canvas(plan, width, width)
    rows = np.flatnonzero((plan_img < 250).any(axis=(1, 2)))  # trim the canvas' white bands
    plan_img = plan_img[max(rows[0] - 8, 0):rows[-1] + 9] if len(rows) else plan_img
    return np.concatenate([pano, np.full((6, width, 3), 255, np.uint8), plan_img], axis=0)


def write_png(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Write an RGB uint8 (H, W, 3) image atomically (format by suffix, PNG normally); returns the path.

    Raises:
        InputError: not a uint8 RGB image, or OpenCV cannot write that format there.
    """
    path = Path(path)
    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise InputError(f"write_png needs a uint8 (H, W, 3) image, got {image.dtype} {image.shape}")
    bgr = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR)
    with atomic_path(path) as tmp:
        try:
            ok = cv2.imwrite(str(tmp), bgr)
        except cv2.error:
            ok = False
        if not ok:
            raise InputError(f"cannot write an image as {path.suffix or '(no suffix)'!r} to {path}")
    return path
