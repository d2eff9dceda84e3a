"""Metrics on hand-made inputs with known values (DESIGN section 4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gprcli.geometry.pose import Pose
from gprcli.metrics import (
    AGGREGATE_KEYS,
    PairResult,
    aggregate,
    delta1,
    iou2d,
    iou3d,
    mAA,
    rotation_error_deg,
    translation_error,
    translation_error_deg,
)


def _square(x0: float, z0: float, side: float) -> np.ndarray:
    return np.array([[x0, z0], [x0 + side, z0], [x0 + side, z0 + side], [x0, z0 + side]])


def test_rotation_error_wraps():
    assert rotation_error_deg(Pose(179.0, (1, 0)), Pose(-179.0, (1, 0))) == pytest.approx(2.0)
    assert rotation_error_deg(Pose(10.0, (1, 0)), Pose(-170.0, (1, 0))) == pytest.approx(180.0)
    assert rotation_error_deg(Pose(-5.0, (1, 0)), Pose(5.0, (1, 0))) == pytest.approx(10.0)


def test_translation_direction_error_has_no_sign_folding():
    gt = Pose(0.0, (1.0, 0.0))
    assert translation_error_deg(Pose(0.0, (0.0, 2.0)), gt) == pytest.approx(90.0)
    assert translation_error_deg(Pose(0.0, (-3.0, 0.0)), gt) == pytest.approx(180.0)
    assert translation_error_deg(Pose(0.0, (5.0, 0.0)), gt) == pytest.approx(0.0)
    small = math.radians(1e-4)
    assert translation_error_deg(Pose(0.0, (math.cos(small), math.sin(small))), gt) == pytest.approx(1e-4)
    assert math.isnan(translation_error_deg(Pose(0.0, (0.0, 0.0)), gt))


def test_translation_error_in_camera_heights():
    assert translation_error(Pose(0.0, (1.0, 1.0)), Pose(30.0, (4.0, 5.0))) == pytest.approx(5.0)


def test_maa_known_value():
    """Thresholds 1..5: errors below each = 1, 2, 3, 3, 3 of 7 (None, NaN, inf are failures)."""
    errors = [0.5, 1.5, 2.5, 7.0, None, math.nan, math.inf]
    assert mAA(errors, 5) == pytest.approx(12 / 35)
    assert mAA([0.0, 0.0], 10) == 1.0
    assert mAA([1.0], 1) == 0.0  # strictly below the threshold
    assert math.isnan(mAA([], 5))
    with pytest.raises(ValueError):
        mAA([1.0], 0)


def test_iou2d_of_two_known_squares():
    a, b = _square(0, 0, 2), _square(1, 0, 2)
    assert iou2d(a, b) == pytest.approx(2 / 6)
    assert iou2d(a, a) == pytest.approx(1.0)
    assert iou2d(a, _square(5, 5, 1)) == 0.0


def test_iou3d_known_value():
    """Overlap 2 x min(2, 3) = 4; union 4 * 2 + 4 * 3 - 4 = 16."""
    a, b = _square(0, 0, 2), _square(1, 0, 2)
    assert iou3d(a, 2.0, b, 3.0) == pytest.approx(0.25)
    assert iou3d(a, 2.0, a, 2.0) == pytest.approx(1.0)
    assert iou3d(a, 2.0, a, 4.0) == pytest.approx(0.5)


def test_delta1_known_value():
    gt = np.array([[1.0, 2.0, 4.0, 1.0], [1.0, 1.0, 1.0, np.inf]])
    pred = np.array([[1.2, 2.6, 3.3, np.nan], [0.79, 0.81, 1.0, 5.0]])
    # ratios: 1.2 ok, 1.3 no, 1.21 ok, nan no | 1.266 no, 1.235 ok, 1.0 ok | inf GT ignored -> 4 / 7
    assert delta1(pred, gt) == pytest.approx(4 / 7)
    assert delta1(gt, gt) == 1.0
    with pytest.raises(ValueError):
        delta1(pred, gt[:1])


def test_aggregate_counts_failures():
    records = [
        PairResult("p0", rot_err_deg=0.5, trans_err_deg=2.5, trans_err=0.1, trans_err_m=0.16,
                   iou2d_visible=0.8, iou3d_visible=0.7, delta1=0.9, iou2d_complete=0.6,
                   iou3d_complete=0.5, seconds=1.0),
        PairResult("p1", rot_err_deg=3.5, trans_err_deg=12.0, trans_err=0.3, trans_err_m=None,
                   iou2d_visible=0.6, iou3d_visible=0.5, delta1=0.7, iou2d_complete=0.4,
                   iou3d_complete=0.3, seconds=2.0),
        PairResult("p2", failed=True, reason="too few inliers", seconds=3.0),
    ]
    out = aggregate(records)
    assert tuple(out) == AGGREGATE_KEYS
    # rotation: below t for t = 1..5: 1, 1, 1, 2, 2 of 3 -> 7 / 15; 1..10: 1 + 1 + 1 + 2 * 7 = 17 of 30.
    assert out["R_mAA@5"] == pytest.approx(7 / 15)
    assert out["R_mAA@10"] == pytest.approx(17 / 30)
    # translation 2.5 and 12: below t = 1..5: 0, 0, 1, 1, 1 -> 3 / 15; 1..10: 8 / 30.
    assert out["T_mAA@5"] == pytest.approx(3 / 15)
    assert out["T_mAA@10"] == pytest.approx(8 / 30)
    assert out["rot_err_median"] == pytest.approx(2.0)
    assert out["trans_err_median"] == pytest.approx(7.25)
    assert out["trans_err_median_m"] == pytest.approx(0.16)
    assert out["iou2d_visible"] == pytest.approx(1.4 / 3)  # the failed pair counts as 0
    assert out["delta1"] == pytest.approx(1.6 / 3)
    assert out["iou3d_complete"] == pytest.approx(0.8 / 3)
    assert (out["pairs"], out["failed"]) == (3, 1)
    assert out["seconds_per_pair"] == pytest.approx(2.0)


def test_aggregate_empty():
    out = aggregate([])
    assert out["pairs"] == 0 and out["failed"] == 0
    assert math.isnan(out["R_mAA@5"]) and math.isnan(out["iou2d_visible"])


# --------------------------------------------------------------------------------------------------
# Walls and corners against an annotation
# --------------------------------------------------------------------------------------------------
def test_annotated_kinds_read_an_edge_along_the_camera_ray_as_an_occlusion():
    from gprcli.metrics import annotated_edge_kinds

    # Seen from the origin: a wall face on, then an edge along the ray from (1, 1) out to (3, 3).
    visible = np.array([[1.0, -1.0], [1.0, 1.0], [3.0, 3.0], [-3.0, 3.0], [-3.0, -1.0]])
    assert annotated_edge_kinds(visible) == ("wall", "occlusion", "wall", "wall", "wall")


def test_wall_agreement_known_lengths():
    from gprcli.metrics import wall_agreement

    gt = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]])
    exact = wall_agreement(gt, ("wall",) * 4, gt, ("wall",) * 4)
    np.testing.assert_allclose(exact, (14.0, 14.0, 14.0, 14.0))
    # The plan marks the 4-long top edge an occlusion, and its right wall lies 0.5 off the truth.
    plan = np.array([[0.0, 0.0], [4.5, 0.0], [4.5, 3.0], [0.0, 3.0]])
    on, marked, found, annotated = wall_agreement(plan, ("wall", "wall", "occlusion", "wall"), gt, ("wall",) * 4)
    assert marked == pytest.approx(4.5 + 3.0 + 3.0)
    assert on == pytest.approx(4.15 + 3.0, abs=0.03)  # the bottom up to x = 4.15 and the left wall
    assert annotated == pytest.approx(14.0)
    # The bottom and the left walls, and the 0.15 of the right and of the top walls that lie within 0.15 of
    # the plan's bottom and left walls: the rest of the right wall is 0.5 away, the top an occlusion.
    assert found == pytest.approx(4.0 + 3.0 + 0.15 + 0.15, abs=0.03)


def test_corner_errors_skip_the_ends_of_occlusions():
    from gprcli.metrics import corner_errors, real_corners

    gt = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]])
    plan = gt + [[0.1, 0.0], [0.0, 0.0], [0.0, 0.2], [0.0, 0.0]]
    kinds = ("wall", "wall", "occlusion", "wall")  # vertices 2 and 3 end the occlusion
    np.testing.assert_allclose(real_corners(plan, kinds), plan[[0, 1]])
    np.testing.assert_allclose(corner_errors(plan, kinds, gt, ("wall",) * 4), [0.1, 0.0])
    assert len(corner_errors(plan, ("occlusion",) * 4, gt, ("wall",) * 4)) == 0


def test_answering_counts_answers_over_the_threshold_and_right_ones_within_ten_degrees():
    from gprcli.metrics import PairResult, answering

    results = [
        PairResult("a", rot_err_deg=1.0, trans_err_deg=2.0, confidence=0.9),
        PairResult("b", rot_err_deg=1.0, trans_err_deg=12.0, confidence=0.7),  # direction off: wrong
        PairResult("c", rot_err_deg=90.0, trans_err_deg=1.0, confidence=0.55),  # rotation off: wrong
        PairResult("d", failed=True, reason="undecided"),
    ]
    assert answering(results) == (3, 1)
    assert answering(results, 0.6) == (2, 1)
    assert answering(results, 0.95) == (0, 0)


def test_answering_by_kind_splits_same_and_across_partial_rooms():
    from gprcli.metrics import PairResult, answering_by_kind

    results = [
        PairResult("a", rot_err_deg=1.0, trans_err_deg=2.0, confidence=0.9, same_partial_room=True),
        PairResult("b", rot_err_deg=1.0, trans_err_deg=12.0, confidence=0.7, same_partial_room=False),
        PairResult("c", failed=True, reason="undecided", same_partial_room=False),
    ]
    table = answering_by_kind(results, [0.0, 0.8])
    assert table["0.00"] == {"all": {"pairs": 3, "answered": 2, "right": 1},
                             "same partial room": {"pairs": 1, "answered": 1, "right": 1},
                             "across partial rooms": {"pairs": 2, "answered": 1, "right": 0}}
    assert table["0.80"]["across partial rooms"] == {"pairs": 2, "answered": 0, "right": 0}
