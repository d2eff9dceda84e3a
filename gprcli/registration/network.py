"""The network's cue: per-column correspondences -> matched floor-plane points -> RANSAC -> outline refinement.

Per-column prediction (boundaries, correspondence, covisibility) -> matched floor-plane points of both
views -> RANSAC over a 2-point minimal solver for the 3-DoF rigid transform -> least-squares refit -> Pose
(GPR-Net's pose head).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gprcli.geometry.equirect import depth_to_points, u_to_column
from gprcli.layout import Layout
from gprcli.registration.outline import refine_pose
from gprcli.registration.result import Registration
from gprcli.registration.rigid import RansacConfig, msac_cost, normalised_residuals, ransac_rigid
from gprcli.types import Prediction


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


def translation_given_rotation(
    rotation_deg: float,
    points_a: np.ndarray,
    points_b: np.ndarray,
    weights: np.ndarray,
    config: RansacConfig = RansacConfig(),
    candidates: int = 128,
) -> tuple[np.ndarray | None, int]:
    """The translation that the most matched floor points agree on, the rotation fixed.

    With the rotation known every match gives the translation on its own, ``t_i = a_i - R b_i``: a
    one-point RANSAC over ``candidates`` of them (drawn by weight, deterministic for ``config.seed``),
    inliers by the residual over the distance from A as in :func:`ransac_rigid`, then the weighted mean of
    the inliers' translations. Returns (t (2,), inliers), or (None, 0) without matches.
    """
    points_a = np.asarray(points_a, dtype=np.float64).reshape(-1, 2)
    points_b = np.asarray(points_b, dtype=np.float64).reshape(-1, 2)
    if len(points_a) == 0:
        return None, 0
    w = np.asarray(weights, dtype=np.float64).reshape(-1)
    theta = math.radians(rotation_deg)
    c, s = math.cos(theta), math.sin(theta)
    rotated = np.stack([points_b[:, 0] * c + points_b[:, 1] * s, -points_b[:, 0] * s + points_b[:, 1] * c], -1)
    t_all = points_a - rotated
    scale = np.maximum(np.linalg.norm(points_a, axis=1), config.min_scale)
    rng = np.random.default_rng(config.seed)
    pick = rng.choice(len(t_all), size=min(candidates, len(t_all)), replace=False, p=w / w.sum())
    residual = np.linalg.norm(t_all[None] - t_all[pick][:, None], axis=-1) / scale[None]  # (K, M)
    best = int(np.argmin(msac_cost(residual, w, config.threshold)))
    inlier = residual[best] < config.threshold
    for _ in range(config.refits):
        t = (w[inlier, None] * t_all[inlier]).sum(0) / w[inlier].sum()
        inlier = np.linalg.norm(t_all - t, axis=1) / scale < config.threshold
        if not inlier.any():
            return t, 0
    return (w[inlier, None] * t_all[inlier]).sum(0) / w[inlier].sum(), int(inlier.sum())
