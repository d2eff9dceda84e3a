"""Registration of view B to view A: pose hypotheses from several cues, chosen by image evidence.

Parts:
- :mod:`~gprcli.registration.result`: :class:`Registration`, the outcome of any method.
- :mod:`~gprcli.registration.rigid`: rigid fits and RANSAC on matched floor-plane points.
- :mod:`~gprcli.registration.network`: the network's per-column correspondences as matched points.
- :mod:`~gprcli.registration.outline`: the layout cue (outline residuals, agreement, refinement).
"""

from gprcli.registration.network import match_points, register_prediction, sample_cyclic, sample_depth
from gprcli.registration.outline import (
    layout_agreement,
    nearest_on_polygon,
    outline_distances,
    outline_residuals,
    refine_pose,
)
from gprcli.registration.result import Registration, confidence_score
from gprcli.registration.rigid import (
    RansacConfig,
    fit_rigid,
    msac_cost,
    normalised_residuals,
    ransac_rigid,
)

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
    "outline_distances",
    "layout_agreement",
    "nearest_on_polygon",
    "sample_cyclic",
    "sample_depth",
    "match_points",
    "register_prediction",
]
