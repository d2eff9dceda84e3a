import math

import cv2
import numpy as np
import pytest

from gprcli.geometry import equirect as eq
from gprcli.layout.manhattan import ManhattanFrame, manhattan_frame


def box_panorama(yaw_deg: float, camera=(0.7, -0.4), half=(2.5, 1.8), width=1024, rug=None, greys=None) -> np.ndarray:
    """An upright panorama (RGB float) of a box room whose walls run along longitude ``yaw_deg`` and
    ``yaw_deg + 90``; each wall, the floor and the ceiling a different grey. Rendered at twice the size
    and area-averaged, so the edges are antialiased. ``rug``: (a0, a1, b0, b1), a rectangle of the floor
    in room coordinates (along the two wall axes, the room's centre at 0), white. ``greys``: the six
    surfaces' greys (the walls at +a, -a, +b, -b, the floor, the ceiling) in place of the defaults."""
    big = 2 * width
    cols, rows = np.meshgrid(np.arange(big), np.arange(big // 2))
    ray = eq.uv_to_ray(eq.column_to_u(cols, big), eq.row_to_v(rows, big // 2))
    psi = math.radians(yaw_deg)
    axes = [np.array([math.sin(psi), 0.0, math.cos(psi)]), np.array([math.cos(psi), 0.0, -math.sin(psi)])]
    hits = []  # distance along the ray to each of the six planes (inf if behind)
    for axis, c, h in zip(axes, camera, half, strict=True):
        a = ray @ axis
        with np.errstate(divide="ignore"):
            hits.append(np.where(a > 0, (h - c) / a, np.inf))
            hits.append(np.where(a < 0, (-h - c) / a, np.inf))
    with np.errstate(divide="ignore"):
        hits.append(np.where(ray[..., 1] < 0, -1.0 / ray[..., 1], np.inf))  # floor, camera height 1
        hits.append(np.where(ray[..., 1] > 0, 1.6 / ray[..., 1], np.inf))  # ceiling
    surface = np.argmin(np.stack(hits), axis=0)
    grey = np.array(greys or [0.80, 0.55, 0.70, 0.45, 0.25, 0.95], np.float32)[surface]
    if rug is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            floor_point = ray * (-1.0 / ray[..., 1])[..., None]
        a, b = (floor_point @ axis + c for axis, c in zip(axes, camera, strict=True))
        on_rug = (surface == 4) & (a > rug[0]) & (a < rug[1]) & (b > rug[2]) & (b < rug[3])
        grey = np.where(on_rug, np.float32(1.0), grey)
    grey = cv2.resize(grey, (width, width // 2), interpolation=cv2.INTER_AREA)
    return np.repeat(grey[..., None], 3, axis=-1)


@pytest.mark.parametrize("yaw", [0.0, 17.5, 62.3, 89.4])
def test_wall_direction_of_a_rendered_box_room(yaw):
    frame = manhattan_frame(box_panorama(yaw))
    assert abs((frame.yaw_deg - yaw + 45.0) % 90.0 - 45.0) < 0.2
    assert 0.0 <= frame.yaw_deg < 90.0
    assert frame.strength > 3.0


def test_rolling_the_image_turns_the_wall_direction_with_it():
    image = box_panorama(20.0)
    beta = 360.0 * 88 / 1024  # 88 columns: rolling right by beta adds beta to every longitude (DESIGN 1)
    before, after = manhattan_frame(image), manhattan_frame(eq.roll_image(image, math.radians(beta)))
    assert abs((after.yaw_deg - before.yaw_deg - beta + 45.0) % 90.0 - 45.0) < 0.2


def test_a_blank_image_has_no_dominant_direction():
    frame = manhattan_frame(np.full((256, 512, 3), 0.5, np.float32))
    assert frame.strength == 1.0


def test_plan_direction_is_the_wall_direction_in_plan_coordinates():
    for yaw in (0.0, 30.0, 71.5):
        wall = (math.sin(math.radians(yaw)), math.cos(math.radians(yaw)))  # (X, Z) of longitude yaw
        plan_angle = math.atan2(wall[1], wall[0])
        got = ManhattanFrame(yaw, 3.0).plan_direction
        assert abs((math.degrees(got - plan_angle) + 45.0) % 90.0 - 45.0) < 1e-9
        assert 0.0 <= got < math.pi / 2


def test_a_manhattan_layout_along_the_measured_direction_is_the_room():
    from gprcli.geometry.polygon import iou
    from gprcli.layout import LayoutConfig, layout_from_boundaries
    from tests.helpers import boundaries, room

    polygon = room("L", degrees=23.0)  # walls at longitude 23 deg and 113 deg
    u, ceiling_v, floor_v = boundaries(polygon, 1.7)
    direction = ManhattanFrame(23.0, 3.0).plan_direction
    layout = layout_from_boundaries(ceiling_v, floor_v, u, LayoutConfig(polygon="manhattan"), direction)
    assert iou(layout.polygon, polygon) > 0.99
    edges = np.diff(np.vstack([layout.polygon, layout.polygon[:1]]), axis=0)
    angles = np.degrees(np.arctan2(edges[:, 1], edges[:, 0]) - direction)
    np.testing.assert_allclose((angles + 45.0) % 90.0 - 45.0, 0.0, atol=1e-6)
