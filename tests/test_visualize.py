"""Figures: shapes, content where it belongs, no chord across the seam, the plan unmirrored, PNG writing."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from gprcli.errors import InputError
from gprcli.estimate import PairEstimate
from gprcli.fusion import fuse
from gprcli.geometry import equirect as eq
from gprcli.geometry.polygon import horizon_depth
from gprcli.geometry.pose import Pose
from gprcli.layout import layout_from_boundaries
from gprcli.multiview import Reconstruction
from gprcli.registration import Registration
from gprcli.types import Prediction
from gprcli.visualize import (
    PREDICTION_COLOUR,
    PlanCamera,
    draw_boundaries,
    pair_figure,
    plan_panel,
    reconstruction_figure,
    sample_columns,
    write_png,
)
from tests.helpers import room

SAMPLE = Path(__file__).resolve().parents[2] / "shared" / "zind_sample" / "000"
RED = (255, 0, 0)


def _synthetic_pair(n: int = 128, pose: Pose = Pose(25.0, (0.8, 0.5)), height: float = 2.6):
    """Exact per-column targets of a convex room seen from A (origin) and B (``pose`` = a_from_b)."""
    poly_a = room("convex")
    poly_b = pose.inverse().apply(poly_a)
    u = eq.column_centres(n)
    ceil, floor, corr = [], [], []
    for own, other_from_own in ((poly_a, pose.inverse()), (poly_b, pose)):
        depth = horizon_depth(own, u)
        ceil.append(eq.depth_to_boundary_v(depth, height - 1.0, floor=False))
        floor.append(eq.depth_to_boundary_v(depth, 1.0, floor=True))
        corr.append(eq.points_to_depth(other_from_own.apply(eq.depth_to_points(depth, u)))[0])
    prediction = Prediction(u, np.stack(ceil), np.stack(floor), np.stack(corr), np.ones((2, n)))
    return prediction, pose


def _images(h: int = 128, seed: int = 0):
    rng = np.random.default_rng(seed)
    return [rng.integers(60, 120, size=(h, 2 * h, 3), dtype=np.uint8) for _ in range(2)]


def _painted(img: np.ndarray, colour=RED) -> np.ndarray:
    """(H, W) bool: pixels close to ``colour`` (anti-aliasing blends the edges)."""
    return np.abs(img.astype(int) - np.array(colour)).sum(-1) < 120


def _red(img: np.ndarray) -> np.ndarray:
    """(H, W) bool: red ink on a black image, anti-aliased edges included."""
    return (img[..., 0] > 40) & (img[..., 1] < 40) & (img[..., 2] < 40)


# --------------------------------------------------------------------------------------------------
# draw_boundaries
# --------------------------------------------------------------------------------------------------
def test_draw_boundaries_rows_for_known_v():
    h, w = 256, 512
    img = np.zeros((h, w, 3), np.uint8)
    u = eq.column_centres(64)
    draw_boundaries(img, (u, np.full(64, -0.5), np.full(64, 0.5)), color=RED, thickness=1)
    painted = _red(img)
    rows = np.flatnonzero(painted.any(1))
    expected = [eq.v_to_row(-0.5, h), eq.v_to_row(0.5, h)]  # 63.5 and 191.5
    assert all(min(abs(r - e) for e in expected) <= 1.0 for r in rows)
    assert painted.any(0).all()  # every column, the seam included, has both lines
    assert painted[60:68].any(0).all() and painted[188:196].any(0).all()


def test_draw_boundaries_from_prediction_view():
    prediction, _ = _synthetic_pair()
    h, w = 128, 256
    img = np.zeros((h, w, 3), np.uint8)
    draw_boundaries(img, prediction, view=1, color=RED, thickness=1)
    painted = _red(img)
    cols = np.arange(w)
    floor_rows = eq.v_to_row(np.interp(eq.column_to_u(cols, w), prediction.u, prediction.floor_v[1],
                                       period=1.0), h)
    near = np.abs(np.arange(h)[:, None] - floor_rows[None, :]) <= 2.5
    assert (painted & near).any(0).all()


def test_wrap_around_joins_across_the_seam_not_across_the_image():
    h, w = 128, 256
    img = np.zeros((h, w, 3), np.uint8)
    draw_boundaries(img, (np.array([0.99, 0.01]), np.array([-0.4, -0.4]), np.array([0.4, 0.4])), color=RED)
    painted = _red(img).any(0)
    assert painted[:2].all() and painted[-2:].all()  # the short way round, through the seam
    assert not painted[10:-10].any()  # no chord across the image


def test_wrap_around_unsorted_varying_boundary_has_no_chord():
    h, w = 128, 256
    img = np.zeros((h, w, 3), np.uint8)
    u = np.roll(eq.column_centres(96), 37)  # starts mid-image, crosses the seam in the middle of the array
    floor = 0.3 + 0.25 * np.cos(2 * np.pi * u)  # continuous across the seam
    draw_boundaries(img, (u, np.full(96, np.nan), floor), color=RED, thickness=1)
    painted = _red(img)
    rows = eq.v_to_row(0.3 + 0.25 * np.cos(2 * np.pi * eq.column_to_u(np.arange(w), w)), h)
    far = np.abs(np.arange(h)[:, None] - rows[None, :]) > 3
    assert painted.any(0).all()
    assert not (painted & far).any()


def test_draw_boundaries_rejects_float_image():
    with pytest.raises(InputError):
        draw_boundaries(np.zeros((8, 16, 3)), (np.array([0.5]), np.array([-0.5]), np.array([0.5])))


# --------------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------------
def test_pair_figure_shape_and_content():
    prediction, pose = _synthetic_pair()
    a, b = _images()
    layouts = [layout_from_boundaries(prediction.ceiling_v[k], prediction.floor_v[k], prediction.u)
               for k in (0, 1)]
    plan = fuse(layouts, [Pose.identity(), pose], ["a", "b"])
    fig = pair_figure(a, b, prediction, plan=plan, gt=prediction, columns=12)
    assert fig.dtype == np.uint8 and fig.ndim == 3 and fig.shape[2] == 3
    left_h = fig.shape[0]
    assert fig.shape[1] == 256 + left_h  # panoramas beside a square plan
    assert _painted(fig[:, :256], PREDICTION_COLOUR).sum() > 200  # boundaries drawn
    assert len(np.unique(fig.reshape(-1, 3), axis=0)) > 50
    plan_part = fig[:, 256:]
    assert (plan_part < 50).all(-1).sum() > 100  # the fused outline (black) is drawn on the plan


def test_pair_figure_without_plan_accepts_float_images():
    prediction, _ = _synthetic_pair()
    a, b = (x.astype(np.float32) / 255.0 for x in _images())
    fig = pair_figure(a, b, prediction, columns=4)
    assert fig.dtype == np.uint8 and fig.shape[1] > 256
    assert fig.std() > 10


def test_sample_columns_only_covisible():
    prediction, _ = _synthetic_pair(n=64)
    covis = np.zeros((2, 64))
    covis[0, 10:20] = 1.0
    p = Prediction(prediction.u, prediction.ceiling_v, prediction.floor_v, prediction.correspondence, covis)
    idx = sample_columns(p, 5)
    assert len(idx) == 5 and set(idx) <= set(range(10, 20)) and idx[0] == 10 and idx[-1] == 19
    assert len(sample_columns(p, 50)) == 10


def test_convention_plan_unmirrored():
    """+X is drawn to the right of the camera and +Z (the camera's forward, u = 0.5) above it."""
    size = 400
    cam = PlanCamera(np.zeros(2), 0.0, (0, 0, 255), "")
    img = plan_panel(size, cameras=[cam],
                     points=[(np.array([2.0, 0.0]), RED, True), (np.array([0.0, 2.0]), (0, 255, 0), True)])
    red = np.argwhere(_painted(img, RED))
    green = np.argwhere(_painted(img, (0, 255, 0)))
    blue = np.argwhere(_painted(img, (0, 0, 255)))
    cam_rc = blue.mean(0)
    assert red[:, 1].mean() > cam_rc[1] + 50 and abs(red[:, 0].mean() - cam_rc[0]) < 20  # +X: right
    assert green[:, 0].mean() < cam_rc[0] - 50 and abs(green[:, 1].mean() - cam_rc[1]) < 20  # +Z: up
    # The forward arrow (blue) reaches above the dot, not below.
    assert blue[:, 0].min() < cam_rc[0] - 10


def _reconstruction(register_second: bool = True):
    prediction, pose = _synthetic_pair()
    layouts = [layout_from_boundaries(prediction.ceiling_v[k], prediction.floor_v[k], prediction.u)
               for k in (0, 1)]
    reg = Registration("ok", pose, inliers=100, correspondences=128, confidence=0.9) if register_second else \
        Registration("failed", None, reason="test")
    estimates = {(0, 1): PairEstimate(layouts[0], layouts[1], prediction, reg)}
    poses = [Pose.identity(), pose if register_second else None]
    plan = fuse(layouts, poses, ["a.jpg", "b.jpg"]) if register_second else None
    return Reconstruction(plan, layouts, poses, [(0, 1, reg)] if register_second else [], estimates)


@pytest.mark.parametrize("registered", [True, False])
def test_reconstruction_figure(registered):
    rec = _reconstruction(registered)
    images = _images()
    fig = reconstruction_figure(images, rec, ["a.jpg", "b.jpg"])
    assert fig.dtype == np.uint8 and fig.ndim == 3
    left_h = 2 * 512 + 6
    assert fig.shape == (left_h, 1024 + left_h, 3)
    assert (fig[:, 1024:] < 50).all(-1).sum() > 50  # something drawn on the plan panel
    with pytest.raises(InputError):
        reconstruction_figure(images, rec, ["only one"])


# --------------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------------
def test_write_png_round_trip(tmp_path):
    img = np.zeros((10, 20, 3), np.uint8)
    img[..., 0] = 200  # red in RGB
    out = write_png(tmp_path / "x.png", img)
    back = cv2.imread(str(out))
    assert back.shape == (10, 20, 3) and back[0, 0].tolist() == [0, 0, 200]  # BGR on disk
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.png"]


def test_write_png_errors_leave_nothing(tmp_path):
    with pytest.raises(InputError):
        write_png(tmp_path / "x.png", np.zeros((10, 20, 3)))
    with pytest.raises(InputError):
        write_png(tmp_path / "x.unknownformat", np.zeros((10, 20, 3), np.uint8))
    assert list(tmp_path.iterdir()) == []


def test_inspect_pair_writes_png(tmp_path):
    image_a = SAMPLE / "panos" / "floor_01_partial_room_01_pano_14.jpg"
    if not image_a.is_file():
        pytest.skip("ZInD sample tour with images not available")
    from gprcli.data.zind import find_pairs, load_tour
    from gprcli.visualize import inspect_pair

    pairs = [p for p in find_pairs(load_tour(SAMPLE)) if p.key == "000/floor_01/pano_14--pano_15"]
    assert len(pairs) == 1
    out = inspect_pair(pairs[0], tmp_path / "pair.png", columns=64)
    back = cv2.imread(str(out))
    assert back is not None and back.shape[1] > 1024 and back.shape[0] > 1024
    assert back.std() > 20
    assert math.isfinite(float(back.mean()))


def test_layout_figure_draws_the_plans_walls_back_on_the_panorama():
    from gprcli.export.svg import VIEW_COLOURS
    from gprcli.fusion import FloorPlan
    from gprcli.visualize import layout_figure

    square = np.array([(-2.0, -2.0), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0)])
    plan = FloorPlan(square, 1.8, [Pose.identity()], [square], ["a_very_long_panorama_file_name.jpg"])
    fig = layout_figure(np.full((256, 512, 3), 128, np.uint8), plan, width=1024)
    assert fig.dtype == np.uint8 and fig.shape[1] == 1024 and fig.shape[0] > 512 + 300  # panorama over plan
    blue = _painted(fig[:512], VIEW_COLOURS[0])
    # Looking along +Z (u = 0.5, column 512) the wall is 2 camera heights away: the floor line is at the
    # row of depth 2 below the horizon, the ceiling line at height 0.8 above it.
    floor_row = eq.v_to_row(eq.depth_to_boundary_v(2.0, 1.0, floor=True), 512)
    ceiling_row = eq.v_to_row(eq.depth_to_boundary_v(2.0, 0.8, floor=False), 512)
    rows = np.flatnonzero(blue[:, 510:515].any(axis=1))
    assert np.abs(rows - floor_row).min() <= 2 and np.abs(rows - ceiling_row).min() <= 2
    assert not blue[int(floor_row) + 10:int(floor_row) + 60, 512].any()  # nothing else below the line
    with pytest.raises(InputError):
        layout_figure(np.zeros((8, 8)), plan)
