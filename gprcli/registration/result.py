"""The outcome of registering view B to view A, whatever the method."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gprcli.geometry.pose import Pose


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
