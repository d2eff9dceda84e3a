"""The wall fit on ray-cast rooms with known corners: Manhattan, L-shaped, diagonal-walled, pentagonal."""

import math

import numpy as np
import pytest

from gprcli.errors import GeometryError
from gprcli.geometry import equirect as eq
from gprcli.geometry.polygon import horizon_depth, iou
from gprcli.layout.walls import WallConfig, fit_walls, segment_ring
from tests.helpers import room, visible_polygon

NOISE_DEG = 0.3  # boundary noise: about one pixel of a 512-row panorama
CORNER_TOLERANCE = 0.1  # camera heights: 2-3 % of these rooms' size


def noisy_points(polygon: np.ndarray, seed: int = 0, noise_deg: float = NOISE_DEG, n: int = 256):
    """Per-column boundary points of a room seen from the origin, the floor boundary's latitude perturbed
    by Gaussian noise, and each point's standard deviation along its ray (d = cot|lat|, so
    sd(d) = (1 + d^2) sd(lat))."""
    u = eq.column_centres(n)
    depth = horizon_depth(polygon, u)
    v = eq.depth_to_boundary_v(depth, 1.0, floor=True)
    rng = np.random.default_rng(seed)
    v = v + rng.normal(0.0, math.radians(noise_deg) / (math.pi / 2), n)  # v spans pi/2 of latitude per unit
    noisy = eq.boundary_v_to_depth(v, 1.0)
    return eq.depth_to_points(noisy, u), math.radians(noise_deg) * (1.0 + noisy**2)


def rotate(polygon, degrees):
    return eq.rotate_xz(np.asarray(polygon, dtype=np.float64), math.radians(degrees))


