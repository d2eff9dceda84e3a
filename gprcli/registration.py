"""Registration of two views from per-column correspondences and layouts (GPR-Net's pose head).

Per-column prediction (boundaries, correspondence, covisibility) -> matched floor-plane points of both
views -> RANSAC over a 2-point minimal solver for the 3-DoF rigid transform -> least-squares refit -> Pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gprcli.geometry.equirect import depth_to_points, u_to_column
from gprcli.geometry.pose import Pose
from gprcli.layout import Layout
from gprcli.types import Prediction


@dataclass(frozen=True)
class Registration:
    """Outcome of registering view B to view A.

    Attributes:
        status: "ok" or "failed".
        a_from_b: the pose (None when failed).
        reason: why it failed ("" when ok).
        inliers: number of correspondences consistent with the pose.
        correspondences: number of candidate correspondences that entered RANSAC.
        confidence: in [0, 1], see :func:`confidence_score`.
        method: which method produced it.
        extra: method-specific details (e.g. ``translation_scale_known``).
    """

    status: str
    a_from_b: Pose | None
    reason: str = ""
    inliers: int = 0
    correspondences: int = 0
    confidence: float = 0.0
    method: str = "gprnet"
    extra: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @classmethod
    def failed(cls, reason: str, method: str = "gprnet", correspondences: int = 0, **extra) -> Registration:
        return cls("failed", None, reason, 0, correspondences, 0.0, method, dict(extra))


# --------------------------------------------------------------------------------------------------
# Rigid 2D fitting
# --------------------------------------------------------------------------------------------------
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
            camera A, at least ``min_scale``): boundary errors grow with distance.
        min_scale: camera heights; distances below it count as this.
        min_inliers: fewer inliers than this fails the registration.
        min_spread: the inliers must spread at least this far (camera heights, standard deviation) across
            their principal direction; points on one line leave the translation along it unconstrained.
        refits: rounds of inlier re-selection and least-squares refit.
        seed: random seed (results are deterministic).
    """

    hypotheses: int = 512
    threshold: float = 0.06
    min_scale: float = 0.5
    min_inliers: int = 6
    min_spread: float = 0.05
    refits: int = 3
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
    # MSAC score: inliers count by how well they fit, outliers by the threshold.
    cost = (np.minimum(norm_res, config.threshold) ** 2 * w[None]).sum(1)
    best = int(np.argmin(cost))
    inlier = norm_res[best] < config.threshold

    pose = None
    for _ in range(config.refits):
        if inlier.sum() < 2:
            break
        pose = fit_rigid(points_a[inlier], points_b[inlier], w[inlier])
        res = np.linalg.norm(pose.apply(points_b) - points_a, axis=1) / scale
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
    pose = fit_rigid(points_a[inlier], points_b[inlier], w[inlier])
    return Registration(
        "ok",
        pose,
        "",
        n_in,
        m,
        confidence_score(n_in, m, w[inlier]),
        method,
    )


def confidence_score(inliers: int, candidates: int, inlier_weights: np.ndarray) -> float:
    """Confidence in [0, 1]: inlier ratio x mean inlier weight x a factor that saturates at 32 inliers.

    A pose backed by few correspondences, or by correspondences the network doubted, scores low.
    """
    if candidates == 0 or inliers == 0:
        return 0.0
    ratio = inliers / candidates
    mean_w = float(np.clip(np.mean(inlier_weights), 0.0, 1.0))
    support = min(1.0, inliers / 32.0)
    return float(np.clip(ratio * mean_w * support, 0.0, 1.0))


# --------------------------------------------------------------------------------------------------
# From per-column predictions to matched points
# --------------------------------------------------------------------------------------------------
def sample_cyclic(values: np.ndarray, u_grid: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Linear interpolation of per-column ``values`` (N,) given at ``u_grid`` (N equally spaced column
    centres) at arbitrary u, wrapping around the seam."""
    n = len(u_grid)
    col = u_to_column(np.asarray(u, dtype=np.float64) % 1.0, n)  # column-centre coordinates
    c0 = np.floor(col).astype(int)
    f = col - c0
    return values[c0 % n] * (1.0 - f) + values[(c0 + 1) % n] * f


def sample_depth(depth: np.ndarray, u_grid: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Horizon depth at arbitrary u from per-column depth at N equally spaced columns, around the seam.

    The ray at u is intersected with the chord between the boundary points of its two neighbouring
    columns, which is exact wherever both lie on one wall (linear interpolation of depth is not); where
    the chord is nearly parallel to the ray (a corner seen edge-on) the depth is interpolated linearly.
    """
    n = len(u_grid)
    u = np.asarray(u, dtype=np.float64) % 1.0
    col = u_to_column(u, n)
    c0 = np.floor(col).astype(int) % n
    c1 = (c0 + 1) % n
    p0 = depth_to_points(depth[c0], u_grid[c0])
    p1 = depth_to_points(depth[c1], u_grid[c1])
    ray = depth_to_points(np.ones_like(u), u)
    e = p1 - p0
    denom = ray[:, 0] * e[:, 1] - ray[:, 1] * e[:, 0]
    num = p0[:, 0] * e[:, 1] - p0[:, 1] * e[:, 0]
    linear = sample_cyclic(depth, u_grid, u)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / denom
    ok = (np.abs(denom) > 1e-9 * np.linalg.norm(e, axis=1)) & (t > 0) & np.isfinite(t)
    ok &= np.abs(t - linear) < 0.5 * linear  # a far-off hit means the chord spans a corner or a gap
    return np.where(ok, t, linear)


def match_points(
    layout_a: Layout,
    layout_b: Layout,
    prediction: Prediction,
    min_covisibility: float = 0.5,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Matched floor-plane points from both directions of the per-column correspondence.

    For view A's column u_i with covisibility >= ``min_covisibility``, A's boundary point at u_i is matched
    with B's boundary point at the predicted column o_i (B's horizon depth interpolated around the seam);
    and the same from B to A.

    Returns:
        points_a (M, 2), points_b (M, 2), weights (M,) = covisibility.
    """
    u = prediction.u
    out_a, out_b, out_w = [], [], []
    for k, (own, other) in enumerate(((layout_a, layout_b), (layout_b, layout_a))):
        cov = prediction.covisibility[k]
        keep = cov >= min_covisibility
        if not keep.any():
            continue
        u_own = u[keep]
        u_other = prediction.correspondence[k][keep] % 1.0
        p_own = depth_to_points(sample_depth(own.depth, own.u, u_own), u_own)
        p_other = depth_to_points(sample_depth(other.depth, other.u, u_other), u_other)
        pa, pb = (p_own, p_other) if k == 0 else (p_other, p_own)
        out_a.append(pa)
        out_b.append(pb)
        out_w.append(cov[keep])
    if not out_a:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)
    return np.concatenate(out_a), np.concatenate(out_b), np.concatenate(out_w)


def register_prediction(
    layout_a: Layout,
    layout_b: Layout,
    prediction: Prediction,
    config: RansacConfig = RansacConfig(),
    method: str = "gprnet",
) -> Registration:
    """a_from_b from two layouts and the pair's per-column correspondence and covisibility."""
    points_a, points_b, weights = match_points(layout_a, layout_b, prediction)
    if len(points_a) == 0:
        return Registration.failed("no column is predicted co-visible in the two views", method, 0)
    return ransac_rigid(points_a, points_b, weights, config, method)


__all__ = [
    "Registration",
    "RansacConfig",
    "fit_rigid",
    "ransac_rigid",
    "confidence_score",
    "sample_cyclic",
    "sample_depth",
    "match_points",
    "register_prediction",
]
