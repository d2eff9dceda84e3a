"""The network's floor boundary moved onto the image's own wall-floor edge.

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

Only the floor boundary is refined. The ceiling's edge can be found the same way, but layouts from both
refined boundaries were worse than from the refined floor alone, on the synthetic validation views and
more so on the real ZInD views (``python bench/boundary.py``, figures in ``docs/model_card.md``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from gprcli.errors import InputError
from gprcli.geometry.equirect import boundary_v_to_depth, depth_to_boundary_v
from gprcli.layout import horizon_depth_from_boundaries
from gprcli.types import Prediction

REFERENCE_HEIGHT = 512  # image rows for which the pixel settings below are stated; other sizes scale


@dataclass(frozen=True)
class BoundaryConfig:
    """Settings of the floor-boundary refinement, in pixels of a ``REFERENCE_HEIGHT``-row image.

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
    """

    search: float = 16.0
    prior: float = 0.3
    smooth: float = 0.05
    jump: float = 4.0
    blur: float = 1.0
    median: int = 7
    saturated: float = 0.05
    widen: float = 2.0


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
    gx, gy = gradients
    h, w = gy.shape[:2]
    n = len(v)
    rows = (np.asarray(v, dtype=np.float64) + 1.0) / 2.0 * h - 0.5
    # The boundary's normal in the image, from its slope (rows per image column), cyclic in u.
    slope = (np.roll(rows, -1) - np.roll(rows, 1)) / (2.0 * w / n)
    norm = np.hypot(slope, 1.0)
    nx, ny = (-slope / norm)[:, None, None], (1.0 / norm)[:, None, None]
    r = np.clip(np.rint(rows[:, None] + offsets[None, :]).astype(int), 0, h - 1)
    first = (np.arange(n) * w) // n
    span = max(w // n, 1)
    strength = np.zeros((n, len(offsets)))
    for j in range(span):  # every image column of the query column
        c = np.minimum(first + j, w - 1)[:, None]
        strength += np.linalg.norm(gx[r, c] * nx + gy[r, c] * ny, axis=-1)
    return strength / span


def _cyclic_viterbi(unary: np.ndarray, pairwise: np.ndarray, wrap: int) -> np.ndarray:
    """Minimum-cost state per position of a cyclic chain, approximated by solving a chain that repeats
    ``wrap`` positions of each end beyond the other end and keeping the middle."""
    n = len(unary)
    wrap = min(wrap, n)
    order = np.r_[np.arange(n - wrap, n), np.arange(n), np.arange(wrap)]
    cost = unary[order[0]].copy()
    back = np.zeros((len(order), unary.shape[1]), dtype=np.int64)
    for t in range(1, len(order)):
        total = cost[:, None] + pairwise
        back[t] = total.argmin(0)
        cost = total.min(0) + unary[order[t]]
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
    rows = (np.asarray(v, dtype=np.float64) + 1.0) / 2.0 * h - 0.5 + shift
    refined = np.clip(2.0 * (rows + 0.5) / h - 1.0, -1.0, 1.0)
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


def refine_floor(
    prediction: Prediction, image_a: np.ndarray, image_b: np.ndarray, config: BoundaryConfig = BoundaryConfig()
) -> Prediction:
    """The prediction with both views' floor boundaries refined on their images (any size, 2:1).

    Each view's ceiling boundary is then re-derived from the refined floor: the view's height comes from
    the network's own two boundaries (as :func:`~gprcli.layout.horizon_depth_from_boundaries` gives it),
    and the ceiling is the refined floor's outline at that height, so the layout's depth is the refined
    floor's alone.

    Measured alternatives: the height from the network's ceiling against the refined floor was worse (median
    relative error 2.7% against 1.7% on the 200 validation views, 12% against 8% on the 6 views of the real
    ZInD pairs: the network's two boundaries err together, so their ratio holds); averaging the refined
    floor's depth with the network's ceiling's, as the layout does with two independent boundaries, gave
    worse layouts (``python bench/boundary.py``).
    """
    floors, ceilings = [], []
    for k, image in enumerate((image_a, image_b)):
        floor = refine_boundary(prediction.floor_v[k], edge_gradients(image, config), config)
        _, height = horizon_depth_from_boundaries(prediction.ceiling_v[k], prediction.floor_v[k])
        floors.append(floor)
        ceilings.append(depth_to_boundary_v(boundary_v_to_depth(floor, 1.0), height - 1.0, floor=False))
    return dataclasses.replace(prediction, floor_v=np.stack(floors), ceiling_v=np.stack(ceilings))
