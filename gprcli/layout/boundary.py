"""The network's boundaries moved onto the image's own edges: the floor's first, then both together.

The network places boundaries from 16 x 8 tokens (512 x 256 input): its floor boundary is about right
everywhere but smooth, a few pixels off along walls and rounded at corners and occlusions, where the
true boundary has a kink or a jump. The image has that edge to the pixel. Per query column the floor
boundary searches a short vertical window around the network's row for the strongest colour edge across
the boundary, and a dynamic programme over the columns (Viterbi, circular) picks one row per column:

    cost = sum_i  -E_i(d_i) + prior (d_i / R)^2  +  smooth min(|d_i - d_{i-1}|, jump)

where d_i is column i's offset from the network's row (|d_i| <= R pixels), E_i the edge strength along
the boundary's normal, averaged over the image columns of query column i and normalised by its 95th
percentile over the searched band, so the weights do not depend on the image's contrast. The capped smoothness
term lets the path jump at a corner or an occlusion but not wander along texture. A parabola through
the chosen row's neighbours gives the sub-pixel position, and a running median of the offsets over 7
columns (of 256) removes what is narrower than a wall: the path's excursions onto a skirting board's or a
low box's edge, which are spikes and notches in the plan.

The window is as wide as the network's error needs, no wider: where the path presses against the window's
edge in more than ``saturated`` of the columns, the network's row is farther off than the window reaches,
and the search runs once more with the window ``widen`` times as wide. On the synthetic rooms the network
was trained on, a 16-pixel window rarely pins (a median of 2% of the columns; on 24% of the validation
views over 5%), and wider windows everywhere lost IoU there (they reach skirting boards and furniture);
on real ZInD views it pins in a median of 11% of the columns (83% of the views over 5%), and the wider
window there gains what a wider window everywhere gains (``python bench/boundary.py``, figures in
``docs/model_card.md``).

The depth is then searched once more on both boundaries at once (:func:`refine_depth`). A wall's floor
and ceiling edges lie at one depth: the floor's row at plane distance 1, the ceiling's at the room's height
less 1. The height is first read from the image (:func:`room_height`): the one whose ceiling edge lies
above the refined floor in the most columns. Then per column a log depth is chosen for both edges together,
the floor's edge leading and the two edges' agreement (a geometric mean) deciding between the floor's
candidates: a rug, a change of flooring or a skirting board has a floor edge and no ceiling edge above it, a
window's or a door's top a ceiling-like edge and no floor edge at the height ratio, a wall both. Each edge
counts at most as a strong edge (``edge_cap``), so that the few of far more contrast than the walls' (a sun
patch's, a dark rug's) do not outweigh that agreement. The window starts at +-``depth_search`` in log
depth and widens (``widen``, at most ``depth_widenings`` times) while the path presses against its edge in
more than ``depth_saturated`` of the columns; the prior's scale stops growing after the first widening, so
a depth far from the network's needs strong evidence. On the real ZInD views the network is often far off
(a garage's far walls came out at half their distance); on its synthetic rooms it is not, and a wide window
from the start lost IoU there.

Measured (``python bench/boundary.py``, ``python bench/walls.py``; figures in ``docs/model_card.md``): the
joint search beat the floor's edge alone on the synthetic validation views and more so on the real ones.
Refining the ceiling's edge on its own, as the floor's, and averaging the two depths was worse than the
floor alone: a lone ceiling edge is often faint (white on white) and has no partner to confirm it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from gprcli.errors import InputError
from gprcli.geometry.equirect import boundary_v_to_depth, depth_to_boundary_v, row_to_v, v_to_row
from gprcli.layout.depth import horizon_depth_from_boundaries
from gprcli.types import Prediction

REFERENCE_HEIGHT = 512  # image rows for which the pixel settings below are stated; other sizes scale


@dataclass(frozen=True)
class BoundaryConfig:
    """Settings of the boundary refinement, in pixels of a ``REFERENCE_HEIGHT``-row image (the floor's edge
    search) and in log depth (the joint search).

    Chosen on the 200 synthetic validation views (seed 8000): changing one setting at a time (search 10 or
    24, prior 0.1 or 1, smooth 0.02 or 0.1, jump 2 or 8, blur 0.5 or 2) gave a per-view 2D IoU between
    0.865 and 0.881, against 0.879 for these, all without the running median (``python bench/boundary.py
    --data synth_val --config '{"median": 1, "search": 24}'`` and so on; 0.880 with it).

    Attributes:
        search: half-height R of the search window around the network's row.
        prior: cost of an offset of R (quadratic in the offset), in units of a strong edge.
        smooth: cost per pixel of offset change between neighbouring columns ...
        jump: ... which stops growing at this many pixels (a corner or an occlusion may jump).
        blur: Gaussian blur (sigma, pixels) before the image gradient.
        median: width of the running median of the offsets, in columns of 256 (scaled to other counts).
            1, 3, 5, 7 and 9 gave per-view IoU 0.879 to 0.880 on the validation views (``--config
            '{"median": 5}'`` and so on); 7 is there for
            the plans, whose narrow spikes it removes (``docs/img/reconstruct_pair1.jpg``).
        saturated: the share of columns whose offset reaches within 2 pixels of ``search`` above which the
            search is repeated with a window ``widen`` times as wide (the module docstring); ``widen`` 1: never.
        joint: search the depth on the floor's and the ceiling's edges together (:func:`refine_depth`);
            off: the refined floor's depth and the network's height (``python bench/boundary.py`` compares them).
        depth_search: half-width of the joint search in log depth (0.3: 35% nearer or farther).
        depth_step: its step in log depth (1.5%, about a pixel at 1 camera height of distance).
        height_search: how far (log of the ceiling's distance above the camera) :func:`room_height` looks
            from the network's height.
        depth_saturated, depth_widenings: the joint search widens by ``widen`` while more than this share of
            its columns reach within 2 steps of its edge, at most this many times. On the synthetic
            validation views 0.05, 0.02 and 0 gave per-view IoU 0.885, 0.881 and 0.878 (50 pairs), on the
            real views of the sample 0.594, 0.670, 0.670 (one widening); a second widening brought the
            garage (pano_33) from 0.41 to 0.83; a third changed nothing.
        edge_cap: in the joint search, a normalised edge strength counts at most this much (0: no cap). An
            edge's strength is its contrast over the 95th percentile's, and a few edges of far more
            contrast than the walls' (a sun patch's on the floor, a dark rug's, a flooring change) would
            otherwise outweigh a wall's floor and ceiling edges together; capped at 1 a strong edge is a
            strong edge, and the ceiling's agreement decides. On the 100 synthetic validation pairs' 200
            views, per-view IoU 0.881 without a cap; 0.888, 0.886, 0.887, 0.883 at 0.85, 1, 1.2, 1.5.

        The prior, smoothness, jump and median are the floor search's, per ``depth_step`` in place of a pixel.
    """

    search: float = 16.0
    prior: float = 0.3
    smooth: float = 0.05
    jump: float = 4.0
    blur: float = 1.0
    median: int = 7
    saturated: float = 0.05
    widen: float = 2.0
    joint: bool = True
    depth_search: float = 0.3
    depth_step: float = 0.015
    height_search: float = 0.4
    depth_saturated: float = 0.02
    depth_widenings: int = 2
    edge_cap: float = 1.0


def edge_gradients(image: np.ndarray, config: BoundaryConfig = BoundaryConfig()) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal and vertical Sobel derivatives (H, W, 3) of a float RGB panorama in CIE Lab."""
    if image.ndim != 3 or image.shape[2] != 3:
        raise InputError(f"expected an RGB image (H, W, 3), got shape {image.shape}")
    lab = cv2.cvtColor(np.ascontiguousarray(image, dtype=np.float32), cv2.COLOR_RGB2LAB)
    # L to 0-255 as in 8-bit Lab, so lightness weighs 2.55 times a and b (plain RGB or grey gave per-view
    # IoU within 0.003 of this on 80 validation views).
    lab[..., 0] *= 2.55
    scale = image.shape[0] / REFERENCE_HEIGHT
    if config.blur > 0:
        lab = cv2.GaussianBlur(lab, (0, 0), config.blur * scale)
    gx = cv2.Sobel(lab, cv2.CV_32F, 1, 0, ksize=3, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(lab, cv2.CV_32F, 0, 1, ksize=3, borderType=cv2.BORDER_REPLICATE)
    return gx, gy


def edge_strength(v: np.ndarray, gradients: tuple[np.ndarray, np.ndarray], offsets: np.ndarray) -> np.ndarray:
    """(N, len(offsets)) colour-edge strength across a boundary, at rows offset from its rows.

    Args:
        v: (N,) boundary v at N equally spaced query columns.
        gradients: :func:`edge_gradients` of the panorama.
        offsets: integer row offsets to evaluate.
    """
    rows = v_to_row(v, gradients[1].shape[0])
    return _strength_at_rows(rows[:, None] + offsets[None, :], rows, gradients)


def _strength_at_rows(rows: np.ndarray, reference: np.ndarray, gradients: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(N, S) colour-edge strength at rows (N, S) of N equally spaced query columns, across the direction
    normal to the curve through ``reference`` (N,) rows (its slope, cyclic in u), averaged over the image
    columns of each query column."""
    gx, gy = gradients
    h, w = gy.shape[:2]
    n = len(reference)
    slope = (np.roll(reference, -1) - np.roll(reference, 1)) / (2.0 * w / n)  # rows per image column
    norm = np.hypot(slope, 1.0)
    nx, ny = (-slope / norm)[:, None, None], (1.0 / norm)[:, None, None]
    r = np.clip(np.rint(rows).astype(int), 0, h - 1)
    first = (np.arange(n) * w) // n
    span = max(w // n, 1)
    # Pixels by their index in the flattened image: np.take gathers them several times faster than
    # indexing rows and columns, the same values.
    flat_x, flat_y = gx.reshape(h * w, -1), gy.reshape(h * w, -1)
    strength = np.zeros(rows.shape)
    for j in range(span):  # every image column of the query column
        index = r * w + np.minimum(first + j, w - 1)[:, None]
        across = np.take(flat_x, index, axis=0) * nx + np.take(flat_y, index, axis=0) * ny
        strength += np.sqrt((across * across).sum(-1))
    return strength / span


def _cyclic_viterbi(unary: np.ndarray, pairwise: np.ndarray, wrap: int) -> np.ndarray:
    """Minimum-cost state per position of a cyclic chain, approximated by solving a chain that repeats
    ``wrap`` positions of each end beyond the other end and keeping the middle."""
    n = len(unary)
    wrap = min(wrap, n)
    order = np.r_[np.arange(n - wrap, n), np.arange(n), np.arange(wrap)]
    cost = unary[order[0]].copy()
    back = np.zeros((len(order), unary.shape[1]), dtype=np.int64)
    states, rows = np.arange(unary.shape[1]), unary[order]
    total = np.empty(pairwise.shape)
    for t in range(1, len(order)):
        np.add(cost[:, None], pairwise, out=total)
        back[t] = best = total.argmin(0)
        cost = total[best, states] + rows[t]  # the minima, read where argmin found them
    path = np.empty(len(order), dtype=np.int64)
    path[-1] = int(cost.argmin())
    for t in range(len(order) - 1, 0, -1):
        path[t - 1] = back[t, path[t]]
    return path[wrap:wrap + n]


def _cyclic_median(x: np.ndarray, width: float) -> np.ndarray:
    """Running median of a cyclic sequence over the odd window nearest ``width`` (1: unchanged)."""
    half = max(int(round((width - 1) / 2)), 0)
    if half == 0:
        return x
    return np.median(np.stack([np.roll(x, s) for s in range(-half, half + 1)]), axis=0)


def refine_boundary(
    v: np.ndarray, gradients: tuple[np.ndarray, np.ndarray], config: BoundaryConfig = BoundaryConfig()
) -> np.ndarray:
    """A boundary (N,) at N equally spaced columns moved onto the image's edge (module docstring)."""
    shift, pinned = _boundary_shift(v, gradients, config.search, config)
    if pinned > config.saturated and config.widen > 1.0:
        shift, _ = _boundary_shift(v, gradients, config.search * config.widen, config)
    h = gradients[1].shape[0]
    refined = np.clip(row_to_v(v_to_row(v, h) + shift, h), -1.0, 1.0)
    # A boundary stays on its side of the horizon (a floor below it, a ceiling above).
    return np.where(np.asarray(v) > 0, np.maximum(refined, 1e-4), np.minimum(refined, -1e-4))


def _boundary_shift(v: np.ndarray, gradients: tuple[np.ndarray, np.ndarray], search: float,
                    config: BoundaryConfig) -> tuple[np.ndarray, float]:
    """The chosen offsets (N,) in image pixels for a window of ``search`` reference pixels, and the share of
    columns whose offset reaches within 2 reference pixels of the window's edge."""
    h = gradients[1].shape[0]
    scale = h / REFERENCE_HEIGHT
    radius = max(int(round(search * scale)), 1)
    offsets = np.arange(-radius, radius + 1)
    strength = edge_strength(v, gradients, offsets)
    strength = strength / (np.percentile(strength, 95) + 1e-6)
    unary = -strength + config.prior * (offsets[None, :] / radius) ** 2
    step = np.abs(offsets[:, None] - offsets[None, :])
    pairwise = config.smooth / scale * np.minimum(step, config.jump * scale)
    k = _cyclic_viterbi(unary, pairwise, wrap=32)
    # Sub-pixel: the vertex of the parabola through the chosen row and its two neighbours.
    i = np.arange(len(v))
    inside = (k > 0) & (k < len(offsets) - 1)
    lo, hi = np.clip(k - 1, 0, len(offsets) - 1), np.clip(k + 1, 0, len(offsets) - 1)
    e_lo, e_mid, e_hi = strength[i, lo], strength[i, k], strength[i, hi]
    curvature = e_lo - 2.0 * e_mid + e_hi
    peaked = inside & (e_mid >= e_lo) & (e_mid >= e_hi) & (curvature < 0)  # the path may pass off a peak
    sub = np.where(peaked, 0.5 * (e_lo - e_hi) / np.where(peaked, curvature, -1.0), 0.0)
    sub = np.clip(sub, -0.5, 0.5)
    shift = _cyclic_median(offsets[k] + sub, config.median * len(v) / 256)
    return shift, float(np.mean(np.abs(shift) >= radius - 2.0 * scale))


def room_height(floor_v: np.ndarray, ceiling_v: np.ndarray, height: float, gradients: tuple[np.ndarray, np.ndarray],
                config: BoundaryConfig = BoundaryConfig()) -> float:
    """The floor-to-ceiling height (camera heights) at which the ceiling's edge lies straight above the
    floor boundary ``floor_v`` (N,) in the most columns.

    Each candidate height within ``height_search`` (log of the ceiling's distance above the camera) of the
    network's ``height`` puts a ceiling boundary above the floor's points; the candidate whose ceiling
    boundary has the largest median edge strength over the columns wins. The median, not the sum: a few
    strong horizontal edges (the tops of doors and windows, about 1.4 camera heights up) must not
    outvote the ceiling's own edge, faint but present in most columns. ``ceiling_v`` (N,), the network's
    ceiling boundary, gives the edge's direction.
    """
    h = gradients[1].shape[0]
    depth = boundary_v_to_depth(floor_v, 1.0)
    steps = np.arange(-round(config.height_search / 0.01), round(config.height_search / 0.01) + 1) * 0.01
    heights = 1.0 + (height - 1.0) * np.exp(steps)
    ceiling = depth_to_boundary_v(depth[:, None], heights[None, :] - 1.0, floor=False)
    strength = _strength_at_rows(v_to_row(ceiling, h), v_to_row(ceiling_v, h), gradients)
    strength = strength / (np.percentile(strength, 95) + 1e-6)
    return float(heights[int(np.argmax(np.median(strength, axis=0)))])


def refine_depth(ceiling_v: np.ndarray, floor_v: np.ndarray, gradients: tuple[np.ndarray, np.ndarray],
                 config: BoundaryConfig = BoundaryConfig()) -> tuple[np.ndarray, float]:
    """One view's horizon depth (N,) and height, from the network's boundaries (N,) and the image's edges.

    1. The floor boundary is refined on its own (:func:`refine_boundary`), and the room's height is where
       the ceiling's edge lies above it (:func:`room_height`).
    2. The depth is searched once more, on both edges at once (``joint``): per column, log depths within
       ``depth_search`` of the network's depth, in steps of ``depth_step``; a depth scores the floor's edge
       strength at its floor row plus the geometric mean of the floor's and the ceiling's edge strengths at
       its two rows (each normalised by its 95th percentile over the band and capped at ``edge_cap``); a
       cyclic dynamic programme with the same prior, smoothness and running median as
       :func:`refine_boundary` (the smoothness per ``depth_step``) picks one depth per column. The floor
       leads; the geometric mean rewards a depth only where both edges agree, which a rug, a change of
       flooring or a skirting board (floor only) and a window's or a door's top (one edge, at the wrong
       height ratio) do not. The window widens while the path presses against its edge
       (``depth_saturated``, ``depth_widenings``, ``widen``).

    Without ``joint`` the depth is the refined floor's and the height the network's.
    """
    depth_network, height_network = horizon_depth_from_boundaries(ceiling_v, floor_v)
    floor = refine_boundary(floor_v, gradients, config)
    if not config.joint:
        return boundary_v_to_depth(floor, 1.0), height_network
    height = room_height(floor, ceiling_v, height_network, gradients, config)
    search = config.depth_search
    log_offset, pinned = _depth_path(depth_network, height, ceiling_v, floor_v, gradients, search, config)
    for _ in range(config.depth_widenings):
        if not (pinned > config.depth_saturated and config.widen > 1.0):
            break
        search *= config.widen
        log_offset, pinned = _depth_path(depth_network, height, ceiling_v, floor_v, gradients, search, config)
    return depth_network * np.exp(log_offset), height


def _depth_path(depth: np.ndarray, height: float, ceiling_v: np.ndarray, floor_v: np.ndarray,
                gradients: tuple[np.ndarray, np.ndarray], search: float, config: BoundaryConfig) -> tuple[np.ndarray, float]:
    """The chosen log-depth offsets (N,) from ``depth`` within +-``search`` (:func:`refine_depth`), and the
    share of columns whose offset reaches within 2 steps of the search's edge."""
    h = gradients[1].shape[0]
    radius = max(int(round(search / config.depth_step)), 1)
    offsets = np.arange(-radius, radius + 1) * config.depth_step
    candidates = depth[:, None] * np.exp(offsets)[None, :]
    floor_rows = v_to_row(depth_to_boundary_v(candidates, 1.0), h)
    ceiling_rows = v_to_row(depth_to_boundary_v(candidates, height - 1.0, floor=False), h)
    on_floor = _strength_at_rows(floor_rows, v_to_row(floor_v, h), gradients)
    on_ceiling = _strength_at_rows(ceiling_rows, v_to_row(ceiling_v, h), gradients)
    on_floor = _capped(on_floor / (np.percentile(on_floor, 95) + 1e-6), config.edge_cap)
    on_ceiling = _capped(on_ceiling / (np.percentile(on_ceiling, 95) + 1e-6), config.edge_cap)
    evidence = 0.5 * (on_floor + np.sqrt(on_floor * on_ceiling))
    steps = np.arange(len(offsets))
    prior_radius = min(search, config.depth_search * max(config.widen, 1.0))
    unary = -evidence + config.prior * (offsets[None, :] / prior_radius) ** 2
    pairwise = config.smooth * np.minimum(np.abs(steps[:, None] - steps[None, :]), config.jump)
    k = _cyclic_viterbi(unary, pairwise, wrap=32)
    log_offset = _cyclic_median(offsets[k].astype(np.float64), config.median * len(k) / 256)
    return log_offset, float(np.mean(np.abs(log_offset) >= (radius - 2) * config.depth_step))


def _capped(strength: np.ndarray, cap: float) -> np.ndarray:
    """Normalised edge strengths no higher than ``cap`` (0: as they are)."""
    return np.minimum(strength, cap) if cap > 0 else strength


def refine_boundaries(
    prediction: Prediction, image_a: np.ndarray, image_b: np.ndarray, config: BoundaryConfig = BoundaryConfig()
) -> Prediction:
    """The prediction with both views' boundaries moved onto their images' edges (any size, 2:1).

    Each view's depth and height come from :func:`refine_depth`; its floor and ceiling boundaries are that
    depth's at that height, so a layout (:func:`~gprcli.layout.depth.horizon_depth_from_boundaries`) gets the
    refined depth and height back exactly.
    """
    floors, ceilings = [], []
    for k, image in enumerate((image_a, image_b)):
        depth, height = refine_depth(prediction.ceiling_v[k], prediction.floor_v[k], edge_gradients(image, config),
                                     config)
        floors.append(depth_to_boundary_v(depth, 1.0))
        ceilings.append(depth_to_boundary_v(depth, height - 1.0, floor=False))
    return dataclasses.replace(prediction, floor_v=np.stack(floors), ceiling_v=np.stack(ceilings))
