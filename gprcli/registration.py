"""Registration of two views from per-column correspondences and layouts (GPR-Net's pose head).

Per-column prediction (boundaries, correspondence, covisibility) -> matched floor-plane points of both
views -> RANSAC over a 2-point minimal solver for the 3-DoF rigid transform -> least-squares refit -> Pose.
"""

from __future__ import annotations

import dataclasses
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


def nearest_on_polygon(points: np.ndarray, polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For (M, 2) points, the nearest point on a polygon's boundary and that edge's unit normal."""
    start = polygon
    edge = np.roll(polygon, -1, axis=0) - polygon
    length2 = np.maximum((edge**2).sum(1), 1e-12)
    rel = points[:, None, :] - start[None]  # (M, K, 2)
    t = np.clip((rel * edge[None]).sum(-1) / length2[None], 0.0, 1.0)
    foot = start[None] + t[..., None] * edge[None]
    nearest = np.argmin(((points[:, None, :] - foot) ** 2).sum(-1), axis=1)
    rows = np.arange(len(points))
    normal = np.stack([-edge[:, 1], edge[:, 0]], -1) / np.sqrt(length2)[:, None]
    return foot[rows, nearest], normal[nearest]


def outline_residuals(
    theta_deg: float,
    t: np.ndarray,
    layout_a: Layout,
    layout_b: Layout,
    prediction: Prediction,
    config: RansacConfig,
    min_covisibility: float = 0.5,
) -> tuple[np.ndarray, np.ndarray]:
    """How far each view's co-visible boundary points land from the other view's outline under a pose.

    B's points go into A's frame and are measured against A's outline, A's into B's against B's; each
    signed point-to-edge distance is divided by the point's distance from its own camera (at least
    ``min_scale``; boundary errors grow with it). Returns residuals (M,) and their Jacobian (M, 3) in
    (theta radians, tx, tz).
    """
    points_b = layout_b.points[prediction.covisibility[1] >= min_covisibility]
    points_a = layout_a.points[prediction.covisibility[0] >= min_covisibility]
    scale = np.maximum(np.linalg.norm(np.concatenate([points_b, points_a]), axis=1), config.min_scale)
    forward = Pose(theta_deg, tuple(t))
    q = forward.apply(points_b)  # B's points in A's frame: R p_b + t
    foot, normal = nearest_on_polygon(q, layout_a.raw_polygon)
    r_b = ((q - foot) * normal).sum(1)
    rel = q - np.asarray(t)  # R p_b, whose derivative in theta is (z, -x)
    j_b = np.stack([normal[:, 0] * rel[:, 1] - normal[:, 1] * rel[:, 0], normal[:, 0], normal[:, 1]], -1)
    p = forward.inverse().apply(points_a)  # A's points in B's frame: R(-theta) (p_a - t)
    foot, normal = nearest_on_polygon(p, layout_b.raw_polygon)
    r_a = ((p - foot) * normal).sum(1)
    c, s = math.cos(math.radians(theta_deg)), math.sin(math.radians(theta_deg))
    # d p / d t = -R(-theta), whose rows are (c, -s) and (s, c) for (x, z); d p / d theta = (-z, x) of p
    n_rt = -np.stack([normal[:, 0] * c + normal[:, 1] * s, -normal[:, 0] * s + normal[:, 1] * c], -1)
    j_a = np.concatenate([(-normal[:, 0] * p[:, 1] + normal[:, 1] * p[:, 0])[:, None], n_rt], -1)
    return np.concatenate([r_b, r_a]) / scale, np.concatenate([j_b, j_a]) / scale[:, None]


def layout_agreement(pose: Pose, layout_a: Layout, layout_b: Layout, prediction: Prediction,
                     config: RansacConfig = RansacConfig()) -> float:
    """Fraction of both views' co-visible boundary points that land within ``refine_threshold`` of the
    other view's outline under ``pose`` (0 when there are none): a score for a pose from any method."""
    r, _ = outline_residuals(pose.rotation_deg, pose.t, layout_a, layout_b, prediction, config)
    return float(np.mean(np.abs(r) < config.refine_threshold)) if len(r) else 0.0


def refine_pose(
    pose: Pose,
    layout_a: Layout,
    layout_b: Layout,
    prediction: Prediction,
    config: RansacConfig,
    fix_rotation: bool = False,
) -> tuple[Pose, bool]:
    """Refine a pose by aligning each view's co-visible boundary points with the other view's outline.

    RANSAC's pose rests on the predicted correspondences; the layouts themselves say more about the
    pose: every co-visible boundary point of B must land on A's outline, and every one of A's on B's.
    Gauss-Newton on :func:`outline_residuals`; points farther off than ``refine_threshold`` are outliers.
    The refined pose is kept if at least as many points fit it as fitted the original. With
    ``fix_rotation`` only the translation moves.
    Returns (pose, whether it was refined).
    """
    if config.refine_iterations <= 0:
        return pose, False
    theta, t = pose.rotation_deg, pose.t.copy()
    r, _ = outline_residuals(theta, t, layout_a, layout_b, prediction, config)
    if len(r) < config.min_inliers:
        return pose, False
    start_inliers = int((np.abs(r) < config.refine_threshold).sum())
    for _ in range(config.refine_iterations):
        r, jac = outline_residuals(theta, t, layout_a, layout_b, prediction, config)
        inlier = np.abs(r) < config.refine_threshold
        if inlier.sum() < 3:
            return pose, False
        if fix_rotation:
            step = np.concatenate([[0.0], np.linalg.lstsq(jac[inlier, 1:], -r[inlier], rcond=None)[0]])
        else:
            step = np.linalg.lstsq(jac[inlier], -r[inlier], rcond=None)[0]
        theta += math.degrees(step[0])
        t = t + step[1:]
        if abs(step[0]) < 1e-7 and np.abs(step[1:]).max() < 1e-7:
            break
    r, _ = outline_residuals(theta, t, layout_a, layout_b, prediction, config)
    if int((np.abs(r) < config.refine_threshold).sum()) < start_inliers:
        return pose, False
    return Pose(theta, tuple(t)), True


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
    reg = ransac_rigid(points_a, points_b, weights, config, method)
    if not reg.ok:
        return reg
    pose, refined = refine_pose(reg.a_from_b, layout_a, layout_b, prediction, config)
    if refined:  # the refined pose must still explain RANSAC's inliers about as well (MSAC cost)
        before = normalised_residuals(reg.a_from_b, points_a, points_b, config.min_scale)
        keep = before < config.threshold
        after = normalised_residuals(pose, points_a[keep], points_b[keep], config.min_scale)
        threshold = config.threshold
        refined = (msac_cost(after, weights[keep], threshold)
                   <= config.refine_cost_ratio * msac_cost(before[keep], weights[keep], threshold))
    return dataclasses.replace(reg, a_from_b=pose if refined else reg.a_from_b,
                               extra={**reg.extra, "refined": refined, "ransac_pose": reg.a_from_b})


__all__ = [
    "Registration",
    "RansacConfig",
    "fit_rigid",
    "ransac_rigid",
    "confidence_score",
    "refine_pose",
    "normalised_residuals",
    "msac_cost",
    "outline_residuals",
    "layout_agreement",
    "nearest_on_polygon",
    "sample_cyclic",
    "sample_depth",
    "match_points",
    "register_prediction",
]
