"""Classical registration of two panoramas: SIFT matches -> upright relative pose (``--method sift``).

Pipeline:

1. Features. SIFT is not run on the raw equirectangular image, whose stretching away from the horizon
   changes a patch's shape from one view to the other. Each panorama is resampled into perspective crops
   (by default eight 90-degree views around the horizon, 45 degrees apart, plus four looking 55 degrees
   down and four up, so the floor and ceiling near the walls are covered), at the panorama's own angular
   resolution. Crops overlap; a keypoint is kept only in the crop whose centre is nearest to its ray
   (otherwise one point would appear twice and fail the ratio test). Keypoints become unit bearings in
   the panorama's camera frame (``gprcli.geometry.equirect``).
2. Matching: RootSIFT descriptors, Lowe's ratio test from A to B and a mutual-nearest check.
3. Pose: :func:`gprcli.geometry.upright.ransac_upright` gives the yaw and the direction of B's centre
   (same camera height: 2 DoF), with cheirality.
4. Translation length. Bearings cannot give it. With the views' layouts (per-column horizon depth of the
   room, camera-height units) it comes from the inliers: triangulated with a unit baseline, a match at
   horizontal distance r (from A or from B) cannot lie beyond the wall at its column (depth d), so
   ``scale <= d / r``, with equality for points on the walls; a match below the horizon cannot lie below
   the floor (Y = -1), so ``scale <= 1 / (lam |f_y|)``, with equality for points on the floor. Wall and
   floor texture is most of what matches indoors, so the scale is the mode of these bounds (a kernel
   density peak in log scale), refined as the median of the bounds near the peak. Furniture, doors and
   windows give scattered bounds away from the peak. ``extra["translation_scale_known"]`` says whether
   it was found; otherwise the translation has unit length.

Everything here is numpy + OpenCV (no scipy).
"""

from __future__ import annotations

import logging
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from gprcli.errors import GeometryError
from gprcli.geometry.equirect import (
    lonlat_to_ray,
    ray_to_uv,
    u_to_column,
    v_to_row,
    wrap_u,
)
from gprcli.geometry.pose import Pose
from gprcli.geometry.upright import epipolar_errors, ransac_upright, triangulate
from gprcli.registration.network import sample_cyclic
from gprcli.registration.result import Registration, confidence_score

log = logging.getLogger(__name__)

METHOD = "sift"
# Columns wrapped onto each side of a panorama before resampling crops.
CROP_PAD = 2


@dataclass(frozen=True)
class SiftConfig:
    """Settings of the SIFT registration.

    Attributes:
        crops: (pitch in degrees, number of crops evenly spaced in yaw) per ring of perspective crops.
        fov_deg: field of view of each (square) crop.
        lowest_lat_deg: keypoints below this latitude (the tripod, the operator's feet) are dropped.
        max_width: panoramas wider than this are downsampled first (pixels).
        max_features: SIFT keypoints kept per crop (strongest first; 0 = all).
        contrast_threshold: SIFT's contrast threshold (OpenCV's default is 0.04). Indoor walls are weakly
            textured: 0.02 doubles the keypoints on the real ZInD views (about 680 against 380 per
            panorama at 1024 wide) and the inliers of the right rotation with them.
        ratio: Lowe's ratio test threshold.
        mutual: keep only mutual nearest neighbours.
        threshold_px: RANSAC inlier threshold on the angular epipolar error, in panorama pixels
            (one pixel = 360 / width degrees at the processed width).
        hypotheses: RANSAC samples.
        min_matches: fewer tentative matches fail the registration.
        min_inliers: fewer inliers fail the registration.
        min_parallax_deg: matches whose rays meet at a smaller angle do not vote for the scale.
        scale_bandwidth: kernel width of the scale vote, in log scale (0.03 = 3 %).
        min_scale_support: fewer votes near the peak leave the scale unknown.
    """

    crops: tuple[tuple[float, int], ...] = ((0.0, 8), (-55.0, 4), (55.0, 4))
    fov_deg: float = 90.0
    lowest_lat_deg: float = -70.0
    max_width: int = 2048
    max_features: int = 2000
    contrast_threshold: float = 0.02
    ratio: float = 0.9
    mutual: bool = True
    threshold_px: float = 2.0
    hypotheses: int = 512
    min_matches: int = 12
    min_inliers: int = 12
    min_parallax_deg: float = 2.0
    scale_bandwidth: float = 0.03
    min_scale_support: int = 5


