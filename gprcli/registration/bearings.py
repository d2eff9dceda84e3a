"""The bearing cue: SIFT matches score a rotation hypothesis and give its translation's direction.

With the rotation of an upright pair fixed, each bearing match ``(f_A, f_B)`` leaves one unknown, the
direction ``phi`` of B's centre seen from A: ``t . ((R f_B) x f_A) = 0`` with ``t = (sin phi, 0, cos phi)``.
So a rotation hypothesis is scored by a one-dimensional search over the whole circle of directions: the
number of matches whose angular epipolar error is under the threshold and whose triangulated point lies in
front of both cameras. The search needs no prior and no minimum of matches beyond a handful, which is what
wide baselines leave (30 to 100 tentative matches on the real ZInD pairs). A wrong rotation still collects
the matches that fit some direction by chance (3 to 10 on those pairs); the verifier
(:mod:`gprcli.registration.verifier`) compares hypotheses by their counts, not by a fixed minimum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gprcli.geometry.upright import fit_in_front


@dataclass(frozen=True)
class BearingConfig:
    """Settings of :func:`directions_given_rotations`.

    Attributes:
        step_deg: grid step of the search over the circle of directions.
        refine_step_deg: step of the second, local search around the best grid direction.
        threshold_px: inlier threshold on the epipolar error, panorama pixels at the matches' width.
    """

    step_deg: float = 0.25
    refine_step_deg: float = 0.02
    threshold_px: float = 3.0


@dataclass(frozen=True)
class BearingFit:
    """The best translation direction for one rotation.

    Attributes:
        rotation_deg: the rotation it was searched for.
        phi_deg: longitude (DESIGN section 1) of B's centre in A's frame, degrees; None without matches.
        inliers: matches that fit it (epipolar error under the threshold, in front of both cameras).
        inlier_mask: (M,) which matches.
    """

    rotation_deg: float
    phi_deg: float | None
    inliers: int
    inlier_mask: np.ndarray


def _inliers(theta: float, phi: np.ndarray, fa: np.ndarray, fb: np.ndarray,
             threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """Inlier masks (K, M) and truncated costs (K,) of K directions ``phi`` for one rotation (radians):
    the epipolar errors and cheirality of :func:`~gprcli.geometry.upright.fit_in_front`, near-parallel
    rays counting as behind (they say nothing of the direction)."""
    err, front = fit_in_front(theta, phi, fa, fb, min_parallax=0.0)
    inlier = (err < threshold) & front
    cost = np.where(inlier, err**2, threshold**2).sum(1)
    return inlier, cost


def directions_given_rotations(
    rotations_deg: list[float] | np.ndarray,
    bearings_a: np.ndarray,
    bearings_b: np.ndarray,
    width: int,
    config: BearingConfig = BearingConfig(),
    prior_deg: float | None = None,
    window_deg: float = 180.0,
) -> list[BearingFit]:
    """For each rotation, the direction of B's centre that the most matches fit (see the module docstring).

    Args:
        rotations_deg: (R,) rotation hypotheses of ``a_from_b``, degrees.
        bearings_a, bearings_b: (M, 3) unit bearings of tentative matches in A's and B's frames.
        width: panorama width (pixels) the matches were found at; it sets the pixel size.
        prior_deg, window_deg: search only within ``window_deg`` of ``prior_deg`` (another cue's
            direction); default the whole circle.
    Returns:
        R fits. Ties in the count go to the smaller truncated epipolar cost; the direction is then refined
        on a finer grid within one coarse step.
    """
    rotations = np.radians(np.asarray(rotations_deg, dtype=np.float64).reshape(-1))
    fa = np.asarray(bearings_a, dtype=np.float64).reshape(-1, 3)
    fb = np.asarray(bearings_b, dtype=np.float64).reshape(-1, 3)
    if len(fa) == 0:
        return [BearingFit(math.degrees(r), None, 0, np.zeros(0, bool)) for r in rotations]
    threshold = config.threshold_px * 2.0 * math.pi / width
    if prior_deg is None or window_deg >= 180.0:
        grid = np.radians(np.arange(0.0, 360.0, config.step_deg))
    else:
        grid = np.radians(prior_deg + np.arange(-window_deg, window_deg + 1e-9, config.step_deg))
    fine = np.radians(np.arange(-config.step_deg, config.step_deg + 1e-9, config.refine_step_deg))
    fits = []
    for theta in rotations:
        inlier, cost = _inliers(theta, grid, fa, fb, threshold)
        count = inlier.sum(1)
        best = int(np.lexsort((cost, -count))[0])
        local = grid[best] + fine
        inlier, cost = _inliers(theta, local, fa, fb, threshold)
        count = inlier.sum(1)
        k = int(np.lexsort((cost, -count))[0])
        fits.append(BearingFit(math.degrees(theta), math.degrees(local[k]) % 360.0, int(count[k]), inlier[k]))
    return fits


def inlier_mask_at(
    rotation_deg: float, phi_deg: float, bearings_a: np.ndarray, bearings_b: np.ndarray, width: int,
    config: BearingConfig = BearingConfig(),
) -> np.ndarray:
    """(M,) which matches fit one full direction hypothesis (the inliers :func:`directions_given_rotations`
    counts), e.g. a translation another cue proposed."""
    if len(bearings_a) == 0:
        return np.zeros(0, bool)
    threshold = config.threshold_px * 2.0 * math.pi / width
    inlier, _ = _inliers(math.radians(rotation_deg), np.array([math.radians(phi_deg)]),
                         np.asarray(bearings_a, np.float64), np.asarray(bearings_b, np.float64), threshold)
    return inlier[0]


__all__ = ["BearingConfig", "BearingFit", "directions_given_rotations", "inlier_mask_at"]