def corner_errors(fitted: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Distance from each true corner to the nearest fitted corner."""
    return np.linalg.norm(truth[:, None] - fitted[None], axis=2).min(axis=1)


def turn_angles_deg(polygon: np.ndarray) -> np.ndarray:
    """Exterior turn at each vertex (degrees, signed), counter-clockwise polygon."""
    e = np.roll(polygon, -1, 0) - polygon
    a = np.arctan2(e[:, 1], e[:, 0])
    return np.degrees((a - np.roll(a, 1) + np.pi) % (2 * np.pi) - np.pi)


def edge_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Undirected angle of segment a-b, degrees in [0, 180)."""
    return math.degrees(math.atan2(b[1] - a[1], b[0] - a[0])) % 180.0


def angle_diff_deg(a: float, b: float, period: float = 180.0) -> float:
    return abs((a - b + period / 2) % period - period / 2)


@pytest.mark.parametrize("degrees", [0.0, 17.0, -61.0])
@pytest.mark.parametrize("seed", [0, 1])
def test_rectangle_gives_four_perpendicular_walls(degrees, seed):
    truth = room("convex", degrees)
    points, noise = noisy_points(truth, seed)
    fit = fit_walls(points, noise=noise)
    assert fit is not None
    assert len(fit.walls) == 4
    assert all(w.snapped and w.points >= 20 for w in fit.walls)
    np.testing.assert_allclose(np.abs(turn_angles_deg(fit.polygon)), 90.0, atol=1e-6)
    assert corner_errors(fit.polygon, truth).max() < CORNER_TOLERANCE
    # The wall direction found from the walls is the room's (R_y turns walls by -degrees).
    assert angle_diff_deg(math.degrees(fit.direction), -degrees, 90.0) < 1.0


@pytest.mark.parametrize("degrees", [0.0, 23.0, 148.0])
def test_l_shape_keeps_its_six_walls_and_right_angles(degrees):
    truth = room("L", degrees)
    points, noise = noisy_points(truth, seed=3)
    fit = fit_walls(points, noise=noise)
    assert fit is not None
    assert len(fit.polygon) == 6
    turns = turn_angles_deg(fit.polygon)
    np.testing.assert_allclose(np.abs(turns), 90.0, atol=1e-6)
    assert (turns < 0).sum() == 1  # one reflex corner, turning the other way
    assert corner_errors(fit.polygon, truth).max() < CORNER_TOLERANCE


@pytest.mark.parametrize("diagonal_deg", [30.0, 45.0])
def test_a_diagonal_wall_keeps_its_angle(diagonal_deg):
    # A 5 x 3.5 room whose top-right corner is cut by a wall at diagonal_deg to the x axis.
    leg = 1.8
    rise = leg * math.tan(math.radians(diagonal_deg))
    truth = np.array([(-2.0, -1.5), (3.0, -1.5), (3.0, 2.0 - rise), (3.0 - leg, 2.0), (-2.0, 2.0)])
    truth = rotate(truth, 12.0)
    points, noise = noisy_points(truth, seed=5)
    fit = fit_walls(points, direction=math.radians(-12.0), noise=noise)
    assert fit is not None
    assert len(fit.walls) == 5
    assert corner_errors(fit.polygon, truth).max() < CORNER_TOLERANCE
    true_diagonal = edge_angle_deg(truth[2], truth[3])
    diagonal = [w for w in fit.walls if angle_diff_deg(edge_angle_deg(w.start, w.end), true_diagonal) < 10.0]
    assert len(diagonal) == 1 and not diagonal[0].snapped
    assert angle_diff_deg(edge_angle_deg(diagonal[0].start, diagonal[0].end), true_diagonal) < 1.5
    others = [w for w in fit.walls if w is not diagonal[0]]
    assert all(w.snapped for w in others)
    for w in others:  # on the measured direction or its perpendicular
        assert angle_diff_deg(edge_angle_deg(w.start, w.end), -12.0, 90.0) < 1e-6


def test_a_pentagon_is_not_squared_off():
    # A regular pentagon: no right angles anywhere; one wall lies along the given direction.
    k = np.arange(5)
    truth = 3.0 * np.stack([np.cos(2 * np.pi * k / 5 + 0.3), np.sin(2 * np.pi * k / 5 + 0.3)], -1)
    along = math.atan2(*(truth[1] - truth[0])[::-1])
    points, noise = noisy_points(truth, seed=2)
    fit = fit_walls(points, direction=along, noise=noise)
    assert fit is not None
    assert len(fit.walls) == 5
    assert corner_errors(fit.polygon, truth).max() < CORNER_TOLERANCE
    np.testing.assert_allclose(np.abs(turn_angles_deg(fit.polygon)), 72.0, atol=2.0)
    assert sum(w.snapped for w in fit.walls) <= 1  # only the wall that is on the direction


def test_occluded_arms_close_along_what_the_camera_sees():
    truth = room("U", 8.0)
    points, noise = noisy_points(truth, seed=4)
    fit = fit_walls(points, noise=noise)
    assert fit is not None
    assert iou(fit.polygon, visible_polygon(truth)) > 0.95
    assert any(w.points == 0 for w in fit.walls)  # the occlusion edges have no points of their own


def test_noise_free_rooms_are_exact():
    for name in ("convex", "L", "T"):
        truth = room(name, 33.3)
        u = eq.column_centres(256)
        fit = fit_walls(eq.depth_to_points(horizon_depth(truth, u), u))
        assert fit is not None and len(fit.walls) == len(truth), name
        assert corner_errors(fit.polygon, truth).max() < 1e-6, name


def test_convention_counter_clockwise_ring_of_walls():
    points, noise = noisy_points(room("L", 40.0), seed=6)
    fit = fit_walls(points, noise=noise)
    polygon = fit.polygon
    signed_area = 0.5 * np.sum(polygon[:, 0] * np.roll(polygon[:, 1], -1) - np.roll(polygon[:, 0], -1) * polygon[:, 1])
    assert signed_area > 0
    for a, b in zip(fit.walls, fit.walls[1:] + fit.walls[:1], strict=True):
        np.testing.assert_array_equal(a.end, b.start)
    assert -math.pi / 4 <= fit.direction < math.pi / 4


def test_segment_ring_finds_the_sides_of_a_square():
    side = np.linspace(-1.0, 1.0, 20, endpoint=False)
    square = np.concatenate([np.stack([side, -np.ones(20)], -1), np.stack([np.ones(20), side], -1),
                             np.stack([-side, np.ones(20)], -1), np.stack([-np.ones(20), -side], -1)])
    runs = segment_ring(np.roll(square, 7, axis=0), np.full(80, 0.01), penalty=10.0)
    assert sorted(len(r) for r in runs) == [20, 20, 20, 20]
    assert sorted(np.concatenate(runs).tolist()) == list(range(80))


def test_without_snapping_the_walls_keep_their_measured_angles():
    truth = room("convex", 17.0)
    points, noise = noisy_points(truth, seed=0)
    fit = fit_walls(points, noise=noise, config=WallConfig(snap_deg=0.0))
    assert fit is not None and len(fit.walls) == 4
    assert not any(w.snapped for w in fit.walls)
    assert not np.allclose(np.abs(turn_angles_deg(fit.polygon)), 90.0, atol=1e-6)


def test_bad_input_raises():
    with pytest.raises(GeometryError):
        fit_walls(np.zeros((5, 2)))
    with pytest.raises(GeometryError):
        fit_walls(np.full((16, 2), np.nan))
    with pytest.raises(GeometryError):
        fit_walls(np.stack([np.linspace(0, 1, 16), np.zeros(16)], -1))  # no area
    points, _ = noisy_points(room("convex"))
    with pytest.raises(GeometryError):
        fit_walls(points, noise=np.zeros(len(points)))


def test_a_hairline_where_two_polygons_share_an_edge_does_not_make_a_real_change_a_sliver():
    """A 1 x 0.5 bump joined to a strip 1e-9 high along the edge the two polygons share to rounding: the
    strip adds its length twice to the piece's perimeter (mean width 0.11, a sliver at width 0.3); without
    it the bump is 0.33 wide on average, a real change of the room."""
    from shapely.geometry import Polygon

    from gprcli.layout.walls import difference_pieces, small_feature_change

    lift = 3.0 + 1e-9
    before = Polygon([(0, 0), (4, 0), (4, 3), (0, 3)])
    after = Polygon([(0, 0), (4, 0), (4, lift), (2.5, lift), (2.5, 3.5), (1.5, 3.5), (1.5, lift), (0, lift)])
    difference = before.symmetric_difference(after)
    assert 2 * difference.area < 0.3 * difference.length  # what the sliver test saw
    (piece,) = difference_pieces(difference, 0.3)
    assert piece.area == pytest.approx(0.5, abs=1e-6) and piece.length == pytest.approx(3.0, abs=1e-3)
    assert small_feature_change(before, after, feature=0.5, width=0.3) is None
    thin = Polygon([(0, 0), (4, 0), (4, 3.05), (0, 3.05)])  # a real sliver 0.05 wide stays one
    assert small_feature_change(before, thin, feature=0.1, width=0.3) == pytest.approx(0.2)