# --------------------------------------------------------------------------------------------------
# Perspective crops
# --------------------------------------------------------------------------------------------------
def crop_basis(yaw: float, pitch: float) -> np.ndarray:
    """Axes of a perspective crop in the panorama's camera frame: rows (right, up, forward), (3, 3).

    ``forward`` is the ray at (lon, lat) = (yaw, pitch); ``right`` points towards increasing longitude
    (so the crop shows the scene unmirrored, as the panorama does) and ``up`` towards increasing latitude.
    """
    forward = lonlat_to_ray(np.float64(yaw), np.float64(pitch))
    right = np.array([math.cos(yaw), 0.0, -math.sin(yaw)])
    up = np.array([-math.sin(pitch) * math.sin(yaw), math.cos(pitch), -math.sin(pitch) * math.cos(yaw)])
    return np.stack([right, up, forward])


def crop_pixels_to_rays(
    x: np.ndarray, y: np.ndarray, size: int, focal: float, basis: np.ndarray
) -> np.ndarray:
    """Crop pixel coordinates (pixel centres at integers, x right, y down) -> unit rays (..., 3) in the
    panorama frame."""
    c = (size - 1) / 2.0
    dx = (np.asarray(x, np.float64) - c)[..., None]
    dy = (np.asarray(y, np.float64) - c)[..., None]
    d = dx * basis[0] - dy * basis[1] + focal * basis[2]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def crop_geometry(width: int, config: SiftConfig) -> tuple[int, float, list[np.ndarray]]:
    """Size (pixels), focal length (pixels) and bases of the crops for a panorama of ``width`` columns.

    The focal length matches the panorama's angular resolution at the crop centre: f = width / 2 pi.
    """
    focal = width / (2.0 * math.pi)
    size = int(round(2.0 * focal * math.tan(math.radians(config.fov_deg) / 2.0)))
    bases = []
    for pitch, count in config.crops:
        for k in range(int(count)):
            bases.append(crop_basis(2.0 * math.pi * k / count - math.pi, math.radians(pitch)))
    return size, focal, bases


