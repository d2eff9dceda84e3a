"""Hypotheses, the bearing cue and the verifier, on synthetic bearings and a ray-cast square room."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from gprcli.geometry import equirect as eq
from gprcli.geometry.pose import Pose, wrap_degrees
from gprcli.geometry.upright import rotate_y
from gprcli.layout.manhattan import ManhattanFrame, manhattan_frame
from gprcli.registration.bearings import directions_given_rotations
from gprcli.registration.hypotheses import Hypothesis, HypothesisConfig, rotation_hypotheses
from gprcli.registration.network import match_points, translation_given_rotation
from gprcli.registration.outline import best_length_along, layout_agreement
from gprcli.registration.sift import match_panoramas
from gprcli.registration.verifier import (
    Evidence,
    VerifierConfig,
    choose_length,
    confidence_from_margin,
    layout_weight,
    length_from_matches,
    network_vote,
    outside_outlines,
    score,
    verify,
)
from tests.registration.test_network import two_views
from tests.registration.test_sift import TEXELS_PER_UNIT, _texture

GT = Pose(-118.0, (1.0, 0.6))  # a_from_b of the square room's pair
CENTRE, HALF = np.array([-0.6, 0.4]), 2.5  # the square room in A's frame (X, Z), camera heights
CEILING = 1.6  # above the camera


def _points_seen(pose: Pose, points: np.ndarray):
    """Unit bearings of 3D points (X, Y, Z in A's frame) from A (origin) and from B (``pose``)."""
    in_b = rotate_y(points - np.array([pose.t[0], 0.0, pose.t[1]]), -pose.rotation_rad)
    return (points / np.linalg.norm(points, axis=1, keepdims=True),
            in_b / np.linalg.norm(in_b, axis=1, keepdims=True))


def _bearings(pose: Pose, m: int = 200, seed: int = 0):
    """Unit bearings of m random points of a room-sized box seen from A (origin) and B (``pose``)."""
    rng = np.random.default_rng(seed)
    points = np.stack([rng.uniform(-4, 4, m), rng.uniform(-1, 1.6, m), rng.uniform(-4, 4, m)], -1)
    return _points_seen(pose, points)


def test_bearing_cue_recovers_the_direction_and_prefers_the_right_rotation():
    pose = Pose(33.0, (1.2, -0.7))
    fa, fb = _bearings(pose)
    right, wrong = directions_given_rotations([33.0, 123.0], fa, fb, 1024)
    phi = math.degrees(math.atan2(1.2, -0.7)) % 360.0
    assert abs(wrap_degrees(right.phi_deg - phi)) < 0.05
    assert right.inliers == len(fa) and right.inlier_mask.all()
    assert wrong.inliers < len(fa) / 4


def test_bearing_cue_without_matches_is_silent():
    (fit,) = directions_given_rotations([10.0], np.zeros((0, 3)), np.zeros((0, 3)), 1024)
    assert fit.phi_deg is None and fit.inliers == 0


def test_convention_rotation_hypotheses_are_the_wall_multiples_first():
    a, b = ManhattanFrame(30.0, 3.0), ManhattanFrame(10.0, 3.0)  # theta = 20 + k 90
    hyps = rotation_hypotheses(a, b, {"gprnet": 23.0, "sift": -45.0})
    assert [round(h.rotation_deg, 6) for h in hyps] == [20.0, 110.0, -160.0, -70.0, -45.0]
    assert [h.source for h in hyps] == ["walls+0", "walls+90", "walls+180", "walls+270", "sift"]


def test_rotation_hypotheses_sweep_without_wall_directions():
    hyps = rotation_hypotheses(ManhattanFrame(0.0, 1.0), None, {"gprnet": 5.0},
                               HypothesisConfig(sweep_deg=30.0))
    assert hyps[0].source == "gprnet" and len(hyps) == 12  # 0 deg merges into the proposal at 5
    assert all(h.source == "sweep" for h in hyps[1:])


def test_network_translation_given_the_rotation_is_exact_on_exact_correspondences():
    layout_a, layout_b, pred = two_views("L")
    points_a, points_b, weights = match_points(layout_a, layout_b, pred)
    from tests.registration.test_network import GT as L_GT

    t, inliers = translation_given_rotation(L_GT.rotation_deg, points_a, points_b, weights)
    np.testing.assert_allclose(t, L_GT.t, atol=2e-3)
    assert inliers > 100


def test_best_length_along_the_true_direction():
    from tests.registration.test_network import GT as L_GT

    layout_a, layout_b, pred = two_views("L")
    phi = math.degrees(math.atan2(*L_GT.t))
    length, agreement = best_length_along(L_GT.rotation_deg, phi, layout_a, layout_b, pred)
    assert length == pytest.approx(np.linalg.norm(L_GT.t), rel=0.05) and agreement > 0.9


def test_confidence_from_margin_is_monotonic_and_centred_on_the_offset():
    config = VerifierConfig()
    assert confidence_from_margin(config.margin_offset, config) == pytest.approx(0.5)
    values = [confidence_from_margin(m, config) for m in (0.0, 2.0, 5.0, 20.0)]
    assert values == sorted(values) and values[-1] > 0.99


def render_square_room(pose: Pose, width: int = 1024) -> np.ndarray:
    """Equirect RGB float of the square room from a camera at ``pose`` (a_from_view): four walls of one
    grey, a plain ceiling, a textured floor. The room looks the same after a quarter turn about its centre
    except for the floor."""
    h = width // 2
    rows, cols = np.mgrid[0:h, 0:width]
    rays = rotate_y(eq.uv_to_ray(eq.column_to_u(cols, width), eq.row_to_v(rows, h)), pose.rotation_rad)
    origin = np.array([pose.t[0], 0.0, pose.t[1]])
    bounds = np.array([[CENTRE[0] - HALF, CENTRE[0] + HALF], [-1.0, CEILING], [CENTRE[1] - HALF, CENTRE[1] + HALF]])
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(rays > 0, bounds[:, 1], bounds[:, 0])
        dist = np.where(np.abs(rays) > 1e-12, (bound - origin) / rays, np.inf)
    axis = dist.argmin(-1)
    hit = origin + dist.min(-1)[..., None] * rays
    floor = cv2.remap(_texture(1), (hit[..., 0] * TEXELS_PER_UNIT).astype(np.float32),
                      (hit[..., 2] * TEXELS_PER_UNIT).astype(np.float32), cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_WRAP)
    is_floor = (axis == 1) & (rays[..., 1] < 0)
    is_ceiling = (axis == 1) & (rays[..., 1] > 0)
    out = np.where(is_floor[..., None], 0.2 + 0.6 * floor, np.float32(0.75))
    return np.where(is_ceiling[..., None], np.float32(0.95), out).astype(np.float32)


@pytest.fixture(scope="module")
def square_pair():
    room_a = np.array([[CENTRE[0] - HALF, CENTRE[1] - HALF], [CENTRE[0] + HALF, CENTRE[1] - HALF],
                       [CENTRE[0] + HALF, CENTRE[1] + HALF], [CENTRE[0] - HALF, CENTRE[1] + HALF]])
    layout_a, layout_b, pred = two_views(a_from_b=GT, height=1.0 + CEILING, room_a=room_a)
    image_a, image_b = render_square_room(Pose.identity()), render_square_room(GT)
    return layout_a, layout_b, pred, image_a, image_b


def test_the_floor_decides_the_branch_of_a_symmetric_room(square_pair):
    layout_a, layout_b, pred, image_a, image_b = square_pair
    # The layouts cannot tell the right pose from its quarter turn about the room's centre.
    quarter = Pose(90.0, tuple(CENTRE - eq.rotate_xz(CENTRE, math.radians(90.0))))
    symmetric = quarter.compose(GT)
    right_fit = layout_agreement(GT, layout_a, layout_b, pred)
    assert layout_agreement(symmetric, layout_a, layout_b, pred) > right_fit - 0.05
    frames = (manhattan_frame(image_a), manhattan_frame(image_b))
    reg = verify(layout_a, layout_b, pred, frames, match_panoramas(image_a, image_b))
    assert reg.ok, reg.reason
    assert abs(wrap_degrees(reg.a_from_b.rotation_deg - GT.rotation_deg)) < 0.5
    phi, phi_gt = (math.degrees(math.atan2(*t)) for t in (reg.a_from_b.t, GT.t))
    assert abs(wrap_degrees(phi - phi_gt)) < 1.0
    assert np.linalg.norm(reg.a_from_b.t) == pytest.approx(np.linalg.norm(GT.t), rel=0.1)
    assert reg.confidence > 0.9 and len(reg.extra["hypotheses"]) >= 4


def test_no_shared_evidence_is_a_failure_with_a_reason(square_pair):
    """A blank image against the room: no SIFT match fits, and the layouts (of two different rooms, as a
    network would see them) fit each other nowhere well."""
    layout_a, _, _, image_a, _ = square_pair
    _, layout_b, pred = two_views("T", a_from_b=GT)
    blank = np.full_like(image_a, 0.5)
    frames = (manhattan_frame(image_a), manhattan_frame(blank))
    reg = verify(layout_a, layout_b, pred, frames, match_panoramas(image_a, blank))
    assert not reg.ok and "evidence" in reg.reason and reg.a_from_b is None


def test_without_matches_the_layouts_choose_among_the_wall_multiples():
    from tests.registration.test_network import GT as L_GT

    layout_a, layout_b, pred = two_views("L")
    frames = (ManhattanFrame(L_GT.rotation_deg % 90.0, 3.0), ManhattanFrame(0.0, 3.0))
    reg = verify(layout_a, layout_b, pred, frames, None)  # layouts that fit each other are evidence
    assert reg.ok and reg.extra["translation_from"] == "gprnet" and reg.extra["layout_weight"] > 50
    assert abs(wrap_degrees(reg.a_from_b.rotation_deg - L_GT.rotation_deg)) < 1e-6
    np.testing.assert_allclose(reg.a_from_b.t, L_GT.t, atol=0.01)
    strict = VerifierConfig(consistency=(1.01, 1.02))  # layouts never trusted: no evidence left
    assert not verify(layout_a, layout_b, pred, frames, None, config=strict).ok
    # The L room's layouts decide the rotation by far; a margin they must beat refuses the pose.
    assert reg.extra["margin"] >= VerifierConfig().layouts_only_margin
    margin = reg.extra["margin"]
    refused = verify(layout_a, layout_b, pred, frames, None, config=VerifierConfig(layouts_only_margin=margin + 1))
    assert not refused.ok and refused.reason.startswith("only the layouts support the best pose (0 of 0 SIFT")


def test_network_vote_ramps_with_the_networks_own_confidence():
    config = VerifierConfig()  # full vote 40 from confidence 0.5, none at 0.25
    assert network_vote(10.0, (12.0, 0.5), config) == pytest.approx(40.0)
    assert network_vote(10.0, (12.0, 0.375), config) == pytest.approx(20.0)
    assert network_vote(10.0, (12.0, 0.2), config) == 0.0
    assert network_vote(100.0, (12.0, 0.9), config) == 0.0  # another wall multiple
    assert network_vote(10.0, None, config) == 0.0


def test_layout_weight_grows_with_how_well_the_layouts_fit():
    def evidence(agreement):
        return Evidence(Hypothesis(0.0, "walls+0"), Pose.identity(), 0, 0, agreement, "gprnet")

    config = VerifierConfig()  # 2, plus 50 ramped over best agreements 0.8 to 0.95
    assert layout_weight([evidence(0.3), evidence(0.75)], config) == pytest.approx(2.0)
    assert layout_weight([evidence(0.875)], config) == pytest.approx(27.0)
    assert layout_weight([evidence(0.5), evidence(0.99)], config) == pytest.approx(52.0)


def test_matches_of_points_behind_both_views_walls_are_counted_outside_the_outlines(square_pair):
    layout_a, layout_b, _, _, _ = square_pair
    rng = np.random.default_rng(3)
    inside = np.stack([rng.uniform(-HALF + 0.1, HALF - 0.1, 40) + CENTRE[0], rng.uniform(-1.0, CEILING, 40),
                       rng.uniform(-HALF + 0.1, HALF - 0.1, 40) + CENTRE[1]], -1)
    on_walls = inside.copy()
    on_walls[:20, 0] = CENTRE[0] + HALF  # the room's east wall
    on_walls[20:, 2] = CENTRE[1] - HALF  # and its south wall
    beyond = on_walls.copy()
    beyond[:20, 0] += 1.5  # 1.5 camera heights behind those walls
    beyond[20:, 2] -= 1.5
    assert outside_outlines(GT, *_points_seen(GT, inside), layout_a, layout_b) == 0
    assert outside_outlines(GT, *_points_seen(GT, on_walls), layout_a, layout_b) == 0
    assert outside_outlines(GT, *_points_seen(GT, beyond), layout_a, layout_b) == 40
    # The same matches under twice the length triangulate twice as far: beyond the walls.
    double = Pose(GT.rotation_deg, tuple(2.0 * GT.t))
    assert outside_outlines(double, *_points_seen(GT, on_walls), layout_a, layout_b) == 40
    assert outside_outlines(Pose(GT.rotation_deg, (0.0, 0.0)), *_points_seen(GT, beyond), layout_a, layout_b) == 0
    # Beyond one outline only (B's room drawn at half its size, as across a doorway): still seen by A.
    small_b = dataclasses.replace(layout_b, depth=0.5 * layout_b.depth)
    assert outside_outlines(GT, *_points_seen(GT, on_walls), layout_a, small_b) == 0
    assert outside_outlines(GT, *_points_seen(GT, beyond), layout_a, small_b) == 40


def test_the_matches_points_on_walls_and_floor_give_the_length(square_pair):
    layout_a, layout_b, _, _, _ = square_pair
    rng = np.random.default_rng(5)
    points = np.stack([rng.uniform(-HALF + 0.2, HALF - 0.2, 60) + CENTRE[0], rng.uniform(-1.0, CEILING, 60),
                       rng.uniform(-HALF + 0.2, HALF - 0.2, 60) + CENTRE[1]], -1)
    points[:20, 0] = CENTRE[0] + HALF  # on the east wall
    points[20:40, 2] = CENTRE[1] + HALF  # on the north wall
    points[40:, 1] = -1.0  # on the floor
    fa, fb = _points_seen(GT, points)
    length = float(np.linalg.norm(GT.t))
    for scale in (0.2, 1.0, 3.0):  # whatever length the pose came with: its direction is what counts
        pose = Pose(GT.rotation_deg, tuple(scale * np.asarray(GT.t)))
        assert length_from_matches(pose, fa, fb, layout_a, layout_b) == pytest.approx(length, rel=0.03)
    assert length_from_matches(GT, fa[:2], fb[:2], layout_a, layout_b) is None  # too few to agree


def test_choose_length_mixes_the_two_lengths_by_the_layouts_reliability():
    pose = Pose(30.0, (0.6, 0.8))  # length 1
    for reliability, expected in ((0.0, 4.0), (0.5, 2.0), (1.0, 1.0)):
        chosen = choose_length(pose, 4.0, reliability)
        assert chosen.rotation_deg == 30.0
        np.testing.assert_allclose(chosen.t, np.array([0.6, 0.8]) * expected)
    assert choose_length(pose, None, 0.0) is pose


def test_score_counts_inliers_beyond_an_outline_at_the_outside_weight():
    evidence = Evidence(Hypothesis(0.0, "walls+0"), Pose(0.0, (1.0, 0.0)), 10, 0, 0.5, "bearings", 4)
    assert score(evidence, 2.0) == pytest.approx(11.0)
    assert score(evidence, 2.0, vote=3.0, outside_weight=0.5) == pytest.approx(12.0)
    assert score(evidence, 2.0, outside_weight=0.0) == pytest.approx(7.0)
    assert evidence.to_dict(12.0)["outside_inliers"] == 4


def test_panoramas_that_look_like_different_rooms_fail_where_the_geometry_is_weak(square_pair):
    layout_a, layout_b, pred, image_a, image_b = square_pair
    frames = (manhattan_frame(image_a), manhattan_frame(image_b))
    matches = match_panoramas(image_a, image_b)
    weak = VerifierConfig(margin_scale=1e4, appearance_below=math.inf)  # geometric confidence just over 0.5
    assert verify(layout_a, layout_b, pred, frames, matches, config=weak).ok
    reg = verify(layout_a, layout_b, pred, frames, matches, config=weak, appearance=lambda: 0.3)
    assert not reg.ok and "do not look like one room" in reg.reason
    assert reg.extra["appearance_similarity"] == 0.3
    strong = verify(layout_a, layout_b, pred, frames, matches, appearance=lambda: 0.3)  # decided by geometry
    assert strong.ok and strong.extra["appearance_similarity"] is None


def test_shared_doors_and_windows_register_a_pair_that_nothing_else_decides(square_pair):
    from gprcli.registration.structure import Landmark
    from gprcli.wdo.targets import ordered_ends

    layout_a, layout_b, pred, _, _ = square_pair
    x0, x1, z0, z1 = CENTRE[0] - HALF, CENTRE[0] + HALF, CENTRE[1] - HALF, CENTRE[1] + HALF
    world = [("door", [[x0 + 1.0, z1], [x0 + 1.8, z1]]), ("door", [[x1, z0 + 0.5], [x1, z0 + 1.3]]),
             ("window", [[x0, z0 + 1.0], [x0, z0 + 2.5]])]
    marks_a = [Landmark(k, ordered_ends(np.array(s)), 0.9) for k, s in world]
    marks_b = [Landmark(k, ordered_ends(GT.inverse().apply(np.array(s))), 0.9) for k, s in world]
    frames = (ManhattanFrame(GT.rotation_deg % 90.0, 3.0), ManhattanFrame(0.0, 3.0))
    # No SIFT matches and layouts never trusted: without landmarks there is no evidence.
    config = VerifierConfig(consistency=(1.01, 1.02), network_translation=False, network_vote=0.0)
    assert not verify(layout_a, layout_b, pred, frames, None, config=config).ok
    config = dataclasses.replace(config, structure_weight=5.0)
    reg = verify(layout_a, layout_b, pred, frames, None, config=config, landmarks=(marks_a, marks_b))
    assert reg.ok, reg.reason
    assert reg.extra["translation_from"] == "structure"
    assert abs(wrap_degrees(reg.a_from_b.rotation_deg - GT.rotation_deg)) < 1e-6
    np.testing.assert_allclose(reg.a_from_b.t, GT.t, atol=1e-6)
    winner = max(reg.extra["hypotheses"], key=lambda h: h["score"])
    assert winner["landmark_matches"] == 3
