import math

import numpy as np
import pytest

from gprcli.geometry import equirect as eq
from gprcli.geometry.polygon import horizon_depth
from gprcli.geometry.pose import Pose
from gprcli.layout import layout_from_boundaries
from gprcli.registration import RansacConfig, fit_rigid, ransac_rigid, register_prediction, sample_cyclic
from gprcli.types import Prediction
from tests.helpers import boundaries, room

GT = Pose(37.3, (1.08, -0.55))  # a_from_b


def two_views(name="L", a_from_b=GT, n=256, height=1.65, room_a=None):
    """Layouts of views A (at the origin) and B (at a_from_b) of one room, and the exact Prediction."""
    room_a = room(name) if room_a is None else room_a
    room_b = a_from_b.inverse().apply(room_a)
    u = eq.column_centres(n)
    layouts, corr, covis = [], [], []
    for own, other_from_own, other_room in (
        (room_a, a_from_b.inverse(), room_b),
        (room_b, a_from_b, room_a),
    ):
        _, cv, fv = boundaries(own, height, n)
        layouts.append(layout_from_boundaries(cv, fv, u))
        points = eq.depth_to_points(horizon_depth(own, u), u)
        u_other, d_other = eq.points_to_depth(other_from_own.apply(points))
        seen = np.abs(horizon_depth(other_room, u_other) - d_other) < 1e-6
        corr.append(u_other)
        covis.append(seen.astype(float))
    _, cva, fva = boundaries(room_a, height, n)
    _, cvb, fvb = boundaries(room_b, height, n)
    pred = Prediction(u, np.stack([cva, cvb]), np.stack([fva, fvb]), np.stack(corr), np.stack(covis))
    return layouts[0], layouts[1], pred


def pose_error(pose, gt):
    return abs((pose.rotation_deg - gt.rotation_deg + 180) % 360 - 180), float(np.linalg.norm(pose.t - gt.t))


@pytest.mark.parametrize("name", ["convex", "L", "T"])
def test_exact_pose_from_noiseless_correspondences(name):
    layout_a, layout_b, pred = two_views(name)
    result = register_prediction(layout_a, layout_b, pred, RansacConfig(refine_iterations=0))
    assert result.ok, result.reason
    rot_err, t_err = pose_error(result.a_from_b, GT)
    assert rot_err < 0.01
    assert t_err < 1e-3
    assert 0.5 < result.confidence <= 1.0
    assert result.inliers > 100
    # the outline refinement (default) stays within the polygons' own precision (256 columns)
    refined = register_prediction(layout_a, layout_b, pred)
    rot_err, t_err = pose_error(refined.a_from_b, GT)
    assert rot_err < 0.03 and t_err < 3e-3


def test_pose_with_half_outliers_and_noise():
    rng = np.random.default_rng(0)
    b = rng.uniform(-3, 3, (400, 2))
    a = GT.apply(b)
    a = a + rng.normal(0, 0.01, a.shape) * np.linalg.norm(a, axis=1, keepdims=True)
    outliers = rng.random(len(a)) < 0.5
    a[outliers] = rng.uniform(-4, 4, (outliers.sum(), 2))
    result = ransac_rigid(a, b)
    assert result.ok, result.reason
    rot_err, t_err = pose_error(result.a_from_b, GT)
    assert rot_err < 0.5
    assert t_err < 0.02
    assert result.correspondences == 400
    assert abs(result.inliers - (~outliers).sum()) < 40


def test_ransac_is_deterministic():
    rng = np.random.default_rng(3)
    b = rng.uniform(-3, 3, (100, 2))
    a = GT.apply(b) + rng.normal(0, 0.02, b.shape)
    r1, r2 = ransac_rigid(a, b), ransac_rigid(a, b)
    assert r1 == r2


def test_prediction_with_shuffled_correspondences_is_robust():
    layout_a, layout_b, pred = two_views("L")
    rng = np.random.default_rng(1)
    corr = pred.correspondence.copy()
    bad = rng.random(corr.shape) < 0.4
    corr[bad] = rng.random(bad.sum())
    noisy = Prediction(pred.u, pred.ceiling_v, pred.floor_v, corr, pred.covisibility)
    result = register_prediction(layout_a, layout_b, noisy)
    rot_err, t_err = pose_error(result.a_from_b, GT)
    assert rot_err < 0.1 and t_err < 0.01


