import math

import numpy as np
import pytest
from shapely.geometry import Polygon
from shapely.ops import unary_union

from gprcli.errors import GeometryError
from gprcli.fusion import clean_polygon, fuse, straighten_polygon
from gprcli.geometry.polygon import iou, to_shapely
from gprcli.geometry.pose import Pose
from gprcli.layout import LayoutConfig, layout_from_boundaries
from gprcli.layout.walls import WallConfig, is_sliver
from gprcli.registration import register_prediction
from tests.helpers import boundaries, room
from tests.registration.test_network import GT, two_views

# A room with one diagonal wall (45 deg, 2.8 long) between two right angles.
DIAGONAL = np.array([(-2.0, -2.0), (3.0, -2.0), (3.0, 1.0), (1.0, 3.0), (-2.0, 3.0)])
# The registration's errors: about a degree and a few centimetres (camera heights) off the truth.
SMALL_ERROR = Pose(GT.rotation_deg + 1.0, (GT.t[0] + 0.04, GT.t[1] - 0.03))


def _corner_errors(polygon: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """For each true corner, the distance to the nearest corner of ``polygon``."""
    return np.linalg.norm(truth[:, None] - polygon[None], axis=2).min(axis=1)


def _edge_angles_deg(polygon: np.ndarray) -> np.ndarray:
    d = np.roll(polygon, -1, axis=0) - polygon
    return np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 180.0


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


@pytest.mark.parametrize(("name", "walls"), [("convex", 4), ("L", 6)])
def test_two_misaligned_views_fuse_to_one_wall_per_wall(name, walls):
    layout_a, layout_b, _ = two_views(name)
    assert layout_a.walls is not None and len(layout_a.polygon) == walls  # each view is clean already
    union = clean_polygon(unary_union([to_shapely(layout_a.polygon), to_shapely(SMALL_ERROR.apply(layout_b.polygon))]))
    assert len(union) > walls + 2  # the two views disagree: jogs and doubled walls
    plan = fuse([layout_a, layout_b], [Pose.identity(), SMALL_ERROR])
    assert len(plan.polygon) == walls
    assert _corner_errors(plan.polygon, room(name)).max() < 0.1  # corners where the walls meet
    assert Polygon(plan.polygon).exterior.is_ccw and Polygon(plan.polygon).is_valid
    assert iou(plan.polygon, room(name)) > 0.97


def test_l_room_keeps_its_reflex_corner():
    layout_a, layout_b, _ = two_views("L")
    plan = fuse([layout_a, layout_b], [Pose.identity(), SMALL_ERROR])
    assert _corner_errors(plan.polygon, np.array([(0.5, 0.5)]))[0] < 0.05
    assert not Polygon(plan.polygon).convex_hull.equals(Polygon(plan.polygon))


def test_diagonal_wall_keeps_its_angle():
    layout_a, layout_b, _ = two_views(room_a=DIAGONAL)
    plan = fuse([layout_a, layout_b], [Pose.identity(), SMALL_ERROR])
    assert len(plan.polygon) == 5
    assert _corner_errors(plan.polygon, DIAGONAL).max() < 0.1
    angles = _edge_angles_deg(plan.polygon)
    assert np.abs(angles - 135.0).min() < 2.0  # the diagonal, not snapped onto the room's axes


def test_raw_fusion_is_the_cleaned_union():
    u, cv, fv = boundaries(room("L"), 1.65)
    layout_a = layout_from_boundaries(cv, fv, u, LayoutConfig(polygon="raw"))
    room_b = GT.inverse().apply(room("L"))
    _, cv_b, fv_b = boundaries(room_b, 1.65)
    layout_b = layout_from_boundaries(cv_b, fv_b, u, LayoutConfig(polygon="raw"))
    assert layout_a.walls is None
    union = unary_union([to_shapely(layout_a.polygon), to_shapely(SMALL_ERROR.apply(layout_b.polygon))])
    plan = fuse([layout_a, layout_b], [Pose.identity(), SMALL_ERROR])
    np.testing.assert_array_equal(plan.polygon, clean_polygon(union))
    assert len(plan.polygon) > 6  # the research outline, not straightened
    straight = fuse([layout_a, layout_b], [Pose.identity(), SMALL_ERROR], straighten=True)
    assert len(straight.polygon) < len(plan.polygon)


def _square_with(bottom: list[tuple[float, float]] = (), right: list[tuple[float, float]] = ()) -> np.ndarray:
    """A 4 x 4 room (size 4) whose bottom wall (z = 0) runs through the vertices ``bottom``, left to
    right, and its right wall (x = 4) through ``right``, bottom to top."""
    return np.array([(0.0, 0.0), *bottom, (4.0, 0.0), *right, (4.0, 4.0), (0.0, 4.0)])


def test_straighten_removes_features_below_the_wall_fits_sizes():
    config = WallConfig()
    side = 0.75 * config.min_feature * 4.0  # a notch smaller than the smallest feature, beyond the merge
    spike = 0.75 * config.min_width * 4.0  # a spike narrower than the narrowest sliver, 2 long
    assert side > config.tolerance * 4.0 and (2.0 * spike) > config.min_feature**2 * 16.0
    polygon = _square_with(bottom=[(1.0, 0.0), (1.0, side), (1.0 + side, side), (1.0 + side, 0.0)],
                           right=[(4.0, 1.0), (6.0, 1.0), (6.0, 1.0 + spike), (4.0, 1.0 + spike)])
    straight = straighten_polygon(polygon, config)
    assert len(straight) == 4
    np.testing.assert_allclose(Polygon(straight).bounds, (0.0, 0.0, 4.0, 4.0), atol=0.02)
    assert _corner_errors(straight, np.array([(0, 0), (4, 0), (4, 4), (0, 4)], float)).max() < 0.02


# A fused outline from the synthetic test set (s9000_00015, panoramas 1 and 4, as registered): the two
# views' occlusion edges zigzag along the lower left wall.
ZIGZAG = np.array([
    (-0.42, 0.86), (-1.88, -1.01), (-2.02, -1.02), (-2.02, -1.18), (-2.17, -1.38), (-1.99, -1.83),
    (-1.97, -2.17), (-1.8, -2.31), (-1.69, -2.58), (-1.57, -2.49), (-1.16, -2.81), (-0.95, -2.65),
    (-0.25, -3.21), (-0.18, -3.26), (1.8, -0.74), (1.17, -0.25), (0.63, 0.46), (0.51, 0.27), (-0.18, 0.81),
])


def test_straighten_differs_from_the_union_only_by_small_features():
    # Removing small features one after another must not add up to removing a large one.
    config = WallConfig()
    union = Polygon(ZIGZAG)
    straight = straighten_polygon(ZIGZAG, config)
    assert len(straight) < len(ZIGZAG) // 2 + 2
    size = math.sqrt(union.area)
    difference = union.symmetric_difference(Polygon(straight))
    for piece in getattr(difference, "geoms", [difference]):
        assert piece.area < (config.min_feature * size) ** 2 or is_sliver(piece, config.min_width * size)


def test_straighten_keeps_an_alcove_bigger_than_the_smallest_feature():
    config = WallConfig()
    side = 2.0 * config.min_feature * 4.0  # twice the smallest feature's side
    polygon = _square_with([(1.0, 0.0), (1.0, -side), (1.0 + side, -side), (1.0 + side, 0.0)])
    straight = straighten_polygon(polygon, config)
    assert len(straight) == 8
    assert Polygon(straight).area == pytest.approx(16.0 + side**2, rel=1e-6)


def test_straighten_merges_nearly_collinear_edges_and_meets_at_corners():
    # A wall bent by a third of the merge tolerance, and a corner cut by a chamfer of a few centimetres.
    bend = WallConfig().tolerance * 4.0 / 3.0
    polygon = np.array([(0.0, 0.0), (2.0, bend), (4.0, 0.0), (4.0, 3.97), (3.97, 4.0), (0.0, 4.0)])
    straight = straighten_polygon(polygon)
    assert len(straight) == 4
    assert _corner_errors(straight, np.array([(4.0, 4.0)]))[0] < 0.01  # met, not cut
    off_axis = np.abs((_edge_angles_deg(straight) + 45.0) % 90.0 - 45.0)
    assert off_axis.max() < math.degrees(math.atan(bend / 2.0))  # the bent wall is one straight wall


def test_convention_straighten_returns_counter_clockwise_corners():
    clockwise = np.array([(0.0, 0.0), (0.0, 3.0), (3.0, 3.0), (3.0, 0.0)])
    straight = straighten_polygon(clockwise)
    assert Polygon(straight).exterior.is_ccw
    assert Polygon(straight).equals(Polygon(clockwise))


def test_straighten_rejects_a_degenerate_polygon():
    with pytest.raises(GeometryError):
        straighten_polygon(np.array([(0.0, 0.0), (1.0, 0.0)]))


def test_one_view_keeps_its_wall_fit():
    layout_a, _, _ = two_views("U")
    plan = fuse([layout_a], [Pose.identity()])
    np.testing.assert_array_equal(plan.polygon, clean_polygon(to_shapely(layout_a.polygon)))
