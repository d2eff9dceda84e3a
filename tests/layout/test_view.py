import numpy as np
import pytest

from gprcli.errors import GeometryError, InputError
from gprcli.geometry import equirect as eq
from gprcli.geometry.polygon import iou
from gprcli.layout import LayoutConfig, layout_from_boundaries
from gprcli.layout.polygon import dominant_direction
from tests.helpers import boundaries, room, visible_polygon


@pytest.mark.parametrize("name", ["convex", "L", "T", "U"])
@pytest.mark.parametrize("degrees", [0.0, 17.0, 33.3, 71.0, -128.0])
@pytest.mark.parametrize("mode", ["walls", "manhattan", "raw"])
def test_polygon_round_trip_through_256_columns(name, degrees, mode):
    polygon = room(name, degrees)
    u, ceiling_v, floor_v = boundaries(polygon, height=1.7)
    layout = layout_from_boundaries(ceiling_v, floor_v, u, LayoutConfig(polygon=mode))
    assert layout.height == pytest.approx(1.7, rel=1e-9)
    if name != "U":
        assert iou(layout.polygon, polygon) >= 0.99
    elif mode != "manhattan":
        # Parts of the U's arms are hidden from the camera: compare with what the camera sees.
        assert iou(layout.polygon, visible_polygon(polygon)) >= 0.99
    else:
        # A Manhattan fit squares off the occlusion edges, which are not walls.
        assert iou(layout.polygon, visible_polygon(polygon)) >= 0.95


def test_manhattan_gives_few_perpendicular_corners():
    polygon = room("L", 23.0)
    u, cv, fv = boundaries(polygon, 1.6)
    layout = layout_from_boundaries(cv, fv, u, LayoutConfig(polygon="manhattan"))
    assert len(layout.polygon) == 6
    edges = np.roll(layout.polygon, -1, 0) - layout.polygon
    e = edges / np.linalg.norm(edges, axis=1, keepdims=True)
    np.testing.assert_allclose(np.abs((e * np.roll(e, -1, 0)).sum(1)), 0.0, atol=1e-9)


def test_the_default_polygon_is_the_wall_fit():
    assert LayoutConfig().polygon == "walls"
    rng = np.random.default_rng(1)
    polygon = room("L", 23.0)
    u, cv, fv = boundaries(polygon, 1.6)
    fv = fv + rng.normal(0, 0.003, fv.shape)  # about 0.8 pixel of a 512-row panorama
    layout = layout_from_boundaries(cv, fv, u, direction=np.radians(-23.0))
    assert layout.walls is not None
    np.testing.assert_array_equal(layout.polygon, layout.walls.polygon)
    assert len(layout.polygon) == 6 and len(layout.raw_polygon) > 50
    assert all(w.snapped for w in layout.walls.walls)
    assert iou(layout.polygon, polygon) > 0.97
    raw = layout_from_boundaries(cv, fv, u, LayoutConfig(polygon="raw"))
    assert raw.walls is None
    np.testing.assert_array_equal(raw.polygon, raw.raw_polygon)


def test_unknown_polygon_mode_raises():
    with pytest.raises(InputError):
        LayoutConfig(polygon="curvy")
    assert LayoutConfig(polygon="raw").uses_wall_direction is False
    assert LayoutConfig().uses_wall_direction and LayoutConfig(polygon="manhattan").uses_wall_direction


def test_dominant_direction_recovers_rotation():
    for degrees in [0.0, 12.0, 40.0, -30.0]:
        p = room("T", degrees)
        d = np.degrees(dominant_direction(p))
        # Walls run along x, so the dominant direction equals -degrees modulo 90 (R_y turns (X, Z)).
        assert ((d + degrees + 45) % 90 - 45) == pytest.approx(0.0, abs=1e-6)


def test_noisy_boundaries_still_give_the_room():
    rng = np.random.default_rng(0)
    polygon = room("L", 8.0)
    u, cv, fv = boundaries(polygon, 1.6)
    cv = cv + rng.normal(0, 0.004, cv.shape)
    fv = fv + rng.normal(0, 0.004, fv.shape)
    layout = layout_from_boundaries(cv, fv, u)
    assert iou(layout.polygon, polygon) > 0.95
    assert layout.height == pytest.approx(1.6, rel=0.03)


def test_bad_boundaries_raise():
    with pytest.raises(GeometryError):
        layout_from_boundaries(np.zeros(3), np.zeros(3))
    with pytest.raises(GeometryError):
        layout_from_boundaries(np.full(16, np.nan), np.full(16, 0.3))
    with pytest.raises(GeometryError):
        layout_from_boundaries(np.full(16, -0.3), np.full(8, 0.3))


def test_layout_points_lie_on_boundaries():
    polygon = room("convex")
    u, cv, fv = boundaries(polygon, 1.6, n=64)
    layout = layout_from_boundaries(cv, fv, u)
    uu, d = eq.points_to_depth(layout.points)
    np.testing.assert_allclose(uu, u, atol=1e-12)
    np.testing.assert_allclose(d, layout.depth, atol=1e-12)
