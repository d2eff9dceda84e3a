import numpy as np
import pytest
from shapely.geometry import Polygon

from gprcli.errors import GeometryError
from gprcli.fusion import clean_polygon, fuse
from gprcli.geometry.polygon import iou
from gprcli.geometry.pose import Pose
from gprcli.registration import register_prediction
from tests.helpers import room
from tests.registration.test_network import GT, two_views


def test_two_registered_views_fuse_to_the_room():
    layout_a, layout_b, pred = two_views("L")
    result = register_prediction(layout_a, layout_b, pred)
    plan = fuse([layout_a, layout_b], [Pose.identity(), result.a_from_b], names=["a.jpg", "b.jpg"])
    assert iou(plan.polygon, room("L")) > 0.99
    assert plan.height == pytest.approx(1.65)
    np.testing.assert_allclose(plan.camera_positions[1], GT.t, atol=1e-3)
    assert plan.names == ["a.jpg", "b.jpg"] and not plan.camera_height_known
    assert Polygon(plan.polygon).is_valid


def test_three_views_chain_to_the_first():
    layout_a, layout_b, _ = two_views("T")
    c_pose = Pose(-60.0, (0.2, -2.5))
    layout_a2, layout_c, _ = two_views("T", c_pose)
    plan = fuse([layout_a, layout_b, layout_c], [Pose.identity(), GT, c_pose], camera_height_m=1.45)
    assert iou(plan.polygon, room("T")) > 0.99
    assert plan.camera_height_known and plan.height_m == pytest.approx(1.65 * 1.45)
    assert len(plan.view_polygons) == 3


def test_cleanup_removes_slivers_and_holes():
    square = Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], holes=[[(1, 1), (2, 1), (2, 2), (1, 2)]])
    spike = Polygon([(4, 2), (6, 2.005), (4, 2.01)])
    cleaned = clean_polygon(square.union(spike))
    poly = Polygon(cleaned)
    assert poly.area == pytest.approx(16.0, rel=1e-3)
    assert len(poly.interiors) == 0
    assert poly.bounds[2] == pytest.approx(4.0, abs=1e-2)


def test_fuse_rejects_mismatched_inputs():
    layout_a, _, _ = two_views("convex")
    with pytest.raises(GeometryError):
        fuse([layout_a], [])
