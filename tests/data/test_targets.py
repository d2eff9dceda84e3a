"""Ground-truth targets: boundaries, correspondence, covisibility and dense layout depth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gprcli.data.targets import (
    cast_depth,
    covisible_points,
    layout_depth_map,
    pair_targets,
    view_boundaries,
)
from gprcli.data.zind import Pair, Panorama, find_pairs, load_tour
from gprcli.errors import GeometryError
from gprcli.geometry.equirect import (
    ceiling_height_from_boundaries,
    column_centres,
    depth_to_points,
    lat_to_v,
    row_to_v,
    u_to_lon,
    v_to_lat,
)
from gprcli.geometry.polygon import iou
from gprcli.geometry.pose import Pose


@pytest.fixture(scope="module")
def sample(zind_sample) -> list[Panorama]:
    return load_tour(zind_sample / "000", require_images=False)


@pytest.fixture(scope="module")
def sample_pairs(sample) -> list[Pair]:
    return find_pairs(sample)


# ------------------------------------------------------------------------------------------------
# Synthetic rooms: a polygon in a world frame (X, Z) seen by cameras at given centres and yaws
# ------------------------------------------------------------------------------------------------
SQUARE = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])
L_ROOM = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [2.0, 2.0], [2.0, 4.0], [0.0, 4.0]])


def _pano(name: str, world_poly: np.ndarray, centre, yaw_deg: float, ceiling: float = 2.0) -> Panorama:
    world_from_cam = Pose(yaw_deg, tuple(centre))
    local = world_from_cam.inverse().apply(world_poly)
    return Panorama(
        tour="synthetic", floor="floor_01", complete_room="complete_room_01", partial_room="partial_room_01",
        pano=name, image_path=None, is_primary=True, is_inside=True, is_ceiling_flat=True,
        camera_height=1.0, ceiling_height=ceiling, layout_raw=local, layout_complete=local,
        layout_visible=local, complete_internal=[], doors=np.zeros((0, 2, 2)), windows=np.zeros((0, 2, 2)),
        openings=np.zeros((0, 2, 2)), rotation_deg=yaw_deg, translation=np.asarray(centre, float), scale=1.0,
        meters_per_unit=None,
    )


def _pair(world_poly, centre_a, yaw_a, centre_b, yaw_b) -> Pair:
    a = _pano("pano_a", world_poly, centre_a, yaw_a)
    b = _pano("pano_b", world_poly, centre_b, yaw_b)
    a_from_b = Pose(yaw_a, tuple(centre_a)).inverse().compose(Pose(yaw_b, tuple(centre_b)))
    return Pair(a, b, a_from_b, True)


# ------------------------------------------------------------------------------------------------
# Boundaries
# ------------------------------------------------------------------------------------------------
def test_view_boundaries_known_values_square_room():
    """Camera at the centre of a 2 x 2 room, ceiling 2 high: every boundary is 45 deg off the horizon
    at the wall middles (depth 1), floor v = +0.5, ceiling v = -0.5."""
    square = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    u = np.array([0.0, 0.25, 0.5, 0.75])
    ceiling_v, floor_v, depth = view_boundaries(square, 2.0, u)
    np.testing.assert_allclose(depth, 1.0)
    np.testing.assert_allclose(floor_v, 0.5)
    np.testing.assert_allclose(ceiling_v, -0.5)
    # A corner (u = 0.625 looks along +X+Z) is sqrt(2) away.
    _, floor_v, depth = view_boundaries(square, 2.0, np.array([0.625]))
    np.testing.assert_allclose(depth, math.sqrt(2.0))
    np.testing.assert_allclose(floor_v, lat_to_v(-math.atan(1 / math.sqrt(2.0))))


@pytest.mark.parametrize("n", [1, 7, 256, 1000])
def test_view_boundaries_any_column_count(n):
    c, f, d = view_boundaries(SQUARE - 1.0, 1.7, column_centres(n))
    assert c.shape == f.shape == d.shape == (n,)
    assert (c < 0).all() and (f > 0).all()


def test_view_boundaries_camera_outside_raises():
    with pytest.raises(GeometryError, match="outside"):
        view_boundaries(SQUARE + 10.0, 1.6, column_centres(16))
    with pytest.raises(GeometryError, match="ceiling"):
        view_boundaries(SQUARE - 1.0, 0.9, column_centres(16))


def test_gt_boundaries_rebuild_the_visible_layout(sample):
    """256-column GT boundaries -> polygon: IoU >= 0.99 for the simple rooms (<= 8 vertices), and the
    ceiling height is recovered from the two boundaries. The many-cornered rooms of complete_room_06 lose
    thin corners between 256 samples (IoU >= 0.9 there, >= 0.98 at 1024 columns)."""
    inside = [p for p in sample if p.is_inside and p.layout_visible is not None]
    assert len(inside) == 26
    for p in inside:
        for n, simple_min, any_min in ((256, 0.99, 0.9), (1024, 0.995, 0.98)):
            u = column_centres(n)
            ceiling_v, floor_v, depth = view_boundaries(p.layout_visible, p.ceiling_height, u)
            value = iou(depth_to_points(depth, u), p.layout_visible)
            assert value >= (simple_min if len(p.layout_visible) <= 8 else any_min), (p.key, n, value)
            assert ceiling_height_from_boundaries(ceiling_v, floor_v) == pytest.approx(p.ceiling_height)


# ------------------------------------------------------------------------------------------------
# Covisibility and correspondence
# ------------------------------------------------------------------------------------------------
def test_covisible_in_plain_sight_and_hidden_behind_a_wall():
    """Camera at (3, 1) in the L-shaped room: (4, 1) is in plain sight, (1, 4) hides behind the reflex
    corner (2, 2), (1, 1) on no wall seen by the camera does not match its own boundary."""
    cam = np.array([3.0, 1.0])
    local = L_ROOM - cam
    targets = np.array([[4.0, 1.0], [1.0, 4.0], [3.0, 0.0], [1.0, 1.0]]) - cam
    u, seen = covisible_points(targets, [local], local)
    np.testing.assert_array_equal(seen, [True, False, True, False])
    np.testing.assert_allclose(u[0], 0.75)  # +X


def test_covisibility_is_one_everywhere_in_a_convex_room():
    t = pair_targets(_pair(SQUARE, (1.0, 1.2), 30.0, (2.9, 3.1), -110.0), n=128)
    np.testing.assert_array_equal(t.covisibility, 1.0)


def test_covisibility_zero_behind_a_wall_in_an_l_room():
    # A at (1, 1) sees the whole L; B at (3, 1) cannot see the top arm.
    t = pair_targets(_pair(L_ROOM, (1.0, 1.0), 0.0, (3.0, 1.0), 0.0), n=256)
    u = t.u
    looks_up = np.argmin(np.abs(u - 0.5))  # A looks along +Z at (1, 4)
    looks_right = np.argmin(np.abs(u - 0.75))  # A looks along +X at (4, 1)
    assert t.covisibility[0, looks_up] == 0.0
    assert t.covisibility[0, looks_right] == 1.0
    # A's ray delta off +X hits the wall X = 4 three times farther than B is from it: atan(3 tan delta).
    delta = (u[looks_right] - 0.75) * 2 * math.pi
    expected = 0.75 + math.atan(3 * math.tan(delta)) / (2 * math.pi)
    np.testing.assert_allclose(t.correspondence[0, looks_right], expected, atol=1e-12)
    assert t.covisibility[1].min() == 1.0  # B sees only walls that A sees too
    assert 0.3 < t.covisibility[0].mean() < 0.9


def test_targets_swap_with_the_pair():
    pair = _pair(L_ROOM, (1.0, 1.0), 20.0, (3.2, 1.1), -75.0)
    swapped = Pair(pair.b, pair.a, pair.a_from_b.inverse(), True)
    t, s = pair_targets(pair, n=64), pair_targets(swapped, n=64).swapped()
    for field in ("ceiling_v", "floor_v", "correspondence", "covisibility"):
        np.testing.assert_allclose(getattr(t, field), getattr(s, field), atol=1e-12, err_msg=field)


def test_correspondence_lands_on_the_same_point_for_sample_pairs(sample_pairs):
    """For A's covisible columns, casting B's layout at the predicted B column hits the same floor point."""
    for pair in sample_pairs:
        t = pair_targets(pair)
        assert t.covisibility.shape == (2, 256)
        for k, (src, dst, pose) in enumerate(
            ((pair.a, pair.b, pair.a_from_b.inverse()), (pair.b, pair.a, pair.a_from_b))
        ):
            seen = t.covisibility[k] > 0
            own = depth_to_points(cast_depth(src.layout_visible, t.u), t.u)
            expected = pose.apply(own)[seen]
            u_dst = t.correspondence[k, seen]
            landed = depth_to_points(cast_depth(dst.layout_visible, u_dst), u_dst)
            np.testing.assert_allclose(landed, expected, atol=1e-6, err_msg=pair.key)
    mean_covis = np.mean([pair_targets(p, n=64).covisibility.mean() for p in sample_pairs[:3]])
    assert mean_covis > 0.5  # the simple one-room pairs see most of each other


def test_pair_targets_complete_layout(sample_pairs):
    pair = next(p for p in sample_pairs if p.a.pano == "pano_12")
    t = pair_targets(pair, n=64, layout="complete")
    assert t.floor_v.shape == (2, 64) and np.isfinite(t.floor_v).all()
    with pytest.raises(ValueError, match="layout"):
        pair_targets(pair, layout="raw")


# ------------------------------------------------------------------------------------------------
# Dense layout depth
# ------------------------------------------------------------------------------------------------
def test_layout_depth_map_known_values():
    square = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    d = layout_depth_map(square, 3.0, 64)
    assert d.shape == (32, 64)
    lat = v_to_lat(row_to_v(np.arange(32), 32))
    col = 32  # u = 32.5 / 64, looks (almost) along +Z at the wall Z = 1
    wall = 1.0 / math.cos(u_to_lon(32.5 / 64))
    expected = np.minimum(wall / np.cos(lat), np.where(lat < 0, -1.0 / np.sin(lat), 2.0 / np.sin(lat)))
    np.testing.assert_allclose(d[:, col], expected)
    assert d[-1, col] == pytest.approx(1.0 / math.sin(-lat[-1]))  # bottom row: the floor
    assert d[0, col] == pytest.approx(2.0 / math.sin(lat[0]))  # top row: the ceiling, 2 above


def test_layout_depth_map_points_lie_on_the_room_surfaces():
    """Every pixel's 3D point is on the floor, the ceiling or a wall of the extruded L room."""
    local = L_ROOM - np.array([1.0, 1.0])
    h, width = 2.5, 128
    d = layout_depth_map(local, h, width, 48)
    u = column_centres(width)[None, :]
    lat = v_to_lat(row_to_v(np.arange(48), 48))[:, None]
    lon = u_to_lon(u)
    x, y, z = d * np.cos(lat) * np.sin(lon), d * np.sin(lat), d * np.cos(lat) * np.cos(lon)
    on_plane = np.isclose(y, -1.0) | np.isclose(y, h - 1.0)
    wall = cast_depth(local, column_centres(width))[None, :]
    inside = (y >= -1 - 1e-9) & (y <= h - 1 + 1e-9)
    on_wall = np.isclose(np.hypot(x, z), np.broadcast_to(wall, x.shape)) & inside
    assert (on_plane | on_wall).all()
