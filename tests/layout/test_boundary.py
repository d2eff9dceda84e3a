import math

import numpy as np
import pytest

from gprcli.data.targets import view_boundaries
from gprcli.errors import InputError
from gprcli.geometry import equirect as eq
from gprcli.layout import layout_from_boundaries
from gprcli.layout.boundary import (
    BoundaryConfig,
    edge_gradients,
    refine_boundaries,
    refine_boundary,
    refine_depth,
    room_height,
)
from gprcli.types import Prediction
from tests.layout.test_manhattan import box_panorama

CAMERA, HALF = (0.7, -0.4), (2.5, 1.8)  # box_panorama's defaults
N = 256


def box_floor(yaw_deg: float, n: int = N) -> np.ndarray:
    """The true floor boundary v of :func:`box_panorama`'s room at n columns (its height is 2.6)."""
    psi = math.radians(yaw_deg)
    axis_1, axis_2 = np.array([math.sin(psi), math.cos(psi)]), np.array([math.cos(psi), -math.sin(psi)])
    corners = [(s1 * HALF[0] - CAMERA[0], s2 * HALF[1] - CAMERA[1]) for s1, s2 in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
    polygon = np.array([a1 * axis_1 + a2 * axis_2 for a1, a2 in corners])
    _, floor, _ = view_boundaries(polygon, 2.6, eq.column_centres(n))
    return floor


def rows_of(v: np.ndarray, height: int) -> np.ndarray:
    return (v + 1.0) / 2.0 * height - 0.5


def network_like(floor: np.ndarray, height: int, shift_px: float, seed: int = 0) -> np.ndarray:
    """A boundary as the network gets it wrong: smoothed over 5 columns (rounded corners), shifted by a
    few pixels that vary slowly around the panorama."""
    rows = rows_of(floor, height)
    kernel = np.exp(-0.5 * (np.arange(-6, 7) / 2.5) ** 2)
    smooth = np.convolve(np.r_[rows[-6:], rows, rows[:6]], kernel / kernel.sum(), mode="valid")
    phase = np.random.default_rng(seed).uniform(0, 2 * math.pi)
    smooth = smooth + shift_px * height / 512 * np.sin(2 * math.pi * np.arange(len(rows)) / len(rows) + phase)
    return 2.0 * (smooth + 0.5) / height - 1.0


@pytest.mark.parametrize("yaw", [0.0, 23.0, 61.5])
def test_a_smoothed_and_shifted_floor_moves_back_onto_the_rendered_edge(yaw):
    image = box_panorama(yaw)
    truth = box_floor(yaw)
    start = network_like(truth, 512, shift_px=6.0)
    refined = refine_boundary(start, edge_gradients(image))
    before = np.abs(rows_of(start, 512) - rows_of(truth, 512))
    after = np.abs(rows_of(refined, 512) - rows_of(truth, 512))
    assert np.median(before) > 2.5
    assert np.median(after) < 0.4
    assert np.percentile(after, 95) < 1.0


def test_the_true_boundary_stays_where_it_is():
    image = box_panorama(23.0)
    truth = box_floor(23.0)
    refined = refine_boundary(truth, edge_gradients(image))
    assert np.percentile(np.abs(rows_of(refined, 512) - rows_of(truth, 512)), 95) < 0.5


def test_the_pixel_settings_scale_with_the_image():
    image = box_panorama(23.0, width=512)  # 256 rows: every setting halves in pixels
    truth = box_floor(23.0)
    start = network_like(truth, 256, shift_px=6.0)
    refined = refine_boundary(start, edge_gradients(image))
    after = np.abs(rows_of(refined, 256) - rows_of(truth, 256))
    assert np.median(after) < 0.4
    assert np.percentile(after, 95) < 1.0


def test_without_edges_the_boundary_is_left_alone():
    blank = np.full((512, 1024, 3), 0.5, np.float32)
    start = network_like(box_floor(0.0), 512, shift_px=6.0)
    np.testing.assert_allclose(refine_boundary(start, edge_gradients(blank)), start, atol=1e-12)


def test_an_edge_beyond_the_search_window_is_not_reached():
    image = box_panorama(0.0)
    truth = box_floor(0.0)
    far = 2.0 * (rows_of(truth, 512) + 30.0 + 0.5) / 512 - 1.0  # 30 px below the edge, window 16 px
    refined = refine_boundary(far, edge_gradients(image), BoundaryConfig(search=16.0))
    assert np.all(np.abs(rows_of(refined, 512) - rows_of(far, 512)) <= 16.5)


@pytest.mark.parametrize("shift", [20.0, 28.0])
def test_a_path_pressing_against_the_window_searches_a_wider_one(shift):
    image = box_panorama(23.0)
    truth = box_floor(23.0)
    start = network_like(truth, 512, shift_px=shift)  # up to 20 or 28 px off, the window is 16
    gradients = edge_gradients(image)
    fixed = np.abs(rows_of(refine_boundary(start, gradients, BoundaryConfig(widen=1.0)), 512) - rows_of(truth, 512))
    widened = np.abs(rows_of(refine_boundary(start, gradients), 512) - rows_of(truth, 512))
    assert np.percentile(fixed, 95) > shift - 9.0  # the fixed window leaves the far columns off the edge
    assert np.percentile(widened, 95) < 1.0


def network_prediction(floor: np.ndarray, height: float) -> Prediction:
    """Both views of a prediction with this floor boundary and its ceiling at ``height``."""
    ceiling = eq.depth_to_boundary_v(eq.boundary_v_to_depth(floor, 1.0), height - 1.0, floor=False)
    return Prediction(u=eq.column_centres(len(floor)), ceiling_v=np.stack([ceiling, ceiling]),
                      floor_v=np.stack([floor, floor]), correspondence=np.zeros((2, len(floor))),
                      covisibility=np.zeros((2, len(floor))))


def test_without_joint_the_layout_has_the_refined_floors_depth_and_the_networks_height():
    image = box_panorama(23.0)
    start = network_like(box_floor(23.0), 512, shift_px=6.0)
    refined = refine_boundaries(network_prediction(start, 2.2), image, image, BoundaryConfig(joint=False))
    np.testing.assert_array_equal(refined.floor_v[0], refined.floor_v[1])
    np.testing.assert_allclose(refined.floor_v[0], refine_boundary(start, edge_gradients(image)))
    layout = layout_from_boundaries(refined.ceiling_v[0], refined.floor_v[0], refined.u)
    np.testing.assert_allclose(layout.depth, eq.boundary_v_to_depth(refined.floor_v[0], 1.0), rtol=1e-9)
    assert layout.height == pytest.approx(2.2, rel=1e-9)


@pytest.mark.parametrize("network_height", [2.2, 2.6, 3.1])
def test_the_room_height_is_where_the_ceiling_edge_lies_above_the_floor(network_height):
    image = box_panorama(23.0)  # the ceiling is 1.6 above the camera: height 2.6
    truth = box_floor(23.0)
    ceiling = network_prediction(truth, network_height).ceiling_v[0]
    assert room_height(truth, ceiling, network_height, edge_gradients(image)) == pytest.approx(2.6, rel=0.01)


def test_the_default_layout_has_the_depth_and_height_that_refine_depth_finds():
    image = box_panorama(23.0)
    truth = box_floor(23.0)
    prediction = network_prediction(network_like(truth, 512, shift_px=6.0), 2.3)
    refined = refine_boundaries(prediction, image, image)
    depth, height = refine_depth(prediction.ceiling_v[0], prediction.floor_v[0], edge_gradients(image))
    layout = layout_from_boundaries(refined.ceiling_v[0], refined.floor_v[0], refined.u)
    np.testing.assert_allclose(layout.depth, depth, rtol=1e-9)
    assert layout.height == pytest.approx(height, rel=1e-9)
    assert height == pytest.approx(2.6, rel=0.01)
    assert np.median(np.abs(depth / eq.boundary_v_to_depth(truth, 1.0) - 1.0)) < 0.01


def test_a_rugs_edge_holds_the_floor_alone_but_not_the_floor_and_ceiling_together():
    """A light rug ends 0.3 short of the wall at a = 2.5; the network's floor lies on the rug's far edge
    along that wall. The floor's edge search stays on the rug; the joint search goes to the wall, the only
    depth where the ceiling's edge agrees."""
    image = box_panorama(0.0, rug=(1.6, 2.2, -1.2, 1.2))
    truth = box_floor(0.0)
    lon = eq.u_to_lon(eq.column_centres(N))
    depth_true = eq.boundary_v_to_depth(truth, 1.0)
    x, z = depth_true * np.sin(lon), depth_true * np.cos(lon)
    # At yaw 0, a = Z + 0.7 and b = X - 0.4: the wall is Z = 1.8, the rug's far edge Z = 1.5, X in [-0.8, 1.6].
    on_wall = (np.abs(z - 1.8) < 1e-6) & (x * 1.5 / 1.8 > -0.7) & (x * 1.5 / 1.8 < 1.5)
    rug_depth = np.where(on_wall, depth_true * 1.5 / 1.8, depth_true)
    start = eq.depth_to_boundary_v(rug_depth, 1.0)
    prediction = network_prediction(start, 2.6)
    gradients = edge_gradients(image)
    floor_only, _ = refine_depth(prediction.ceiling_v[0], start, gradients, BoundaryConfig(joint=False))
    joint, _ = refine_depth(prediction.ceiling_v[0], start, gradients)
    assert on_wall.sum() > 20
    assert np.median(np.abs(floor_only[on_wall] / depth_true[on_wall] - 1.0)) > 0.1
    assert np.median(np.abs(joint[on_wall] / depth_true[on_wall] - 1.0)) < 0.02


def test_an_edge_far_stronger_than_the_walls_counts_as_one_strong_edge():
    """Walls barely lighter than the floor (0.1 of contrast, a bright ceiling above them) and a white rug
    0.3 short of the wall at a = 2.5, whose edge is seven times as strong as the wall's: uncapped, the
    rug's floor edge outweighs the wall's floor and ceiling edges together; capped at a strong edge's
    strength (``edge_cap``, the default), the joint search goes to the wall."""
    image = box_panorama(0.0, rug=(1.6, 2.2, -1.2, 1.2), greys=[0.36, 0.35, 0.34, 0.37, 0.25, 0.95])
    truth = box_floor(0.0)
    lon = eq.u_to_lon(eq.column_centres(N))
    depth_true = eq.boundary_v_to_depth(truth, 1.0)
    x, z = depth_true * np.sin(lon), depth_true * np.cos(lon)
    on_wall = (np.abs(z - 1.8) < 1e-6) & (x * 1.5 / 1.8 > -0.7) & (x * 1.5 / 1.8 < 1.5)  # as in the test above
    start = eq.depth_to_boundary_v(np.where(on_wall, depth_true * 1.5 / 1.8, depth_true), 1.0)
    prediction = network_prediction(start, 2.6)
    gradients = edge_gradients(image)
    uncapped, _ = refine_depth(prediction.ceiling_v[0], start, gradients, BoundaryConfig(edge_cap=0.0))
    capped, _ = refine_depth(prediction.ceiling_v[0], start, gradients)
    assert np.median(np.abs(uncapped[on_wall] / depth_true[on_wall] - 1.0)) > 0.1
    assert np.median(np.abs(capped[on_wall] / depth_true[on_wall] - 1.0)) < 0.02
    elsewhere = ~on_wall
    assert np.median(np.abs(capped[elsewhere] / depth_true[elsewhere] - 1.0)) < 0.02


def test_refine_boundary_rejects_a_grey_image_without_channels():
    with pytest.raises(InputError, match="RGB"):
        edge_gradients(np.zeros((256, 512), np.float32))


@pytest.mark.parametrize(("refine", "width", "moved"), [(True, 1024, True), (False, 1024, False), (True, 256, False)])
def test_the_estimator_refines_floors_only_when_refining_images_wide_enough(refine, width, moved):
    from gprcli.estimate import Estimator

    image = box_panorama(23.0, width=width)
    start = network_like(box_floor(23.0), 512, shift_px=6.0)
    prediction = Prediction(u=eq.column_centres(N), ceiling_v=np.stack([-start, -start]),
                            floor_v=np.stack([start, start]), correspondence=np.zeros((2, N)),
                            covisibility=np.zeros((2, N)))
    out = Estimator("gprnet", model=object(), refine=refine).refined(prediction, image, image)
    assert (not np.allclose(out.floor_v, prediction.floor_v)) == moved


def test_a_pair_the_refined_floors_cannot_register_falls_back_to_the_networks_floors(synth_tour):
    import dataclasses

    from gprcli.data.targets import pair_targets
    from gprcli.data.zind import find_pairs, load_tour
    from gprcli.estimate import Estimator
    from gprcli.image import read_panorama

    pair = find_pairs(load_tour(synth_tour))[0]
    raw = pair_targets(pair, N)
    unusable = dataclasses.replace(raw, covisibility=np.zeros_like(raw.covisibility))  # nothing to match
    estimator = Estimator("gprnet", model=object())
    estimator.predict = lambda a, b: raw
    estimator.refined = lambda prediction, a, b: unusable
    a, b = read_panorama(pair.a.image_path), read_panorama(pair.b.image_path)
    estimate = estimator.estimate(a, b)
    assert estimate.registration.ok and estimate.prediction is raw
    estimator.predict = lambda a, b: unusable  # nothing to fall back to: the failure stands
    assert not estimator.estimate(a, b).registration.ok


def test_the_running_median_removes_what_is_narrower_than_its_window_and_keeps_steps():
    from gprcli.layout.boundary import _cyclic_median

    x = np.zeros(32)
    x[10:13] = 9.0  # a 3-column excursion
    x[20:] = 4.0  # a step (and, cyclically, the step back at the seam)
    out = _cyclic_median(x, 7)
    expected = np.zeros(32)
    expected[20:] = 4.0
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(_cyclic_median(x, 1), x)
