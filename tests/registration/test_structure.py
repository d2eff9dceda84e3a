import numpy as np
import pytest

from gprcli.geometry.pose import Pose
from gprcli.registration.structure import (
    CORNER_ARM,
    Landmark,
    StructureConfig,
    best_translation,
    corner_landmarks,
    landmark_matches,
    landmarks,
)
from gprcli.wdo.detect import Segment
from gprcli.wdo.targets import ordered_ends, segment_arc

# Doors and windows of one floor plan (world frame), on the walls of a 6 x 4 room.
WORLD = [("door", np.array([[0.5, 2.0], [1.3, 2.0]])), ("door", np.array([[-3.0, -1.0], [-3.0, 0.0]])),
         ("window", np.array([[3.0, -1.5], [3.0, 0.5]])), ("window", np.array([[-2.0, -2.0], [-0.5, -2.0]]))]
A_FROM_WORLD = Pose(0.0, (0.0, 0.0))
B_FROM_WORLD = Pose(37.0, (-1.0, 0.5))


def seen_from(view_from_world: Pose, drop: int | None = None) -> list[Landmark]:
    out = []
    for k, (kind, seg) in enumerate(WORLD):
        if k != drop:
            out.append(Landmark(kind, ordered_ends(view_from_world.apply(seg)), 0.9))
    return out


def test_best_translation_recovers_the_pose_from_shared_doors_and_windows():
    a_from_b = A_FROM_WORLD.compose(B_FROM_WORLD.inverse())
    la, lb = seen_from(A_FROM_WORLD), seen_from(B_FROM_WORLD, drop=1)
    pose, support = best_translation(a_from_b.rotation_deg, la, lb)
    assert support == 3
    assert np.allclose(pose.t, a_from_b.t, atol=1e-9)
    assert sorted(landmark_matches(a_from_b, la, lb)) == [(0, 0), (2, 1), (3, 2)]


def test_a_wrong_rotation_finds_no_agreeing_pairs():
    a_from_b = A_FROM_WORLD.compose(B_FROM_WORLD.inverse())
    la, lb = seen_from(A_FROM_WORLD), seen_from(B_FROM_WORLD)
    assert best_translation(a_from_b.rotation_deg + 90.0, la, lb) is None


def test_noise_within_the_radius_still_agrees():
    a_from_b = A_FROM_WORLD.compose(B_FROM_WORLD.inverse())
    rng = np.random.default_rng(0)
    la = [Landmark(m.kind, m.ends + rng.normal(0, 0.05, (2, 2)), m.score) for m in seen_from(A_FROM_WORLD)]
    pose, support = best_translation(a_from_b.rotation_deg, la, seen_from(B_FROM_WORLD))
    assert support == 4 and np.linalg.norm(pose.t - a_from_b.t) < 0.1


def test_landmarks_keep_confident_doors_and_windows_with_end_points():
    door = np.array([[-0.5, 2.0], [0.5, 2.0]])
    start, width = segment_arc(door)
    segments = [Segment("door", start, width, 0.9, door), Segment("window", start, width, 0.4, door),
                Segment("opening", start, width, 0.9, door), Segment("door", start, width, 0.9, None)]
    (mark,) = landmarks(segments)
    assert mark.kind == "door" and np.array_equal(mark.ends, door) and mark.width == pytest.approx(1.0)
    assert StructureConfig().min_score == 0.5 and StructureConfig().kinds == ("door", "window")


L_ROOM = np.array([[-2.0, -1.5], [3.0, -1.5], [3.0, 1.0], [0.5, 1.0], [0.5, 2.5], [-2.0, 2.5]])


def test_corners_of_walls_are_landmarks_with_their_walls_directions():
    """Every vertex between two walls is a corner landmark, its two points along its walls; a vertex next
    to an occlusion is not; the polygon's orientation does not matter."""
    kinds = ("wall",) * 6
    corners = corner_landmarks(L_ROOM, kinds)
    assert len(corners) == 6 and all(c.kind == "corner" for c in corners)
    first = corners[0].ends  # at (-2, -1.5): the wall from (-2, 2.5) arrives, the one to (3, -1.5) leaves
    np.testing.assert_allclose(first, [[-2.0, -1.5 + CORNER_ARM], [-2.0 + CORNER_ARM, -1.5]])
    reverse = corner_landmarks(L_ROOM[::-1], kinds)
    assert sorted(map(lambda c: tuple(np.round(c.ends.ravel(), 9)), reverse)) == sorted(
        map(lambda c: tuple(np.round(c.ends.ravel(), 9)), corners))
    occluded = corner_landmarks(L_ROOM, ("wall", "wall", "occlusion", "wall", "wall", "wall"))
    assert len(occluded) == 4  # vertices 2 and 3 each touch the occlusion
    assert corner_landmarks(L_ROOM, kinds[:5]) == []


def test_corners_give_the_translation_under_the_right_rotation_only():
    """B sees the room from elsewhere: its corners, laid by the true pose, land on A's; the translation
    that the most corners agree on is the pose's; a quarter turn off, an L room's corners agree two at a time
    at most (corners alone leave the multiple of 90 deg to the other cues)."""
    truth = Pose(30.0, (1.2, -0.7))
    seen_from_b = truth.inverse().apply(L_ROOM)
    a = corner_landmarks(L_ROOM, ("wall",) * 6)
    b = corner_landmarks(seen_from_b, ("wall",) * 6)
    assert len(landmark_matches(truth, a, b)) == 6
    pose, support = best_translation(30.0, a, b)
    assert support == 6
    np.testing.assert_allclose(pose.t, truth.t, atol=1e-9)
    assert best_translation(120.0, a, b)[1] == 2
    assert best_translation(75.0, a, b) is None
