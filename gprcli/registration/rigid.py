"""Rigid 3-DoF fits of matched floor-plane points: least squares and RANSAC over a 2-point minimal solver."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gprcli.geometry.pose import Pose
from gprcli.registration.result import Registration, confidence_score


def _angle(v: np.ndarray) -> np.ndarray:
    """Longitude-style angle of (X, Z) vectors: atan2(X, Z); R_y(b) adds b to it."""
    return np.arctan2(v[..., 0], v[..., 1])


def fit_rigid(points_a: np.ndarray, points_b: np.ndarray, weights: np.ndarray | None = None) -> Pose:
    """Weighted least-squares a_from_b with p_A = R_y(theta) p_B + t (2D Kabsch on (X, Z)).

    Args:
        points_a, points_b: (M, 2) matched points, M >= 2.
        weights: (M,) non-negative, or None for equal weights.
    """
    w = np.ones(len(points_a)) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    ca = (w[:, None] * points_a).sum(0)
    cb = (w[:, None] * points_b).sum(0)
    a, b = points_a - ca, points_b - cb
    # R_y(theta) b = (bx c + bz s, -bx s + bz c); maximise sum w a . R b over theta.
    s_cos = (w * (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])).sum()
    s_sin = (w * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])).sum()
    theta = math.atan2(s_sin, s_cos)
    c, s = math.cos(theta), math.sin(theta)
    t = ca - np.array([cb[0] * c + cb[1] * s, -cb[0] * s + cb[1] * c])
    return Pose(math.degrees(theta), tuple(t))


def _residuals(theta: np.ndarray, t: np.ndarray, points_a: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """Distances |R(theta_k) b_i + t_k - a_i| for K hypotheses and M points -> (K, M)."""
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    bx, bz = points_b[None, :, 0], points_b[None, :, 1]
    x = bx * c + bz * s + t[:, 0:1]
    z = -bx * s + bz * c + t[:, 1:2]
    return np.hypot(x - points_a[None, :, 0], z - points_a[None, :, 1])


@dataclass(frozen=True)
class RansacConfig:
    """RANSAC settings.

    Attributes:
        hypotheses: number of 2-point samples, all scored at once.
        threshold: inlier threshold on the residual divided by the point's scale (its distance from
            camera A, at least ``min_scale``): boundary errors grow with distance. On 100 synthetic
            validation pairs (seed 8000), with the shipped network and the refinement but before the
            Cauchy refits, 0.15, 0.2, 0.3 and 0.4 gave R-mAA@10 0.714, 0.710, 0.733 and 0.744. The
            looser 0.4 gained little and rejects more outliers as inliers, so 0.3 is the default
            (0.734 with the Cauchy refits).
        min_scale: camera heights; distances below it count as this.
        min_inliers: fewer inliers than this fails the registration.
        min_spread: the inliers must spread at least this far (camera heights, standard deviation) across
            their principal direction; points on one line leave the translation along it unconstrained.
        refits: rounds of inlier re-selection and least-squares refit.
        refine_iterations: Gauss-Newton steps of :func:`refine_pose` after RANSAC (0: off).
        refine_threshold: its outlier threshold (point-to-outline distance over distance from A).
        refine_cost_ratio: the refined pose is kept only if its squared error on RANSAC's inliers is at
            most this multiple of RANSAC's pose's (so exact correspondences keep their exact pose).
        seed: random seed (results are deterministic).
    """

    hypotheses: int = 512
    threshold: float = 0.3
    min_scale: float = 0.5
    min_inliers: int = 6
    min_spread: float = 0.05
    refits: int = 3
    refine_iterations: int = 10
    refine_threshold: float = 0.2
    refine_cost_ratio: float = 5.0
    seed: int = 0


def ransac_rigid(
    points_a: np.ndarray,
    points_b: np.ndarray,
    weights: np.ndarray | None = None,
    config: RansacConfig = RansacConfig(),
    method: str = "gprnet",
) -> Registration:
    """Robust a_from_b from matched floor-plane points; never raises on degenerate input.

    Args:
        points_a, points_b: (M, 2) matched (X, Z) points in A's and B's frames.
        weights: (M,) confidence per match in [0, 1] (e.g. covisibility), or None.
    Returns:
        A :class:`Registration`; status "failed" with a reason when there are too few points, no
        consensus, or the inliers are collinear.
    """
    points_a = np.asarray(points_a, dtype=np.float64).reshape(-1, 2)
    points_b = np.asarray(points_b, dtype=np.float64).reshape(-1, 2)
    w = np.ones(len(points_a)) if weights is None else np.asarray(weights, dtype=np.float64).reshape(-1)
    finite = np.isfinite(points_a).all(1) & np.isfinite(points_b).all(1) & np.isfinite(w) & (w > 0)
    points_a, points_b, w = points_a[finite], points_b[finite], w[finite]
    m = len(points_a)
    if m < 2:
        return Registration.failed(f"only {m} usable correspondence(s); 2 or more are needed", method, m)

    rng = np.random.default_rng(config.seed)
    k = config.hypotheses
    i = rng.choice(m, size=k, p=w / w.sum())
    j = rng.choice(m, size=k, p=w / w.sum())
    da, db = points_a[j] - points_a[i], points_b[j] - points_b[i]
    la, lb = np.linalg.norm(da, axis=1), np.linalg.norm(db, axis=1)
    # A rigid motion keeps lengths: drop samples whose two segments differ a lot or are too short.
    scale = np.maximum(np.linalg.norm(points_a, axis=1), config.min_scale)
    usable = (la > 1e-6) & (lb > 1e-6) & (np.abs(la - lb) < config.threshold * (scale[i] + scale[j]))
    if not usable.any():
        return Registration.failed("no two correspondences agree on a rigid motion", method, m)
    theta = _angle(da[usable]) - _angle(db[usable])
    c, s = np.cos(theta), np.sin(theta)
    bi = points_b[i[usable]]
    t = points_a[i[usable]] - np.stack([bi[:, 0] * c + bi[:, 1] * s, -bi[:, 0] * s + bi[:, 1] * c], -1)

    norm_res = _residuals(theta, t, points_a, points_b) / scale[None]
    best = int(np.argmin(msac_cost(norm_res, w, config.threshold)))
    inlier = norm_res[best] < config.threshold

    pose = None
    res = norm_res[best]

    def robust_fit() -> Pose:
        # Cauchy weights at 1.5x the median inlier residual: exact matches keep a loose threshold's few
        # stragglers from pulling the fit, noisy ones are weighted by how well they fit.
        sigma = max(1.5 * float(np.median(res[inlier])), 1e-9)
        return fit_rigid(points_a[inlier], points_b[inlier], w[inlier] / (1.0 + (res[inlier] / sigma) ** 2))

    for _ in range(config.refits):
        if inlier.sum() < 2:
            break
        pose = robust_fit()
        res = normalised_residuals(pose, points_a, points_b, config.min_scale)
        inlier = res < config.threshold
    n_in = int(inlier.sum())
    if pose is None or n_in < config.min_inliers:
        return Registration.failed(
            f"only {n_in} of {m} correspondences agree on one pose (at least {config.min_inliers} needed)",
            method,
            m,
        )
    centred = points_a[inlier] - points_a[inlier].mean(0)
    minor = float(np.sqrt(max(np.linalg.eigvalsh(centred.T @ centred / n_in)[0], 0.0)))
    if minor < config.min_spread:
        return Registration.failed(
            f"the {n_in} agreeing correspondences lie on one line (spread {minor:.3f} camera heights): "
            "the translation along it is not constrained",
            method,
            m,
        )
    pose = robust_fit()
    return Registration(
        "ok",
        pose,
        "",
        n_in,
        m,
        confidence_score(n_in, m, w[inlier]),
        method,
    )


def msac_cost(residuals: np.ndarray, weights: np.ndarray, threshold: float) -> np.ndarray:
    """MSAC score over the last axis: inliers count by how well they fit, outliers by the threshold."""
    return (np.minimum(residuals, threshold) ** 2 * weights).sum(-1)


def normalised_residuals(pose: Pose, points_a: np.ndarray, points_b: np.ndarray, min_scale: float) -> np.ndarray:
    """|pose(b_i) - a_i| divided by a_i's distance from camera A (at least ``min_scale``): (M,), the
    residual RANSAC thresholds (boundary errors grow with distance)."""
    scale = np.maximum(np.linalg.norm(points_a, axis=1), min_scale)
    return np.linalg.norm(pose.apply(points_b) - points_a, axis=1) / scale
