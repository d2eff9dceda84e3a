"""SIFT registration: crop conventions, matching, the scale vote, and a rendered textured box room."""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np
import pytest

from gprcli.geometry import equirect as eq
from gprcli.geometry.polygon import horizon_depth
from gprcli.geometry.pose import Pose
from gprcli.geometry.upright import rotate_y
from gprcli.registration.sift import (
    Matches,
    SiftConfig,
    crop_basis,
    crop_geometry,
    crop_maps,
    crop_pixels_to_rays,
    direction_given_rotation,
    extract_features,
    match_descriptors,
    match_panoramas,
    register_sift,
    render_crop,
    robust_scale,
)

# Box room in A's frame: X, Y, Z ranges (camera height 1, floor at Y = -1).
BOX = np.array([[-2.2, 2.8], [-1.0, 1.7], [-1.8, 3.1]])
TEXELS_PER_UNIT = 160.0


@lru_cache(maxsize=1)
def _texture(seed: int = 0, size: int = 1024) -> np.ndarray:
    """Tileable RGB texture (size, size, 3) float32: random noise at several octaves plus a random-colour
    checker, sharp enough for SIFT."""
    rng = np.random.default_rng(seed)
    tex = np.zeros((size, size, 3), np.float32)
    for cells, weight in ((8, 0.6), (24, 0.8), (64, 0.6)):
        noise = rng.random((cells, cells, 3)).astype(np.float32)
        tiled = np.tile(noise, (3, 3, 1))  # tile, resize, crop the middle: seamless
        big = cv2.resize(tiled, (3 * size, 3 * size), interpolation=cv2.INTER_CUBIC)
        tex += weight * big[size:2 * size, size:2 * size]
    checker = rng.random((16, 16, 3)).astype(np.float32)
    tex += 0.5 * cv2.resize(checker, (size, size), interpolation=cv2.INTER_NEAREST)
    tex -= tex.min()
    return tex / tex.max()


def render_box(theta: float, t_xz: tuple[float, float], width: int = 1024, seed: int = 0) -> np.ndarray:
    """Equirect (width/2, width, 3) of the textured box from a camera at B = t in A's frame, yawed so that
    p_A = R_y(theta) p_B + t (the pose a_from_b of the rendered view)."""
    h = width // 2
    rows, cols = np.mgrid[0:h, 0:width]
    rays = rotate_y(eq.uv_to_ray(eq.column_to_u(cols, width), eq.row_to_v(rows, h)), theta)
    origin = np.array([t_xz[0], 0.0, t_xz[1]])
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(rays > 0, BOX[:, 1], BOX[:, 0])
        dist = np.where(np.abs(rays) > 1e-12, (bound - origin) / rays, np.inf)
    axis = dist.argmin(-1)
    hit = origin + dist.min(-1)[..., None] * rays
    # Face coordinates: the two coordinates other than the hit axis, offset per face so faces differ.
    face = axis * 2 + (rays[np.arange(h)[:, None], np.arange(width)[None], axis] > 0)
    a = np.where(axis == 0, hit[..., 2], hit[..., 0]) + 1.37 * face
    b = np.where(axis == 1, hit[..., 2], hit[..., 1]) + 2.11 * face
    tex = _texture(seed)
    return cv2.remap(tex, (a * TEXELS_PER_UNIT).astype(np.float32), (b * TEXELS_PER_UNIT).astype(np.float32),
                     cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)


def box_depth(pose_a_from_view: Pose, u: np.ndarray) -> np.ndarray:
    """Horizon depth of the box seen from a view whose a_from_view pose is given."""
    corners = np.array([[BOX[0, 0], BOX[2, 0]], [BOX[0, 1], BOX[2, 0]], [BOX[0, 1], BOX[2, 1]],
                        [BOX[0, 0], BOX[2, 1]]])
    return horizon_depth(pose_a_from_view.inverse().apply(corners), u)


GT = Pose(35.0, (0.9, 0.6))


@pytest.fixture(scope="module")
def pair():
    image_a = render_box(0.0, (0.0, 0.0))
    image_b = render_box(GT.rotation_rad, GT.translation)
    return image_a, image_b


def _direction_error_deg(t: np.ndarray, t_gt: np.ndarray) -> float:
    c = float(t @ t_gt / np.linalg.norm(t) / np.linalg.norm(t_gt))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def test_convention_crop_axes():
    basis = crop_basis(0.0, 0.0)
    np.testing.assert_allclose(basis, [[1, 0, 0], [0, 1, 0], [0, 0, 1]], atol=1e-12)  # right, up, forward
    size, focal = 101, 50.0
    centre = crop_pixels_to_rays(np.array(50.0), np.array(50.0), size, focal, crop_basis(math.pi / 2, 0.0))
    np.testing.assert_allclose(centre, [1.0, 0.0, 0.0], atol=1e-12)  # yaw 90: looks along +X (u = 0.75)
    rays = crop_pixels_to_rays(np.array([100.0, 50.0]), np.array([50.0, 0.0]), size, focal, basis)
    lon, lat = eq.ray_to_lonlat(rays)
    assert lon[0] > 0 and abs(lat[0]) < 1e-12  # right of centre: larger longitude (unmirrored)
    assert lat[1] > 0  # top row looks up
    down = crop_basis(0.0, math.radians(-55.0))
    assert down[2][1] < 0 and down[1][1] > 0  # looks down, its up still has +Y