def test_degenerate_inputs_fail_with_reason():
    layout_a, layout_b, pred = two_views("convex")
    none_seen = Prediction(pred.u, pred.ceiling_v, pred.floor_v, pred.correspondence, np.zeros_like(pred.covisibility))
    result = register_prediction(layout_a, layout_b, none_seen)
    assert result.status == "failed" and "co-visible" in result.reason and result.a_from_b is None

    one = ransac_rigid(np.ones((1, 2)), np.ones((1, 2)))
    assert one.status == "failed" and "2 or more" in one.reason

    t = np.linspace(-2, 2, 50)
    line_b = np.stack([t, 0.5 * t + 1], -1)
    on_line = ransac_rigid(GT.apply(line_b), line_b)
    assert on_line.status == "failed" and "line" in on_line.reason

    nan = ransac_rigid(np.full((10, 2), np.nan), np.zeros((10, 2)))
    assert nan.status == "failed"

    random = np.random.default_rng(0)
    noise = ransac_rigid(random.uniform(-3, 3, (200, 2)), random.uniform(-3, 3, (200, 2)))
    assert noise.status == "failed" or noise.confidence < 0.2


def test_fit_rigid_exact():
    rng = np.random.default_rng(2)
    b = rng.normal(size=(5, 2))
    pose = fit_rigid(GT.apply(b), b)
    assert pose.rotation_deg == pytest.approx(GT.rotation_deg)
    np.testing.assert_allclose(pose.t, GT.t, atol=1e-12)


def test_sample_cyclic_wraps_around_the_seam():
    u = eq.column_centres(8)
    values = np.arange(8.0)
    assert sample_cyclic(values, u, np.array([u[3]]))[0] == pytest.approx(3.0)
    # Halfway between the last column and the first, across the seam.
    assert sample_cyclic(values, u, np.array([0.0]))[0] == pytest.approx(3.5)
    assert sample_cyclic(values, u, np.array([1.0 - 0.5 / 16]))[0] == pytest.approx(7 * 0.75 + 0.0 * 0.25)


def test_large_rotation_and_seam_crossing():
    gt = Pose(-170.0, (-0.8, 1.2))
    layout_a, layout_b, pred = two_views("convex", gt)
    result = register_prediction(layout_a, layout_b, pred)
    rot_err, t_err = pose_error(result.a_from_b, gt)
    assert rot_err < 0.01 and t_err < 1e-3
    assert math.isfinite(result.confidence)


def test_refine_pose_pulls_a_near_miss_onto_the_layouts():
    from gprcli.registration import RansacConfig, refine_pose

    layout_a, layout_b, pred = two_views("L")
    config = RansacConfig(refine_iterations=20)
    off = Pose(GT.rotation_deg - 3.0, (GT.translation[0] + 0.08, GT.translation[1] - 0.05))
    refined, changed = refine_pose(off, layout_a, layout_b, pred, config)
    assert changed
    rot_err, t_err = pose_error(refined, GT)
    assert rot_err < 0.1 and t_err < 0.01
    exact, _ = refine_pose(GT, layout_a, layout_b, pred, config)
    assert pose_error(exact, GT)[0] < 0.01 and pose_error(exact, GT)[1] < 1e-3
    assert refine_pose(off, layout_a, layout_b, pred, RansacConfig(refine_iterations=0)) == (off, False)


def test_refine_pose_never_raises_the_truncated_cost():
    """Gauss-Newton steps that overshoot (the nearest edges change under them) are not taken: on noisy
    boundaries the cost that the refinement lowers, sum of min(r^2, threshold^2), does not rise with more
    iterations, and no refined pose fits worse than its start. (Taking every step, the cost rose from one
    iteration count to the next on 7 of these 60 starts, and 10 iterations ended above the best of them on
    5.)"""
    import dataclasses

    from gprcli.registration import RansacConfig, outline_residuals, refine_pose

    layout_a, layout_b, pred = two_views("L")
    rng = np.random.default_rng(1)
    floors = pred.floor_v + rng.normal(0.0, 0.03, pred.floor_v.shape)
    layout_a, layout_b = (layout_from_boundaries(pred.ceiling_v[k], floors[k], pred.u) for k in range(2))
    pred = dataclasses.replace(pred, floor_v=floors)

    def cost(pose, config):
        r, _ = outline_residuals(pose.rotation_deg, pose.t, layout_a, layout_b, pred, config)
        return float(np.minimum(r * r, config.refine_threshold**2).sum())

    for _ in range(60):
        start = Pose(GT.rotation_deg + rng.uniform(-15, 15), tuple(GT.t + rng.uniform(-0.8, 0.8, 2)))
        costs = [cost(start, RansacConfig())]
        for n in range(1, 11):
            config = RansacConfig(refine_iterations=n)
            refined, changed = refine_pose(start, layout_a, layout_b, pred, config)
            costs.append(cost(refined, config))
            assert changed or refined == start
        assert all(b <= a + 1e-9 for a, b in zip(costs, costs[1:], strict=False)), costs


