"""Upright two-view solver: known poses from synthetic bearings, outliers, conventions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gprcli.errors import GeometryError
from gprcli.geometry.pose import Pose
from gprcli.geometry.upright import _score as msac_score
from gprcli.geometry.upright import (
    cheirality_ok,
    direction_from_angle,
    epipolar_errors,
    essential_matrix,
    ransac_upright,
    refine_upright,
    rotate_y,
    solve_two_point,
    translation_for_rotation,
    triangulate,
)


def _scene(theta: float, t_xz: tuple[float, float], m: int = 200, seed: int = 0):
    """Points in a room around camera A and their unit bearings in A and in B (p_A = R_y p_B + t)."""
    rng = np.random.default_rng(seed)
    lon = rng.uniform(-np.pi, np.pi, m)
    r = rng.uniform(1.5, 4.0, m)
    p_a = np.stack([r * np.sin(lon), rng.uniform(-1.0, 1.6, m), r * np.cos(lon)], -1)
    t = np.array([t_xz[0], 0.0, t_xz[1]])
    p_b = rotate_y(p_a - t, -theta)
    fa = p_a / np.linalg.norm(p_a, axis=1, keepdims=True)
    fb = p_b / np.linalg.norm(p_b, axis=1, keepdims=True)
    return p_a, p_b, fa, fb


def _angle_deg(a: float, b: float) -> float:
    return abs(math.degrees(math.remainder(a - b, 2 * math.pi)))


def test_convention_rotate_y_adds_longitude():
    p = np.array([0.0, 0.3, 1.0])  # longitude 0
    q = rotate_y(p, math.radians(90.0))
    np.testing.assert_allclose(q, [1.0, 0.3, 0.0], atol=1e-12)  # longitude 90 deg: +X
    # Same action as Pose on (X, Z).
    pose = Pose(37.0, (0.0, 0.0))
    np.testing.assert_allclose(rotate_y(np.array([0.4, 0.0, -1.2]), pose.rotation_rad)[[0, 2]],
                               pose.apply(np.array([0.4, -1.2])), atol=1e-12)


def test_convention_translation_is_b_centre_in_a():
    theta, t_xz = math.radians(-50.0), (1.2, -0.7)
    _, _, fa, fb = _scene(theta, t_xz)
    fit = ransac_upright(fa, fb, threshold=1e-4)
    pose = Pose(math.degrees(fit.theta), tuple(np.hypot(*t_xz) * direction_from_angle(fit.phi)[[0, 2]]))
    np.testing.assert_allclose(pose.apply(np.zeros(2)), t_xz, atol=1e-8)  # B's centre in A's frame
    assert math.isclose(fit.phi, math.atan2(t_xz[0], t_xz[1]), abs_tol=1e-9)  # its longitude


def test_essential_matrix_annihilates_true_matches():
    theta, t_xz = 0.9, (0.3, 1.1)
    _, _, fa, fb = _scene(theta, t_xz)
    e = essential_matrix(theta, math.atan2(*t_xz))
    assert np.abs(np.einsum("mi,ij,mj->m", fa, e, fb)).max() < 1e-12
    assert epipolar_errors(np.array([theta]), np.array([math.atan2(*t_xz)]), fa, fb).max() < 1e-12
    assert essential_matrix(np.zeros((4, 5)), np.zeros((4, 5))).shape == (4, 5, 3, 3)


def test_closed_form_errors_and_cheirality_match_the_essential_matrix():
    """epipolar_errors and RANSAC's scoring (closed form) against the matrix definitions: |f_A^T E f_B|
    over the shorter of E f_B and E^T f_A, and cheirality_ok, for random poses and bearings."""
    rng = np.random.default_rng(3)
    fa, fb = rng.normal(size=(300, 3)), rng.normal(size=(300, 3))
    fa /= np.linalg.norm(fa, axis=1, keepdims=True)
    fb /= np.linalg.norm(fb, axis=1, keepdims=True)
    theta, phi = rng.uniform(-np.pi, np.pi, 64), rng.uniform(-np.pi, np.pi, 64)
    e = essential_matrix(theta, phi)
    efb, eta = np.einsum("kij,mj->kmi", e, fb), np.einsum("kji,mj->kmi", e, fa)
    num = np.abs(np.einsum("kmi,mi->km", efb, fa))
    expected = num / np.minimum(np.linalg.norm(efb, axis=-1), np.linalg.norm(eta, axis=-1))
    np.testing.assert_allclose(epipolar_errors(theta, phi, fa, fb), expected, rtol=1e-9, atol=1e-12)
    threshold = 0.05
    cost, inliers = msac_score(theta, phi, fa, fb, threshold)
    front = cheirality_ok(theta[:, None], phi[:, None], fa[None], fb[None])
    np.testing.assert_array_equal(inliers, (expected < threshold) & front)
    np.testing.assert_allclose(cost, np.where(inliers, expected**2, threshold**2).sum(1), rtol=1e-9)
    assert 0 < inliers.sum() < inliers.size


def test_one_rotations_search_gives_what_every_rotation_apart_gives():
    """fit_in_front with one rotation for all directions (the bearing cue's search) computes f_A . g once:
    the same errors and cheirality, to the bit, as that rotation repeated, and as the matrix definitions."""
    from gprcli.geometry.upright import fit_in_front

    rng = np.random.default_rng(5)
    fa, fb = rng.normal(size=(200, 3)), rng.normal(size=(200, 3))
    fa /= np.linalg.norm(fa, axis=1, keepdims=True)
    fb /= np.linalg.norm(fb, axis=1, keepdims=True)
    phi = np.radians(np.arange(0.0, 360.0, 0.25))
    for theta in (0.3, -2.9):
        err, front = fit_in_front(theta, phi, fa, fb, min_parallax=0.0)
        err_k, front_k = fit_in_front(np.full(len(phi), theta), phi, fa, fb, min_parallax=0.0)
        np.testing.assert_array_equal(err, err_k)
        np.testing.assert_array_equal(front, front_k)
        lam_a, lam_b, det = triangulate(np.float64(theta), phi[:, None], fa[None], fb[None])
        np.testing.assert_array_equal(front, ((lam_a > 0) & (lam_b > 0)) | (det < 0.0))
        assert 0 < front.sum() < front.size


@pytest.mark.parametrize("theta_deg", [0.0, 33.0, -120.0, 179.0])
def test_two_point_solver_exact(theta_deg):
    theta, t_xz = math.radians(theta_deg), (-0.8, 0.5)
    _, _, fa, fb = _scene(theta, t_xz, m=40, seed=3)
    sa = np.stack([fa[0::2][:20], fa[1::2][:20]], 1)  # 20 samples of two matches
    sb = np.stack([fb[0::2][:20], fb[1::2][:20]], 1)
    th, valid = solve_two_point(sa, sb)
    assert th.shape == (20, 2) and valid.all()
    err = np.abs(np.angle(np.exp(1j * (th - theta)))).min(1)
    assert err.max() < 1e-9
    best = np.abs(np.angle(np.exp(1j * (th - theta)))).argmin(1)
    phi = translation_for_rotation(th, sa, sb)[np.arange(20), best]
    # Sign is left to cheirality: phi or phi + pi.
    sin_diff = np.abs(np.sin(phi - math.atan2(*t_xz)))
    assert sin_diff.max() < 1e-9


@pytest.mark.parametrize(
    ("theta_deg", "t_xz"), [(25.0, (1.0, 0.4)), (-140.0, (-0.3, -1.5)), (90.0, (0.0, 2.0))]
)
def test_ransac_recovers_exact_pose_from_noiseless_bearings(theta_deg, t_xz):
    theta = math.radians(theta_deg)
    _, _, fa, fb = _scene(theta, t_xz, seed=1)
    fit = ransac_upright(fa, fb, threshold=1e-4, seed=0)
    assert _angle_deg(fit.theta, theta) < 0.01
    assert _angle_deg(fit.phi, math.atan2(*t_xz)) < 0.01
    assert fit.inliers.all()


@pytest.mark.parametrize("outlier_fraction", [0.3, 0.5])
def test_ransac_with_outliers_and_noise(outlier_fraction):
    theta, t_xz = math.radians(-65.0), (0.9, -1.1)
    _, _, fa, fb = _scene(theta, t_xz, m=300, seed=2)
    rng = np.random.default_rng(5)
    noise = math.radians(0.1)
    fb = fb + rng.normal(scale=noise, size=fb.shape)
    n_out = int(outlier_fraction * len(fb))
    bad = rng.permutation(len(fb))[:n_out]
    fb[bad] = rng.normal(size=(n_out, 3))
    fb /= np.linalg.norm(fb, axis=1, keepdims=True)
    fit = ransac_upright(fa, fb, threshold=math.radians(0.5), seed=0)
    assert _angle_deg(fit.theta, theta) < 0.1
    assert _angle_deg(fit.phi, math.atan2(*t_xz)) < 0.5
    outlier = np.zeros(len(fb), bool)
    outlier[bad] = True
    assert fit.inliers[~outlier].mean() > 0.95
    assert fit.inliers[outlier].mean() < 0.1


def test_ransac_is_deterministic():
    _, _, fa, fb = _scene(0.4, (1.0, 1.0), seed=4)
    fb = fb.copy()
    fb[::3] = fb[::-3][: len(fb[::3])]  # shuffled outliers
    a = ransac_upright(fa, fb, threshold=1e-3, seed=7)
    b = ransac_upright(fa, fb, threshold=1e-3, seed=7)
    assert (a.theta, a.phi) == (b.theta, b.phi)
    np.testing.assert_array_equal(a.inliers, b.inliers)


def test_cheirality_picks_the_sign_of_t():
    theta, t_xz = 0.3, (0.5, 0.8)
    _, _, fa, fb = _scene(theta, t_xz)
    phi = math.atan2(*t_xz)
    assert cheirality_ok(theta, phi, fa, fb).all()
    assert not cheirality_ok(theta, phi + math.pi, fa, fb).any()


def test_triangulate_unit_baseline_distances():
    theta, t_xz = -0.7, (1.5, 0.0)
    p_a, p_b, fa, fb = _scene(theta, t_xz)
    lam_a, lam_b, det = triangulate(theta, math.atan2(*t_xz), fa, fb)
    length = np.hypot(*t_xz)
    np.testing.assert_allclose(lam_a * length, np.linalg.norm(p_a, axis=1), rtol=1e-6)
    np.testing.assert_allclose(lam_b * length, np.linalg.norm(p_b, axis=1), rtol=1e-6)
    assert (det >= 0).all()


def test_refine_converges_from_a_nearby_start():
    theta, t_xz = 1.1, (-1.0, 0.2)
    _, _, fa, fb = _scene(theta, t_xz)
    th, ph = refine_upright(theta + 0.03, math.atan2(*t_xz) - 0.05, fa, fb)
    assert _angle_deg(th, theta) < 1e-6 and _angle_deg(ph, math.atan2(*t_xz)) < 1e-6


def test_bad_input_raises_geometry_error():
    with pytest.raises(GeometryError):
        ransac_upright(np.zeros((1, 3)) + 1, np.zeros((1, 3)) + 1, threshold=1e-3)
    with pytest.raises(GeometryError):
        ransac_upright(np.ones((5, 2)), np.ones((5, 2)), threshold=1e-3)
    with pytest.raises(GeometryError):
        ransac_upright(np.ones((5, 3)), np.ones((4, 3)), threshold=1e-3)


def test_without_a_parallax_allowance_parallel_rays_are_never_in_front():
    # The same bearing in both views (a point at infinity, the same image twice) fixes no direction. Where
    # rounding puts f_A . g a hair above 1 (its det below 0), it must still not pass as in front.
    from gprcli.geometry.upright import fit_in_front

    rng = np.random.default_rng(0)
    f = rng.normal(size=(2000, 3))
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    assert ((f[:, 0] ** 2 + f[:, 2] ** 2) + f[:, 1] ** 2 > 1.0).any()  # such rays are among them
    err, front = fit_in_front(0.0, np.linspace(0.0, 6.0, 7), f, f, min_parallax=0.0)
    assert np.all(err < 1e-6) and not front.any()
    _, passing = fit_in_front(0.0, np.linspace(0.0, 6.0, 7), f, f)  # the default allowance lets them pass
    assert passing.all()
