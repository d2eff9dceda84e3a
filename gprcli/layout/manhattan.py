"""The dominant horizontal wall direction of an upright panorama, from its image edges.

Most rooms are Manhattan: their walls run along two perpendicular directions. Every straight 3D edge
along a horizontal direction ``d = (sin psi, 0, cos psi)`` (the foot and top of a wall, a door's lintel,
a skirting board) lies on a great circle of the panorama whose normal ``n`` is perpendicular to ``d``.
At an image edge pixel, the ray ``p`` and its neighbour along the edge give that normal,
``n = p x p'``, and so ``n_x sin psi + n_z cos psi = 0``: each pixel votes for one ``psi`` (mod 180 deg).
Votes are taken mod 90 deg (the two wall directions vote together), weighted by gradient strength; the
peak of the vote histogram, refined by a circular mean around it, is the room's yaw in this view.

For two views of one room, ``theta = psi_A - psi_B (mod 90 deg)`` (a rotation adds ``theta`` to every
longitude, ``shared/DESIGN.md`` section 3). That pins the relative rotation to a few tenths of a degree
where a registration is already on the right 90-degree branch (within 45 deg): on 100 synthetic
validation pairs (seed 8000, 1024x512) ``psi_A - psi_B`` was off the truth by 0.68 deg (median), under 1 deg
for 70 and under 2 deg for 95, at most 5.1 deg; on the 3 real ZInD sample pairs by 0.62, 0.31 and 0.96 deg.
The network alone was 2.4 deg off (median) on those synthetic pairs.

Edges that are vertical in the world (n horizontal) carry no yaw and are left out, as are edges on the
horizon, whose normal is vertical.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from gprcli.geometry import equirect

VOTE_BINS = 900  # bins over the 90-degree period: 0.1 deg each
PEAK_SIGMA_BINS = 3.0  # Gaussian smoothing of the vote histogram
PEAK_WINDOW_DEG = 0.8  # half-width of the circular mean around the peak


@dataclass(frozen=True)
class ManhattanFrame:
    """A view's dominant wall direction.

    Attributes:
        yaw_deg: longitude (DESIGN section 1) of one wall direction, in [0, 90); the others are this
            plus multiples of 90 deg.
        strength: the vote histogram's peak over its mean (1: no dominant direction). Synthetic and real
            Manhattan rooms measured between about 1.6 and 6.
    """

    yaw_deg: float
    strength: float

    @property
    def plan_direction(self) -> float:
        """The wall direction in plan coordinates (x, y) = (X, Z) (radians, mod 90 deg): the direction
        (sin yaw, cos yaw) has plan angle 90 deg - yaw."""
        return math.radians((90.0 - self.yaw_deg) % 90.0)


def manhattan_frame(
    image: np.ndarray,
    blur_sigma: float | None = None,
    keep_fraction: float = 0.25,
) -> ManhattanFrame:
    """The dominant wall direction of an upright equirectangular image (H, W[, C]), any value range.

    Args:
        image: panorama, W = 2H.
        blur_sigma: Gaussian blur in pixels before the gradients (default: W / 400, 2.5 px at 1024 wide);
            texture and JPEG noise otherwise dominate the gradient directions.
        keep_fraction: share of pixels, strongest gradients first, that vote.
    """
    grey = image.astype(np.float32)
    if grey.ndim == 3:
        grey = grey[..., :3] @ np.array([0.299, 0.587, 0.114], np.float32)  # luma of RGB
    height, width = grey.shape
    sigma = width / 400.0 if blur_sigma is None else blur_sigma
    if sigma > 0:
        grey = cv2.GaussianBlur(grey, (0, 0), sigma)
    gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)
    magnitude = np.hypot(gx, gy)
    if keep_fraction < 1.0:
        threshold = np.quantile(magnitude, 1.0 - keep_fraction)
    else:
        threshold = 0.0
    rows, cols = np.nonzero(magnitude > max(float(threshold), 1e-12))
    if len(rows) == 0:
        return ManhattanFrame(0.0, 1.0)
    m = magnitude[rows, cols].astype(np.float64)
    # The edge runs along the image direction perpendicular to the gradient: (dx, dy) = (-gy, gx) / |g|.
    # On the sphere that is a = cos(lat) dlon along east and b = dlat along north (one pixel is the same
    # angle both ways, W = 2H), and the normal of the great circle through the ray along it is
    # a * north - b * east (unit length over sqrt(a^2 + b^2)).
    dx, dy = -gy[rows, cols] / m, gx[rows, cols] / m
    lon = equirect.u_to_lon((cols + 0.5) / width)
    lat = equirect.v_to_lat(2.0 * (rows + 0.5) / height - 1.0)
    sin_lon, cos_lon, sin_lat, cos_lat = np.sin(lon), np.cos(lon), np.sin(lat), np.cos(lat)
    a, b = cos_lat * dx, -dy  # rows grow downwards, latitude upwards
    norm = np.maximum(np.hypot(a, b), 1e-12)
    # east = (cos lon, 0, -sin lon), north = (-sin lat sin lon, cos lat, -sin lat cos lon)
    n = np.stack([-a * sin_lat * sin_lon - b * cos_lon, a * cos_lat, -a * sin_lat * cos_lon + b * sin_lon], -1)
    n /= norm[:, None]
    horizontal = np.hypot(n[:, 0], n[:, 2])
    keep = (np.abs(n[:, 1]) > 0.15) & (horizontal > 0.15)  # not a vertical edge, not the horizon
    if not keep.any():
        return ManhattanFrame(0.0, 1.0)
    n, weight = n[keep], m[keep]
    psi = np.arctan2(-n[:, 2], n[:, 0])  # n_x sin psi + n_z cos psi = 0, mod pi
    angle = np.mod(4.0 * psi, 2.0 * math.pi)  # mod pi/2, as an angle on the circle
    hist = np.bincount((angle / (2.0 * math.pi) * VOTE_BINS).astype(int) % VOTE_BINS, weights=weight,
                       minlength=VOTE_BINS)
    radius = int(5 * PEAK_SIGMA_BINS)
    kernel = np.exp(-0.5 * (np.arange(-radius, radius + 1) / PEAK_SIGMA_BINS) ** 2)
    smooth = np.convolve(np.concatenate([hist[-radius:], hist, hist[:radius]]), kernel, mode="same")
    smooth = smooth[radius:-radius]
    peak = (int(np.argmax(smooth)) + 0.5) / VOTE_BINS * 2.0 * math.pi
    offset = np.mod(angle - peak + math.pi, 2.0 * math.pi) - math.pi
    near = np.abs(offset) < math.radians(4.0 * PEAK_WINDOW_DEG)
    peak += math.atan2(float((weight[near] * np.sin(offset[near])).sum()),
                       float((weight[near] * np.cos(offset[near])).sum()))
    yaw = math.degrees(peak / 4.0) % 90.0
    strength = float(smooth.max() / max(smooth.mean(), 1e-12))
    return ManhattanFrame(yaw, strength)