def test_nearest_on_polygon():
    from gprcli.registration import nearest_on_polygon

    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    foot, normal = nearest_on_polygon(np.array([[1.0, -0.5], [2.3, 1.5], [1.0, 1.9]]), square)
    np.testing.assert_allclose(foot, [[1.0, 0.0], [2.0, 1.5], [1.0, 2.0]], atol=1e-12)
    np.testing.assert_allclose(np.abs(normal), [[0.0, 1.0], [1.0, 0.0], [0.0, 1.0]], atol=1e-12)


def _brute_nearest(points, polygon):
    """Every point against every edge: the nearest point on the outline and its distance."""
    start = np.asarray(polygon, dtype=np.float64)
    edge = np.roll(start, -1, axis=0) - start
    t = np.clip(((points[:, None] - start[None]) * edge[None]).sum(-1) / (edge**2).sum(1), 0.0, 1.0)
    foot = start[None] + t[..., None] * edge[None]
    d = np.linalg.norm(points[:, None] - foot, axis=-1)
    return d.min(1)


@pytest.mark.parametrize("shape", ["room", "star", "clockwise", "off centre"])
def test_nearest_on_polygon_is_exact_for_outlines_about_the_camera_and_others(shape):
    from gprcli.registration import nearest_on_polygon

    rng = np.random.default_rng(7)
    for _ in range(20):
        k = int(rng.integers(4, 260))
        angle = np.sort(rng.random(k)) * 2.0 * math.pi
        if shape == "room":  # a rectangle about the camera, one vertex per column, as a view's outline
            angle = np.linspace(0.0, 2.0 * math.pi, k, endpoint=False) + rng.random()
            w, d = rng.uniform(1.0, 6.0, 2)
            radius = 1.0 / np.maximum(np.abs(np.sin(angle)) / w, np.abs(np.cos(angle)) / d)
        else:
            radius = 1.0 + 3.0 * rng.random(k)
        polygon = np.stack([radius * np.sin(angle), radius * np.cos(angle)], 1)
        if shape == "clockwise":
            polygon = polygon[::-1]
        if shape == "off centre":  # the origin outside: measured against every edge
            polygon = polygon + [7.0, -3.0]
        points = np.concatenate([rng.normal(size=(100, 2)) * 4.0, polygon[:10] * 1.2, polygon[:10],
                                 rng.normal(size=(10, 2)) * 40.0, [[0.0, 0.0]]])
        foot, normal = nearest_on_polygon(points, polygon)
        np.testing.assert_allclose(np.linalg.norm(points - foot, axis=1), _brute_nearest(points, polygon),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(normal, axis=1), 1.0)


def test_nearest_on_polygon_takes_the_first_edge_at_a_vertex():
    from gprcli.registration import nearest_on_polygon

    square = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    # (2, 2) is nearest to vertex 2, the end of edge 1 (x = 1) and the start of edge 2 (z = 1).
    foot, normal = nearest_on_polygon(np.array([[2.0, 2.0], [-2.0, -2.0]]), square)
    np.testing.assert_array_equal(foot, [[1.0, 1.0], [-1.0, -1.0]])
    np.testing.assert_allclose(normal, [[-1.0, 0.0], [0.0, 1.0]], atol=1e-15)  # edges 1 and 0, not 2 and 3


def test_distance_field_reads_the_distance_to_the_outline():
    from gprcli.registration.outline import DistanceField, distance_field

    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    field = DistanceField.of(square)
    points = np.array([[1.0, 1.0], [1.0, -0.5], [2.3, 1.5], [0.2, 1.9], [-2.0, -2.0], [12.0, 1.0]])
    exact = [1.0, 0.5, 0.3, 0.1, math.hypot(2.0, 2.0), 10.0]
    np.testing.assert_allclose(field(points), exact, atol=1.5 * field.cell)
    assert field(points.reshape(2, 3, 2)).shape == (2, 3)
    assert distance_field(square.copy()) is distance_field(square)  # one field per polygon in use