def crop_maps(
    width: int, height: int, size: int, focal: float, basis: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """cv2.remap maps (size, size) float32 of one crop into a panorama padded by ``CROP_PAD`` columns on
    each side (so bilinear sampling wraps around the seam)."""
    ys, xs = np.mgrid[0:size, 0:size]
    u, v = ray_to_uv(crop_pixels_to_rays(xs, ys, size, focal, basis))
    return (u_to_column(u, width) + CROP_PAD).astype(np.float32), v_to_row(v, height).astype(np.float32)


@lru_cache(maxsize=2)
def _cached_crops(width: int, height: int, crops: tuple, fov_deg: float):
    """Size, focal length and (basis, map_x, map_y) of every crop. The crops of one ring differ only in
    yaw, which shifts u: each ring's first crop is mapped (:func:`crop_maps`) and the others get its rows
    and its columns moved by k / count of the width, 16 crops for the price of 3."""
    size, focal, bases = crop_geometry(width, SiftConfig(crops=crops, fov_deg=fov_deg))
    ys, xs = np.mgrid[0:size, 0:size]
    out, first = [], 0
    for _, count in crops:
        u, v = ray_to_uv(crop_pixels_to_rays(xs, ys, size, focal, bases[first]))
        rows = v_to_row(v, height).astype(np.float32)
        for k in range(int(count)):
            columns = u_to_column(wrap_u(u + k / count), width) + CROP_PAD
            out.append((bases[first + k], columns.astype(np.float32), rows))
        first += int(count)
    return size, focal, out


def pad_columns(gray: np.ndarray) -> np.ndarray:
    """Panorama (H, W) with ``CROP_PAD`` columns wrapped around onto each side."""
    return np.concatenate([gray[:, -CROP_PAD:], gray, gray[:, :CROP_PAD]], axis=1)


def render_crop(gray: np.ndarray, size: int, focal: float, basis: np.ndarray) -> np.ndarray:
    """Resample a panorama (H, W) into one perspective crop (size, size), bilinear, wrapping at the seam."""
    h, w = gray.shape
    map_x, map_y = crop_maps(w, h, size, focal, basis)
    return cv2.remap(pad_columns(gray), map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


@dataclass(frozen=True)
class Features:
    """Keypoints of one panorama: unit bearings (N, 3) in its camera frame and RootSIFT (N, 128)."""

    bearings: np.ndarray
    descriptors: np.ndarray

    def __len__(self) -> int:
        return len(self.bearings)


def _to_gray_u8(image: np.ndarray, max_width: int) -> np.ndarray:
    image = np.asarray(image, dtype=np.float32)
    if image.ndim != 3 or image.shape[2] != 3 or image.shape[1] != 2 * image.shape[0]:
        raise GeometryError(f"expected an equirectangular RGB image (H, 2H, 3), got shape {image.shape}")
    if image.shape[1] > max_width:
        image = cv2.resize(image, (max_width, max_width // 2), interpolation=cv2.INTER_AREA)
    gray = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
    return np.clip(gray * 255.0 + 0.5, 0, 255).astype(np.uint8)


def extract_features(image: np.ndarray, config: SiftConfig = SiftConfig()) -> tuple[Features, int]:
    """SIFT keypoints of a panorama from its perspective crops.

    Args:
        image: float32 RGB (H, 2H, 3) in [0, 1].
    Returns:
        The features and the processed panorama width (pixels), which sets the pixel size.
    Raises:
        GeometryError: the image is not a (H, 2H, 3) panorama.
    """
    gray = _to_gray_u8(image, config.max_width)
    height, width = gray.shape
    size, focal, crops = _cached_crops(width, height, tuple(config.crops), config.fov_deg)
    forwards = np.stack([c[0][2] for c in crops])
    padded = pad_columns(gray)

    def detect(crop_maps):
        _, map_x, map_y = crop_maps
        crop = cv2.remap(padded, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return cv2.SIFT_create(nfeatures=config.max_features, contrastThreshold=config.contrast_threshold).detectAndCompute(crop, None)

    # OpenCV's SIFT runs on one core and releases the GIL: the crops go to a thread per core (same
    # results as in turn, in half the time on 2 cores).
    with ThreadPoolExecutor(max_workers=min(os.cpu_count() or 1, len(crops))) as pool:
        detected = list(pool.map(detect, crops))
    bearings, descriptors = [], []
    lowest = math.sin(math.radians(config.lowest_lat_deg))
    for k, ((basis, _, _), (keypoints, desc)) in enumerate(zip(crops, detected, strict=True)):
        if desc is None or len(keypoints) == 0:
            continue
        pts = np.array([kp.pt for kp in keypoints], dtype=np.float64)
        rays = crop_pixels_to_rays(pts[:, 0], pts[:, 1], size, focal, basis)
        # The crop whose centre is nearest keeps the keypoint; the tripod below the camera is dropped.
        own = ((rays @ forwards.T).argmax(1) == k) & (rays[:, 1] > lowest)
        bearings.append(rays[own])
        descriptors.append(desc[own])
    if not bearings:
        return Features(np.zeros((0, 3)), np.zeros((0, 128), np.float32)), width
    desc = np.concatenate(descriptors).astype(np.float32)
    desc = np.sqrt(desc / np.maximum(desc.sum(1, keepdims=True), 1e-12))  # RootSIFT
    return Features(np.concatenate(bearings), desc), width


# Rows of A's descriptors compared with all of B's at once in match_descriptors: 1024 rows against 3000
# descriptors is a 12 MB block of distances.
MATCH_BLOCK = 1024
# Squared distances from the matrix product are off by float32 rounding of |a|^2 + |b|^2 (about 1e-7 for
# RootSIFT); where a decision rests on a smaller difference than this, the distances are computed directly.
NEAR_TIE = 1e-5


def _two_nearest(sq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Along each row of a block of squared distances: the nearest's index, its and the second's distance
    (inf where there is no second). The nearest's entries are overwritten."""
    index = sq.argmin(1)
    at = (np.arange(sq.shape[0]), index)
    nearest = sq[at]
    sq[at] = np.inf
    return index, nearest, sq.min(1)


def _exact_two_nearest(query: np.ndarray, pool: np.ndarray) -> tuple[int, float, float]:
    d = np.sqrt(np.square(pool - query[None, :]).sum(1))
    order = np.argsort(d, kind="stable")[:2]
    return int(order[0]), float(d[order[0]]) ** 2, float(d[order[1]]) ** 2 if len(order) > 1 else np.inf


def _squared_distances(rows: np.ndarray, pool: np.ndarray, pool_norms: np.ndarray) -> np.ndarray:
    """(len(rows), len(pool)) squared distances ``(|r|^2 + |p|^2) - 2 r.p``, in two arrays. Rounding
    leaves twins slightly below 0; they are ties, computed directly."""
    product = rows @ pool.T
    product *= -2.0
    sq = np.add.outer(np.einsum("ij,ij->i", rows, rows), pool_norms)
    sq += product
    return sq


def _nearest_of_each(query: np.ndarray, pool: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each row of ``query``: its nearest row of ``pool``, that one's and the second's squared
    distance, from blocks of :data:`MATCH_BLOCK` rows against the whole pool, with the distances
    computed directly where the two nearest are within :data:`NEAR_TIE`."""
    norms = np.einsum("ij,ij->i", pool, pool)
    first, d1, d2 = np.empty(len(query), int), np.empty(len(query), np.float32), np.empty(len(query), np.float32)
    for start in range(0, len(query), MATCH_BLOCK):
        rows = slice(start, start + MATCH_BLOCK)
        first[rows], d1[rows], d2[rows] = _two_nearest(_squared_distances(query[rows], pool, norms))
    for r in np.flatnonzero((d2 - d1 < NEAR_TIE) | (d1 < NEAR_TIE)):
        first[r], d1[r], d2[r] = _exact_two_nearest(query[r], pool)
    return first, d1, d2


def match_descriptors(
    desc_a: np.ndarray, desc_b: np.ndarray, ratio: float = 0.8, mutual: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest-neighbour matches A -> B passing Lowe's ratio test (and, if ``mutual``, B -> A agrees).

    Brute force, as OpenCV's ``BFMatcher`` (L2), but the squared distances ``|a|^2 + |b|^2 - 2 a.b`` of a
    block of A's descriptors to all of B's come from one matrix product, and each row's two nearest
    from it give the ratio test. The mutual check needs B's nearest in A only for the descriptors of B
    that some match of A chose: those alone are compared with all of A. Where a ratio test or a nearest
    neighbour rests on a difference within :data:`NEAR_TIE`, those distances are computed directly.

    Returns:
        Index arrays (M,) into A's and B's descriptors.
    """
    if len(desc_a) < 2 or len(desc_b) < 2:
        return np.zeros(0, int), np.zeros(0, int)
    a = np.asarray(desc_a, np.float32)
    b = np.asarray(desc_b, np.float32)
    first, d1, d2 = _nearest_of_each(a, b)
    for r in np.flatnonzero(np.abs(d1 - ratio**2 * d2) < NEAR_TIE):
        first[r], d1[r], d2[r] = _exact_two_nearest(a[r], b)
    keep = np.sqrt(d1) < ratio * np.sqrt(d2)
    ia, ib = np.flatnonzero(keep), first[keep]
    if mutual and len(ia):
        chosen, where = np.unique(ib, return_inverse=True)
        back = _nearest_of_each(b[chosen], a)[0]
        keep = back[where] == ia
        ia, ib = ia[keep], ib[keep]
    return ia, ib


@dataclass(frozen=True)
class Matches:
    """Tentative SIFT matches of a pair: unit bearings (M, 3) in each camera's frame, the keypoint counts
    and the smaller processed panorama width (pixels), which sets the pixel size."""

    bearings_a: np.ndarray
    bearings_b: np.ndarray
    features_a: int
    features_b: int
    width: int

    def __len__(self) -> int:
        return len(self.bearings_a)


def match_panoramas(image_a: np.ndarray, image_b: np.ndarray, config: SiftConfig = SiftConfig()) -> Matches:
    """Features of both panoramas, matched (steps 1 and 2 of the module docstring).

    Raises:
        GeometryError: an image is not a (H, 2H, 3) panorama.
    """
    return match_features(extract_features(image_a, config), extract_features(image_b, config), config)


def match_features(
    features_a: tuple[Features, int], features_b: tuple[Features, int], config: SiftConfig = SiftConfig()
) -> Matches:
    """Two panoramas' :func:`extract_features` outputs, matched (a view in several pairs is extracted once)."""
    (feats_a, width_a), (feats_b, width_b) = features_a, features_b
    ia, ib = match_descriptors(feats_a.descriptors, feats_b.descriptors, config.ratio, config.mutual)
    return Matches(feats_a.bearings[ia], feats_b.bearings[ib], len(feats_a), len(feats_b),
                   min(width_a, width_b))


@dataclass(frozen=True)
class DirectionConfig:
    """Settings of :func:`direction_given_rotation`.

    On 100 synthetic validation pairs (seed 8000), after the wall-direction snap, windows of 20, 30 and 45
    deg, thresholds of 3, 5 and 8 px and 3 or 5 inliers all gave T-mAA@10 between 0.889 and 0.905 (0.776
    without this step); these settings gave 0.889.

    Attributes:
        window_deg: the direction is searched this far either side of the prior's.
        step_deg: grid step of the search.
        threshold_px: inlier threshold on the epipolar error (panorama pixels at the processed width).
        min_inliers: fewer inliers keep the prior's direction.
    """

    window_deg: float = 20.0
    step_deg: float = 0.05
    threshold_px: float = 5.0
    min_inliers: int = 5


def direction_given_rotation(
    rotation_deg: float, prior_deg: float, matches: Matches, config: DirectionConfig = DirectionConfig()
) -> tuple[float | None, int]:
    """The direction of B's centre seen from A (degrees of longitude) from SIFT matches, the rotation known.

    With the rotation fixed, each match constrains the one remaining unknown of the bearings' pose, the
    translation's direction phi (``t . ((R f_B) x f_A) = 0``). The direction with the smallest truncated
    sum of epipolar errors is searched on a grid within ``window_deg`` of ``prior_deg``, which also fixes
    its sign. Few matches suffice where the network's boundaries leave the direction a few degrees off.
    Returns (phi in degrees, inliers), or (None, inliers) when fewer than ``min_inliers`` fit.
    """
    if len(matches) < config.min_inliers:
        return None, 0
    steps = int(round(config.window_deg / config.step_deg))
    grid = math.radians(prior_deg) + np.radians(np.arange(-steps, steps + 1) * config.step_deg)
    errors = epipolar_errors(np.full(len(grid), math.radians(rotation_deg)), grid,
                             matches.bearings_a, matches.bearings_b)  # (K, M)
    threshold = config.threshold_px * 2.0 * math.pi / matches.width
    best = int(np.argmin(np.minimum(errors, threshold).sum(1)))
    inliers = int((errors[best] < threshold).sum())
    if inliers < config.min_inliers:
        return None, inliers
    return math.degrees(float(grid[best])), inliers


# --------------------------------------------------------------------------------------------------
# Translation scale from the layouts
# --------------------------------------------------------------------------------------------------
def scale_bounds(
    theta: float,
    phi: float,
    fa: np.ndarray,
    fb: np.ndarray,
    depth_a: np.ndarray,
    depth_b: np.ndarray,
    u_grid: np.ndarray,
    min_parallax_deg: float = 2.0,
) -> np.ndarray:
    """Upper bounds on the baseline length (camera heights) from inlier matches and the two layouts.

    A match triangulated with a unit baseline at horizontal distance r from a camera lies inside the room,
    so ``scale <= d / r`` with d that view's horizon depth at the match's column; below the horizon, at
    height lam f_y, it lies above the floor, so ``scale <= 1 / (lam |f_y|)``. Points on the walls or the
    floor reach the bound.

    Args:
        theta, phi: the pose (radians); fa, fb: (M, 3) unit bearings of the inliers.
        depth_a, depth_b: (N,) horizon depths of the two views at columns ``u_grid`` (N,).
    Returns:
        (K,) finite positive bounds (up to four per match).
    """
    lam_a, lam_b, det = triangulate(np.float64(theta), np.float64(phi), fa, fb)
    ok = (lam_a > 0) & (lam_b > 0) & (det > math.sin(math.radians(min_parallax_deg)) ** 2)
    out = []
    for f, lam, depth in ((fa[ok], lam_a[ok], depth_a), (fb[ok], lam_b[ok], depth_b)):
        u, _ = ray_to_uv(f)
        wall = sample_cyclic(np.asarray(depth, np.float64), np.asarray(u_grid, np.float64), u)
        out.append(wall / (lam * np.hypot(f[:, 0], f[:, 2])))
        below = f[:, 1] < -math.sin(math.radians(10.0))
        out.append(1.0 / (lam[below] * -f[below, 1]))
    bounds = np.concatenate(out) if out else np.zeros(0)
    return bounds[np.isfinite(bounds) & (bounds > 0)]


def robust_scale(
    bounds: np.ndarray, bandwidth: float = 0.03, min_support: int = 5
) -> tuple[float | None, int]:
    """Peak of a Gaussian kernel density of log(bounds), refined as the median of the bounds within one
    bandwidth of it. Returns (scale or None when fewer than ``min_support`` bounds are near the peak,
    the number of supporting bounds)."""
    if len(bounds) < min_support:
        return None, len(bounds)
    logs = np.log(bounds)
    grid = np.arange(logs.min(), logs.max() + bandwidth / 4, bandwidth / 4)
    density = np.exp(-0.5 * ((grid[:, None] - logs[None]) / bandwidth) ** 2).sum(1)
    peak = grid[int(np.argmax(density))]
    near = np.abs(logs - peak) < bandwidth
    support = int(near.sum())
    if support < min_support:
        return None, support
    return float(np.exp(np.median(logs[near]))), support


# --------------------------------------------------------------------------------------------------
# Registration
# --------------------------------------------------------------------------------------------------
def register_sift(
    image_a: np.ndarray,
    image_b: np.ndarray,
    *,
    depth_a: np.ndarray | None = None,
    depth_b: np.ndarray | None = None,
    u_grid: np.ndarray | None = None,
    seed: int = 0,
    config: SiftConfig = SiftConfig(),
    matches: Matches | None = None,
) -> Registration:
    """Register panorama B to panorama A with SIFT matches and an upright two-view solver.

    Args:
        image_a, image_b: float32 RGB (H, 2H, 3) in [0, 1] (``gprcli.image.read_panorama``).
        depth_a, depth_b: optional per-column horizon depths (N,) of each view's layout (camera heights)
            at columns ``u_grid`` (N,); with all three the translation gets its length.
        seed: RANSAC seed (deterministic).
        matches: the pair's :func:`match_panoramas`, if already computed (the images are then unused).
    Returns:
        A :class:`Registration` with method "sift": ``a_from_b`` (translation of unit length unless
        ``extra["translation_scale_known"]``), inliers / tentative matches, and in ``extra`` the keypoint
        counts, the scale support and the median inlier error (degrees). Failures (too few features,
        matches or inliers, a bad image, depth arrays missing one of the three or of different lengths)
        are returned as ``Registration.failed``, never raised.
    """
    given = [x is not None for x in (depth_a, depth_b, u_grid)]
    if any(given) and not all(given):
        return Registration.failed("depth_a, depth_b and u_grid must be given together (or none of them)",
                                   METHOD)
    if all(given):
        depth_a, depth_b, u_grid = (np.asarray(x, np.float64).reshape(-1) for x in (depth_a, depth_b, u_grid))
        if not len(depth_a) == len(depth_b) == len(u_grid) > 0:
            return Registration.failed(
                f"depth_a, depth_b and u_grid must have one length, got {len(depth_a)}, {len(depth_b)} "
                f"and {len(u_grid)}", METHOD,
            )
    if matches is None:
        try:
            matches = match_panoramas(image_a, image_b, config)
        except GeometryError as err:
            return Registration.failed(str(err), METHOD)
    extra = {"features_a": matches.features_a, "features_b": matches.features_b}
    if min(matches.features_a, matches.features_b) < config.min_matches:
        return Registration.failed(
            f"too few SIFT features ({matches.features_a} in A, {matches.features_b} in B; "
            f"{config.min_matches} needed)", METHOD, **extra,
        )
    m = len(matches)
    if m < config.min_matches:
        return Registration.failed(
            f"only {m} SIFT matches pass the ratio test ({config.min_matches} needed)", METHOD, m, **extra
        )
    fa, fb = matches.bearings_a, matches.bearings_b
    threshold = config.threshold_px * 2.0 * math.pi / matches.width
    fit = ransac_upright(fa, fb, threshold, hypotheses=config.hypotheses, seed=seed)
    n_in = fit.n_inliers
    if n_in < config.min_inliers:
        return Registration.failed(
            f"only {n_in} of {m} SIFT matches agree on one pose (at least {config.min_inliers} needed)",
            METHOD, m, **extra,
        )
    scale, support = None, 0
    if all(given):
        bounds = scale_bounds(fit.theta, fit.phi, fa[fit.inliers], fb[fit.inliers], depth_a, depth_b,
                              u_grid, config.min_parallax_deg)
        scale, support = robust_scale(bounds, config.scale_bandwidth, config.min_scale_support)
    length = 1.0 if scale is None else scale
    translation = (length * math.sin(fit.phi), length * math.cos(fit.phi))
    extra.update(
        translation_scale_known=scale is not None,
        scale_support=support,
        median_error_deg=float(np.degrees(np.median(fit.errors[fit.inliers]))),
    )
    pose = Pose(math.degrees(fit.theta), translation)
    log.debug("sift: %d/%d keypoints, %d matches, %d inliers, scale %s", matches.features_a, matches.features_b, m, n_in,
              "unknown" if scale is None else f"{scale:.3f}")
    conf = confidence_score(n_in, m, np.ones(n_in))
    return Registration("ok", pose, "", n_in, m, conf, METHOD, extra)


__all__ = [
    "SiftConfig",
    "Features",
    "crop_basis",
    "crop_pixels_to_rays",
    "crop_geometry",
    "crop_maps",
    "render_crop",
    "extract_features",
    "match_descriptors",
    "Matches",
    "match_panoramas",
    "DirectionConfig",
    "direction_given_rotation",
    "scale_bounds",
    "robust_scale",
    "register_sift",
]
