import math

import numpy as np

from gprcli.data.augment import augment, mirror, roll_view, swap
from gprcli.geometry import equirect as eq
from gprcli.geometry.pose import Pose
from tests.helpers import room
from tests.registration.test_network import GT, two_views

N = 64


def images():
    rng = np.random.default_rng(0)
    return rng.random((4, 2 * N, 3)).astype(np.float32), rng.random((4, 2 * N, 3)).astype(np.float32)


def assert_same_targets(p, q):
    np.testing.assert_allclose(p.ceiling_v, q.ceiling_v, atol=1e-9)
    np.testing.assert_allclose(p.floor_v, q.floor_v, atol=1e-9)
    np.testing.assert_array_equal(p.covisibility, q.covisibility)
    np.testing.assert_allclose(eq.cyclic_u_difference(p.correspondence, q.correspondence), 0.0, atol=1e-9)


def test_roll_of_view_a_equals_targets_of_the_rotated_camera():
    _, _, target = two_views("L", n=N)
    k = 11
    beta = 2 * math.pi * k / N
    (ia, ib), rolled = roll_view(images(), target, view=0, columns=k)
    # Camera A turned by beta: A's room turns by beta and so does the pose.
    rotated = Pose(GT.rotation_deg + math.degrees(beta), tuple(eq.rotate_xz(GT.t, beta)))
    _, _, expected = two_views(room_a=eq.rotate_xz(room("L"), beta), a_from_b=rotated, n=N)
    assert_same_targets(rolled, expected)
    np.testing.assert_array_equal(ia, np.roll(images()[0], 2 * k, axis=1))
    np.testing.assert_array_equal(ib, images()[1])


def test_roll_of_view_b():
    _, _, target = two_views("T", n=N)
    k = 5
    beta = 2 * math.pi * k / N
    _, rolled = roll_view(images(), target, view=1, columns=k)
    # B's frame turned by beta: a_from_b' = a_from_b o R(-beta).
    expected_pose = GT.compose(Pose(-math.degrees(beta), (0.0, 0.0)))
    _, _, expected = two_views("T", a_from_b=expected_pose, n=N)
    assert_same_targets(rolled, expected)


def test_mirror_equals_targets_of_the_mirrored_room():
    _, _, target = two_views("L", n=N)
    _, mirrored = mirror(images(), target)
    mirrored_pose = Pose(-GT.rotation_deg, (-GT.translation[0], GT.translation[1]))
    _, _, expected = two_views(room_a=room("L") * [-1.0, 1.0], a_from_b=mirrored_pose, n=N)
    assert_same_targets(mirrored, expected)


def test_swap_equals_targets_of_the_inverse_pose():
    _, _, target = two_views("L", n=N)
    (ia, ib), swapped = swap(images(), target)
    _, _, expected = two_views(room_a=GT.inverse().apply(room("L")), a_from_b=GT.inverse(), n=N)
    assert_same_targets(swapped, expected)
    np.testing.assert_array_equal(ia, images()[1])


def test_augment_is_seeded_and_keeps_ranges():
    _, _, target = two_views("L", n=N)
    out1 = augment(images(), target, np.random.default_rng(5))
    out2 = augment(images(), target, np.random.default_rng(5))
    np.testing.assert_array_equal(out1[0][0], out2[0][0])
    assert out1[0][0].min() >= 0 and out1[0][0].max() <= 1
    assert ((out1[1].correspondence >= 0) & (out1[1].correspondence < 1)).all()


def test_augmentation_draw_matches_the_single_steps():
    from gprcli.data.augment import Augmentation

    _, _, target = two_views("L", n=N)
    rng = np.random.default_rng(11)
    for _ in range(8):
        aug = Augmentation.draw(rng, N)
        ims = images()
        expected_images, expected = roll_view(ims, target, 0, aug.roll_a)
        expected_images, expected = roll_view(expected_images, expected, 1, aug.roll_b)
        if aug.mirror:
            expected_images, expected = mirror(expected_images, expected)
        if aug.swap:
            expected_images, expected = swap(expected_images, expected)
        got, heights = aug.targets(target, np.array([1.5, 2.5]))
        assert_same_targets(got, expected)
        a, b = aug.maps(np.moveaxis(ims[0], -1, 0), np.moveaxis(ims[1], -1, 0), N)
        np.testing.assert_array_equal(np.moveaxis(a, 0, -1), expected_images[0])
        np.testing.assert_array_equal(np.moveaxis(b, 0, -1), expected_images[1])
        assert heights.tolist() == ([2.5, 1.5] if aug.swap else [1.5, 2.5])
