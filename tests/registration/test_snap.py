"""The network's rotation snapped to the views' wall directions (gprcli/registration/snap.py), and the
``gprnet`` method's image refinement that starts with it."""

import dataclasses

import pytest

from gprcli.geometry.pose import Pose
from gprcli.layout.manhattan import ManhattanFrame
from gprcli.registration import RansacConfig, register_prediction
from gprcli.registration.snap import snap_registration, snap_rotation
from tests.layout.test_manhattan import box_panorama
from tests.registration.test_network import GT, pose_error, two_views


def test_snap_rotation_known_values():
    a, b = ManhattanFrame(10.0, 3.0), ManhattanFrame(25.0, 3.0)  # theta = -15 + k 90
    assert snap_rotation(70.0, a, b) == pytest.approx((75.0, 5.0))
    assert snap_rotation(-100.0, a, b) == pytest.approx((-105.0, -5.0))
    assert snap_rotation(-15.0, a, b) == pytest.approx((-15.0, 0.0))
    snapped, change = snap_rotation(-176.0, ManhattanFrame(0.0, 3.0), ManhattanFrame(5.0, 3.0))
    assert (snapped, change) == pytest.approx((175.0, -9.0))  # -185 wrapped into [-180, 180)


def _frames_of_two_views(a_from_b: Pose, error_b: float = 0.0):
    """Wall directions of the hand-made L room (axis-aligned in A) in both views: psi_A - psi_B = theta."""
    return ManhattanFrame(0.0, 3.0), ManhattanFrame((-a_from_b.rotation_deg + error_b) % 90.0, 3.0)


def test_snap_registration_recovers_the_exact_pose_from_a_rotation_a_few_degrees_off():
    layout_a, layout_b, pred = two_views("L")
    exact = register_prediction(layout_a, layout_b, pred, RansacConfig(refine_iterations=0))
    off = dataclasses.replace(exact, a_from_b=Pose(GT.rotation_deg + 4.0, exact.a_from_b.translation))
    snapped = snap_registration(off, *_frames_of_two_views(GT), layout_a, layout_b, pred)
    rot_err, t_err = pose_error(snapped.a_from_b, GT)
    assert rot_err < 1e-6 and t_err < 3e-3
    info = snapped.extra["manhattan"]
    assert info["snapped"] and info["change_deg"] == pytest.approx(-4.0)


def test_snap_registration_keeps_the_pose_when_the_walls_disagree_with_the_layouts():
    layout_a, layout_b, pred = two_views("L")
    exact = register_prediction(layout_a, layout_b, pred, RansacConfig(refine_iterations=0))
    # frames whose directions are 30 deg apart from the truth: the snapped pose fits the outlines far worse
    kept = snap_registration(exact, *_frames_of_two_views(GT, error_b=30.0), layout_a, layout_b, pred)
    assert not kept.extra["manhattan"]["snapped"]
    assert kept.a_from_b == exact.a_from_b
    failed = dataclasses.replace(exact, status="failed")
    assert snap_registration(failed, *_frames_of_two_views(GT), layout_a, layout_b, pred) is failed


def test_refine_with_images_passes_a_failed_registration_through():
    from gprcli.estimate import PairEstimate, refine_with_images
    from gprcli.registration import Registration

    layout_a, layout_b, pred = two_views("L")
    failed = Registration.failed("no column is predicted co-visible")
    image = box_panorama(10.0, width=512)
    network = PairEstimate(layout_a, layout_b, pred, failed)
    assert refine_with_images(network, _frames_of_two_views(GT), image, image) == (failed, None)
