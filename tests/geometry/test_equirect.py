import math

import numpy as np
import pytest
import torch

from gprcli.geometry import equirect as eq


def test_convention_pixel_centres():
    w, h = 1024, 512
    assert eq.column_to_u(0, w) == pytest.approx(0.5 / w)
    assert eq.column_to_u(w - 1, w) == pytest.approx(1 - 0.5 / w)
    assert eq.row_to_v(0, h) == pytest.approx(-1 + 1 / h)
    assert eq.row_to_v(h - 1, h) == pytest.approx(1 - 1 / h)
    c = np.array([0.0, 3.7, 1023.0])
    np.testing.assert_allclose(eq.u_to_column(eq.column_to_u(c, w), w), c)
    r = np.array([0.0, 100.2, 511.0])
    np.testing.assert_allclose(eq.v_to_row(eq.row_to_v(r, h), h), r)


def test_convention_view_directions():
    # u = 0.5 looks along +Z, u = 0.75 along +X, the seam along -Z, the top row up.
    np.testing.assert_allclose(eq.uv_to_ray(0.5, 0.0), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(eq.uv_to_ray(0.75, 0.0), [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(eq.uv_to_ray(0.0, 0.0), [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(eq.uv_to_ray(0.25, 0.0), [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(eq.uv_to_ray(0.3, -1.0), [0, 1, 0], atol=1e-12)
    assert eq.v_to_lat(-1.0) == pytest.approx(math.pi / 2)


def test_ray_round_trip_numpy_and_torch():
    rng = np.random.default_rng(0)
    u = rng.uniform(0, 1, 1000)
    v = rng.uniform(-0.99, 0.99, 1000)
    uu, vv = eq.ray_to_uv(eq.uv_to_ray(u, v) * 3.7)
    np.testing.assert_allclose(uu, u, atol=1e-12)
    np.testing.assert_allclose(vv, v, atol=1e-12)
    ut, vt = eq.ray_to_uv(eq.uv_to_ray(torch.tensor(u), torch.tensor(v)))
    assert isinstance(ut, torch.Tensor)
    np.testing.assert_allclose(ut.numpy(), u, atol=1e-9)
    np.testing.assert_allclose(vt.numpy(), v, atol=1e-9)


def test_convention_floor_boundary_depth():
    # A floor point 2 camera heights away is seen 26.57 deg below the horizon; v > 0 below.
    v = eq.depth_to_boundary_v(2.0, 1.0, floor=True)
    assert v > 0
    assert eq.v_to_lat(v) == pytest.approx(-math.atan(0.5))
    assert eq.boundary_v_to_depth(v, 1.0) == pytest.approx(2.0)
    vc = eq.depth_to_boundary_v(2.0, 0.6, floor=False)
    assert vc < 0
    assert eq.boundary_v_to_depth(vc, 0.6) == pytest.approx(2.0)


def test_boundary_depth_batch_shapes_and_torch_gradient():
    v = torch.full((3, 2, 16), 0.3, requires_grad=True)
    d = eq.boundary_v_to_depth(v, 1.0)
    assert d.shape == (3, 2, 16)
    d.sum().backward()
    assert torch.isfinite(v.grad).all() and (v.grad != 0).all()
    # At the horizon the depth is large but finite.
    assert np.isfinite(eq.boundary_v_to_depth(0.0, 1.0))


def test_depth_points_round_trip():
    u = eq.column_centres(64)
    d = np.linspace(0.5, 5, 64)
    p = eq.depth_to_points(d, u)
    uu, dd = eq.points_to_depth(p)
    np.testing.assert_allclose(uu, u, atol=1e-12)
    np.testing.assert_allclose(dd, d, atol=1e-12)
    # u = 0.75 is +X.
    np.testing.assert_allclose(eq.depth_to_points(2.0, 0.75), [2.0, 0.0], atol=1e-12)


def test_convention_ceiling_height_from_boundaries():
    u = eq.column_centres(256)
    depth = 1.5 + np.abs(np.sin(3 * u))
    h = 1.63
    cv = eq.depth_to_boundary_v(depth, h - 1, floor=False)
    fv = eq.depth_to_boundary_v(depth, 1.0)
    assert eq.ceiling_height_from_boundaries(cv, fv) == pytest.approx(h, rel=1e-12)
    ht = eq.ceiling_height_from_boundaries(torch.tensor(np.stack([cv, cv])), torch.tensor(np.stack([fv, fv])))
    np.testing.assert_allclose(ht.numpy(), [h, h], rtol=1e-9)


def test_convention_yaw_adds_longitude_and_shifts_right():
    beta = math.radians(30)
    p = eq.depth_to_points(1.0, 0.5)  # straight ahead (+Z)
    q = eq.rotate_xz(p, beta)
    u, _ = eq.points_to_depth(q)
    assert u == pytest.approx(0.5 + 30 / 360)
    np.testing.assert_allclose(eq.yaw_matrix(beta) @ p, q, atol=1e-12)
    assert eq.yaw_to_columns(beta, 1200) == pytest.approx(100)
    # Rolling the image by beta moves content seen at u to u + beta / 2pi.
    img = np.zeros((600, 1200))
    img[:, 600] = 1
    rolled = eq.roll_image(img, beta)
    assert rolled[0, 700] == 1
    with pytest.raises(ValueError):
        eq.roll_image(img, math.radians(0.1))


def test_rotate_xz_torch_matches_numpy():
    p = np.random.default_rng(1).normal(size=(10, 2))
    np.testing.assert_allclose(eq.rotate_xz(torch.tensor(p), 0.7).numpy(), eq.rotate_xz(p, 0.7), atol=1e-12)


def test_convention_handedness_of_exports():
    # Right-handed Y-up files get (X, Y, -Z); plans in math orientation are (X, Z) as is.
    np.testing.assert_allclose(eq.to_right_handed([[1.0, 2.0, 3.0]]), [[1.0, 2.0, -3.0]])
    np.testing.assert_allclose(eq.plan_xy([[1.0, 3.0]]), [[1.0, 3.0]])


def test_cyclic_u_difference():
    assert eq.cyclic_u_difference(0.02, 0.98) == pytest.approx(0.04)
    assert eq.cyclic_u_difference(0.98, 0.02) == pytest.approx(-0.04)