def test_render_crop_samples_the_panorama():
    width = 512
    pano = np.zeros((width // 2, width), np.uint8)
    pano[:, 3 * width // 4 - 2:3 * width // 4 + 2] = 255  # a vertical line at u = 0.75 (+X)
    size, focal = 65, 40.0
    crop = render_crop(pano, size, focal, crop_basis(math.pi / 2, 0.0))
    column = crop[size // 2].argmax()
    assert abs(column - size // 2) <= 1  # the +X line is in the middle of the +X crop
    assert crop[:, size // 2].min() > 100  # and vertical


def test_crop_geometry_matches_panorama_resolution():
    size, focal, bases = crop_geometry(2048, SiftConfig())
    assert math.isclose(focal, 2048 / (2 * math.pi))
    assert size == round(2 * focal)  # 90 degrees
    assert len(bases) == 16


def test_the_crops_of_a_ring_share_one_mapping_moved_in_yaw():
    """The cached remap tables, one per ring moved by whole fractions of the width, are exactly each
    crop's own (:func:`crop_maps`), seam included."""
    from gprcli.registration.sift import _cached_crops

    config = SiftConfig()
    size, focal, crops = _cached_crops(1024, 512, config.crops, config.fov_deg)
    _, _, bases = crop_geometry(1024, config)
    assert len(crops) == len(bases) == 16
    for (basis, map_x, map_y), own in zip(crops, bases, strict=True):
        np.testing.assert_array_equal(basis, own)
        want_x, want_y = crop_maps(1024, 512, size, focal, own)
        np.testing.assert_array_equal(map_x, want_x)
        np.testing.assert_array_equal(map_y, want_y)


def test_match_descriptors_ratio_and_mutual():
    rng = np.random.default_rng(0)
    a = rng.random((50, 128)).astype(np.float32)
    perm = rng.permutation(50)
    b = a[perm] + rng.normal(scale=0.01, size=(50, 128)).astype(np.float32)
    ia, ib = match_descriptors(a, b)
    assert len(ia) == 50 and (perm[ib] == ia).all()
    # Two near-identical candidates in B: the ratio test rejects the match.
    b2 = np.concatenate([b, b[:1] + 1e-4])
    ia2, _ = match_descriptors(a, b2)
    assert perm[0] not in ia2
    empty = match_descriptors(a[:1], b)
    assert len(empty[0]) == 0


def _brute_force(a, b, ratio):
    """OpenCV's brute-force matcher: the reference for match_descriptors."""
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    knn = [m for m in matcher.knnMatch(a, b, k=2) if len(m) == 2]
    pairs = {(m[0].queryIdx, m[0].trainIdx) for m in knn if m[0].distance < ratio * m[1].distance}
    back = {m.queryIdx: m.trainIdx for m in matcher.match(b, a)}
    return {(i, j) for i, j in pairs if back[j] == i}


@pytest.mark.parametrize("block", [64, 1024])
def test_match_descriptors_finds_what_a_brute_force_matcher_finds(monkeypatch, block):
    import gprcli.registration.sift as sift

    monkeypatch.setattr(sift, "MATCH_BLOCK", block)  # one block, or several
    rng = np.random.default_rng(3)

    def rootsift(n):
        d = rng.random((n, 128)).astype(np.float32) ** 4
        return np.sqrt(d / d.sum(1, keepdims=True))

    a = rootsift(300)
    b = np.concatenate([a[:120] + rng.normal(scale=0.02, size=(120, 128)).astype(np.float32), rootsift(200)])
    # Near-twins, closer than the matrix product's rounding: the distances are computed directly there.
    a[200] = a[10] + 1e-5
    b[250] = b[30] + 1e-5
    for ratio in (0.8, 0.9, 0.95):
        ia, ib = match_descriptors(a, b, ratio)
        assert set(zip(ia.tolist(), ib.tolist(), strict=True)) == _brute_force(a, b, ratio)
    assert len(match_descriptors(a, b, 0.9)[0]) > 50


def test_robust_scale_finds_the_wall_mode():
    rng = np.random.default_rng(1)
    on_walls = 1.3 * np.exp(rng.normal(scale=0.01, size=60))
    in_front = 1.3 * np.exp(rng.uniform(0.1, 1.0, size=60))  # furniture: bounds above the scale
    through_doors = 1.3 * np.exp(-rng.uniform(0.1, 0.8, size=20))
    scale, support = robust_scale(np.concatenate([on_walls, in_front, through_doors]))
    assert abs(scale / 1.3 - 1) < 0.01 and support >= 50
    assert robust_scale(np.array([1.0, 2.0]))[0] is None


def test_register_sift_rendered_box(pair):
    image_a, image_b = pair
    u = eq.column_centres(256)
    depth_a, depth_b = box_depth(Pose.identity(), u), box_depth(GT, u)
    reg = register_sift(image_a, image_b, depth_a=depth_a, depth_b=depth_b, u_grid=u)
    assert reg.ok, reg.reason
    assert reg.method == "sift"
    pose = reg.a_from_b
    # Measured: 0.001 deg rotation, 0.08 deg direction, length within 0.1 %.
    assert abs(float(np.remainder(pose.rotation_deg - GT.rotation_deg + 180, 360) - 180)) < 0.5
    assert _direction_error_deg(pose.t, GT.t) < 1.0
    assert reg.extra["translation_scale_known"]
    assert abs(np.linalg.norm(pose.t) / np.linalg.norm(GT.t) - 1) < 0.02
    assert reg.inliers >= 50 and reg.correspondences >= reg.inliers and 0 < reg.confidence <= 1


def test_register_sift_without_depth_gives_unit_direction(pair):
    image_a, image_b = pair
    reg = register_sift(image_a, image_b, seed=3)
    assert reg.ok
    assert reg.extra["translation_scale_known"] is False
    assert math.isclose(np.linalg.norm(reg.a_from_b.t), 1.0)
    assert _direction_error_deg(reg.a_from_b.t, GT.t) < 3.0


def test_register_sift_is_deterministic(pair):
    image_a, image_b = pair
    small = SiftConfig(max_width=512)
    a = register_sift(image_a, image_b, config=small, seed=1)
    b = register_sift(image_a, image_b, config=small, seed=1)
    assert a == b


def test_register_sift_fails_cleanly_on_blank_and_bad_images():
    blank = np.full((256, 512, 3), 0.5, np.float32)
    reg = register_sift(blank, blank)
    assert reg.status == "failed" and reg.a_from_b is None and reg.method == "sift"
    assert "feature" in reg.reason
    bad = register_sift(np.zeros((100, 100, 3), np.float32), blank)
    assert bad.status == "failed" and "equirectangular" in bad.reason
    partial = register_sift(blank, blank, depth_a=np.ones(8))
    assert partial.status == "failed" and "together" in partial.reason
    mismatch = register_sift(blank, blank, depth_a=np.ones(8), depth_b=np.ones(8), u_grid=np.ones(9))
    assert mismatch.status == "failed" and "length" in mismatch.reason


def test_extract_features_bearings_are_unit_and_above_the_tripod(pair):
    feats, width = extract_features(pair[0], SiftConfig(max_width=512))
    assert width == 512 and len(feats) > 100
    np.testing.assert_allclose(np.linalg.norm(feats.bearings, axis=1), 1.0, atol=1e-9)
    assert feats.bearings[:, 1].min() > math.sin(math.radians(-70.0))


def _bearing_matches(pose: Pose, n: int = 40, outliers: int = 15, seed: int = 0) -> Matches:
    """Bearings of random points on the walls of BOX in A and in B (B at ``pose``), plus random pairs."""
    rng = np.random.default_rng(seed)
    points = np.stack([rng.uniform(*BOX[0], n), rng.uniform(*BOX[1], n), np.full(n, BOX[2, 1])], -1)
    in_b = rotate_y(points - np.array([pose.translation[0], 0.0, pose.translation[1]]), -pose.rotation_rad)
    fa = points / np.linalg.norm(points, axis=1, keepdims=True)
    fb = in_b / np.linalg.norm(in_b, axis=1, keepdims=True)
    junk = rng.normal(size=(2, outliers, 3))
    junk /= np.linalg.norm(junk, axis=-1, keepdims=True)
    return Matches(np.concatenate([fa, junk[0]]), np.concatenate([fb, junk[1]]), n + outliers, n + outliers, 1024)


def test_direction_given_rotation_recovers_the_direction_from_a_prior_ten_degrees_off():
    matches = _bearing_matches(GT)
    truth = math.degrees(math.atan2(GT.translation[0], GT.translation[1]))
    phi, inliers = direction_given_rotation(GT.rotation_deg, truth + 10.0, matches)
    assert phi == pytest.approx(truth, abs=0.05)  # the grid step
    assert 40 <= inliers < 55
    # too few matches, or none that fit, keep the prior
    assert direction_given_rotation(GT.rotation_deg, truth, _bearing_matches(GT, n=3, outliers=0))[0] is None
    assert direction_given_rotation(GT.rotation_deg, truth, _bearing_matches(GT, n=0, outliers=30))[0] is None


def test_register_sift_reuses_given_matches(pair):
    image_a, image_b = pair
    matches = match_panoramas(image_a, image_b)
    blank = np.zeros_like(image_a)  # unused when matches are given
    assert register_sift(blank, blank, matches=matches) == register_sift(image_a, image_b)
