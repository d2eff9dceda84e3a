import numpy as np
import pytest

from gprcli.geometry.pose import Pose


def test_apply_inverse_compose():
    a_from_b = Pose(37.3, (1.08, -0.05))
    b_from_c = Pose(-120.0, (0.3, 2.0))
    p = np.random.default_rng(0).normal(size=(20, 2))
    np.testing.assert_allclose(a_from_b.inverse().apply(a_from_b.apply(p)), p, atol=1e-12)
    np.testing.assert_allclose(a_from_b.compose(b_from_c).apply(p), a_from_b.apply(b_from_c.apply(p)), atol=1e-12)


def test_convention_translation_is_camera_centre():
    a_from_b = Pose(90.0, (2.0, 1.0))
    np.testing.assert_allclose(a_from_b.apply([0.0, 0.0]), [2.0, 1.0])
    # rotation_deg adds to longitude: B's forward (+Z) is A's +X for 90 deg.
    np.testing.assert_allclose(a_from_b.apply([0.0, 1.0]) - a_from_b.t, [1.0, 0.0], atol=1e-12)


def test_wrap_and_dict_round_trip():
    p = Pose(370.0, (1, 2))
    assert p.rotation_deg == pytest.approx(10.0)
    assert Pose(-190.0, (0, 0)).rotation_deg == pytest.approx(170.0)
    assert Pose.from_dict(p.to_dict()) == p
