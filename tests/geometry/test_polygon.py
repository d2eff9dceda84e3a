import numpy as np
import pytest

from gprcli.errors import GeometryError
from gprcli.geometry import equirect as eq
from gprcli.geometry.polygon import horizon_depth, iou, segments_blocked, to_shapely
from tests.helpers import room


def test_horizon_depth_known_values():
    square = np.array([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)])
    u = np.array([0.5, 0.75, 0.0, 0.625])  # +Z, +X, -Z, 45 deg between
    np.testing.assert_allclose(horizon_depth(square, u), [1.0, 1.0, 1.0, np.sqrt(2)], atol=1e-12)
    # Outside the polygon looking away: no hit.
    assert np.isinf(horizon_depth(square, np.array([0.5]), origin=(0.0, 5.0)))[0]


def test_segments_blocked_by_wall():
    walls = [room("L")]
    origin = np.array([-1.0, 2.5])  # in the L's upper arm
    targets = np.array([[-2.0, 0.0], [2.5, -1.5], [2.8, 0.5]])  # plain sight, behind the corner, on a wall
    blocked = segments_blocked(origin, targets, walls)
    assert blocked.tolist() == [False, True, True]
    assert not segments_blocked(np.zeros(2), np.array([[3.0, 0.0]]), walls)[0]  # a point on a wall it faces


def test_iou_of_known_squares():
    a = np.array([(0, 0), (2, 0), (2, 2), (0, 2)], float)
    b = a + [1.0, 0.0]
    assert iou(a, b) == pytest.approx(2 / 6)
    assert iou(a, a) == pytest.approx(1.0)


def test_bad_polygon_raises():
    with pytest.raises(GeometryError):
        to_shapely(np.zeros((2, 2)))
    with pytest.raises(GeometryError):
        to_shapely(np.array([(0, 0), (1, np.nan), (1, 1)]))


def test_bowtie_is_repaired():
    p = to_shapely(np.array([(0, 0), (2, 2), (2, 0), (0, 2)], float))
    assert p.is_valid and p.area == pytest.approx(1.0)


def test_depth_of_rotated_room_is_rotation_invariant():
    u = eq.column_centres(360)
    d0 = horizon_depth(room("L"), u)
    d1 = horizon_depth(room("L", 10.0), u)
    np.testing.assert_allclose(np.roll(d0, 10), d1, atol=1e-9)
