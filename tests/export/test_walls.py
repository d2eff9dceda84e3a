"""Walls as the exports draw them (gprcli/export/walls.py), read back from the files a user opens.

SVG length labels (xml.etree), DXF DIMENSIONs (ezdxf), the PNG's labels, and camera numbers with their
legend at many views. Rooms with known corners: the L of test_exports (right angles, one reflex corner),
a room with one diagonal wall and a regular pentagon (no right angle at all).
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import ezdxf
import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from gprcli.errors import InputError
from gprcli.export import plan_image, write_dxf, write_svg
from gprcli.export import png as png_module
from gprcli.export.svg import CHAR_WIDTH, place_labels, plan_sheet, short_name
from gprcli.export.walls import format_length, plan_walls, reading_angle_deg, wall_footprints
from gprcli.fusion import FloorPlan
from gprcli.geometry.pose import Pose
from tests.export.test_exports import L_SHAPE, SVG_NS, l_plan, rotated_plan

# Counter-clockwise in (X, Z), camera heights. The diagonal joins (2, 0.5) and (0.5, 2).
DIAGONAL = np.array([(-2.0, -1.5), (2.0, -1.5), (2.0, 0.5), (0.5, 2.0), (-2.0, 2.0)])
DIAGONAL_LENGTHS = np.array([4.0, 2.0, 1.5 * math.sqrt(2.0), 2.5, 3.5])
DIAGONAL_ANGLES = np.array([0.0, 90.0, 135.0, 180.0, -90.0])  # wall directions, CCW from +X in (X, Z)
PENTAGON = 2.0 * np.stack([np.cos(np.radians(90 + 72 * np.arange(5))), np.sin(np.radians(90 + 72 * np.arange(5)))], 1)


def room_plan(polygon: np.ndarray, camera_height_m: float = 1.5, views: int = 1) -> FloorPlan:
    poses = [Pose.identity()] + [Pose(37.0 * k, (0.3 * k, -0.2 * k)) for k in range(1, views)]
    return FloorPlan(np.asarray(polygon, dtype=np.float64), 1.7, poses, [],
                     [f"view_{k}.jpg" for k in range(views)], camera_height_m=camera_height_m)


ROOMS = {
    "l": l_plan,
    "rotated-cw": rotated_plan,
    "diagonal": lambda: room_plan(DIAGONAL),
    "pentagon": lambda: room_plan(PENTAGON, 1.6, views=2),
}


def expected_walls(plan: FloorPlan) -> tuple[np.ndarray, np.ndarray]:
    """(starts (K, 2), ends (K, 2)) in metres of the plan's ring made counter-clockwise."""
    p = np.asarray(plan.polygon, dtype=np.float64) * plan.camera_height_m
    x, z = p[:, 0], p[:, 1]
    if np.sum(x * np.roll(z, -1) - np.roll(x, -1) * z) < 0:
        p = p[::-1]
    return p, np.roll(p, -1, axis=0)


# --------------------------------------------------------------------------------------------------
# The walls
# --------------------------------------------------------------------------------------------------
def test_walls_of_a_room_with_a_diagonal_wall():
    walls = plan_walls(room_plan(DIAGONAL, camera_height_m=1.5))
    assert len(walls) == 5
    np.testing.assert_allclose(walls.length, DIAGONAL_LENGTHS * 1.5)
    np.testing.assert_allclose(walls.angle_deg, DIAGONAL_ANGLES, atol=1e-9)
    np.testing.assert_allclose(walls.start, DIAGONAL * 1.5)
    room = Polygon(DIAGONAL * 1.5)
    for mid, n in zip(walls.midpoint, walls.normal, strict=True):
        assert not room.contains(Point(mid + 0.01 * n)) and room.contains(Point(mid - 0.01 * n))


def test_convention_walls_outward_normal_is_the_direction_turned_clockwise():
    """Counter-clockwise ring in (X, Z): the room is on the left, outside is (dZ, -dX)."""
    walls = plan_walls(room_plan(L_SHAPE, camera_height_m=1.0))
    np.testing.assert_allclose(walls.normal[0], [0.0, -1.0])  # the wall along -Z: outside is further -Z
    np.testing.assert_allclose(walls.normal[1], [1.0, 0.0])  # the wall at X = 2 going +Z: outside is +X


def test_walls_of_a_clockwise_ring_with_a_repeated_vertex():
    ring = np.vstack([DIAGONAL[:3], DIAGONAL[2:3], DIAGONAL[3:]])[::-1]
    walls = plan_walls(room_plan(ring, camera_height_m=1.0))
    assert len(walls) == 5 and sorted(walls.length) == pytest.approx(sorted(DIAGONAL_LENGTHS))
    assert (walls.length > 0).all()


def test_reading_angle_is_never_upside_down():
    d = np.array([(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1), (-1, 1), (1, -1)], dtype=float)
    np.testing.assert_allclose(reading_angle_deg(d), [0, 0, -90, -90, 45, 45, -45, -45])


@pytest.mark.parametrize("name", ROOMS)
def test_wall_footprints_close_round_the_room(name):
    plan = ROOMS[name]()
    walls = plan_walls(plan)
    t = 0.12
    feet = [Polygon(q) for q in wall_footprints(walls, t)]
    room = Polygon(expected_walls(plan)[0])
    assert all(f.is_valid and f.area > 0 for f in feet)
    assert all(f.intersection(room).area < 1e-9 for f in feet)  # outside the room line
    union = unary_union(feet)
    assert union.area == pytest.approx(sum(f.area for f in feet))  # no overlaps
    ring = room.buffer(t, join_style="mitre", mitre_limit=10.0).difference(room)
    assert union.symmetric_difference(ring).area < 1e-9  # mitred corners, no gaps
    for f, a, b in zip(feet, walls.start, walls.end, strict=True):  # each holds its wall's room line
        assert f.exterior.distance(Point(a)) < 1e-9 and f.exterior.distance(Point(b)) < 1e-9
    with pytest.raises(InputError, match="thickness"):
        wall_footprints(walls, 0.0)


def test_format_length_and_short_name():
    assert format_length(3.4249) == "3.42 m" and format_length(4.0) == "4.00 m"
    name = "floor_01_partial_room_01_pano_14.jpg"
    assert short_name(name, 100) == name
    cut = short_name(name, 24)
    assert len(cut) == 24 and "..." in cut and cut.endswith("pano_14.jpg") and cut.startswith("floor")


# --------------------------------------------------------------------------------------------------
# SVG: one length label per wall
# --------------------------------------------------------------------------------------------------
_ROTATE = re.compile(r"rotate\((-?[\d.]+) (-?[\d.]+) (-?[\d.]+)\)")


@pytest.mark.parametrize("name", ROOMS)
def test_svg_labels_every_wall_with_its_length_along_it_outside(tmp_path, name):
    plan = ROOMS[name]()
    root = ET.parse(write_svg(plan, tmp_path / "plan.svg")).getroot()
    labels = [t for t in root.iter(f"{SVG_NS}text") if t.get("class") == "wall-length"]
    starts, ends = expected_walls(plan)
    assert len(labels) == len(starts)
    room = Polygon(starts)
    x0, y0, w, h = map(float, root.get("viewBox").split())
    font = plan_sheet(plan).font
    for i, (label, a, b) in enumerate(zip(labels, starts, ends, strict=True)):
        assert label.get("id") == f"wall-length-{i}"
        value = re.fullmatch(r"(\d+\.\d\d) m", label.text)
        assert value and float(value.group(1)) == pytest.approx(np.linalg.norm(b - a), abs=0.005 + 1e-9)
        angle, rx, ry = map(float, _ROTATE.fullmatch(label.get("transform")).groups())
        x, y = float(label.get("x")), float(label.get("y"))
        assert (rx, ry) == pytest.approx((x, y))  # rotated about its own anchor
        d_sheet = (b - a) * [1.0, -1.0]
        wall_angle = math.degrees(math.atan2(d_sheet[1], d_sheet[0]))
        assert ((angle - wall_angle + 90) % 180 - 90) == pytest.approx(0.0, abs=1e-3)  # along the wall
        assert -90 <= angle < 90  # reads left to right, or upwards
        anchor = Point(x, -y)  # back to (X, Z) metres
        assert not room.contains(anchor)
        distances = [LineString([p, q]).distance(anchor) for p, q in zip(starts, ends, strict=True)]
        assert int(np.argmin(distances)) == i and distances[i] < 1.5 * font  # beside its own wall
        assert x0 < x < x0 + w and y0 < y < y0 + h


def test_svg_shrinks_the_label_of_a_short_wall(tmp_path):
    jog = np.array([(-2.0, -2.0), (2.0, -2.0), (2.0, 0.0), (2.05, 0.0), (2.05, 2.0), (-2.0, 2.0)])
    root = ET.parse(write_svg(room_plan(jog, 1.0), tmp_path / "p.svg")).getroot()
    sizes = {t.text: float(t.get("font-size")) for t in root.iter(f"{SVG_NS}text") if t.get("class") == "wall-length"}
    assert sizes["0.05 m"] < sizes["4.00 m"]


# --------------------------------------------------------------------------------------------------
# DXF: one DIMENSION per wall
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ROOMS)
def test_dxf_dimension_per_wall_measures_it_outside_the_room(tmp_path, name):
    plan = ROOMS[name]()
    doc = ezdxf.readfile(write_dxf(plan, tmp_path / "plan.dxf"))
    auditor = doc.audit()
    assert not auditor.has_errors and not auditor.has_fixes
    assert "DIMENSIONS" in {layer.dxf.name for layer in doc.layers}
    msp = doc.modelspace()
    dims = msp.query("DIMENSION")
    assert len(dims) == len(msp.query('DIMENSION[layer=="DIMENSIONS"]'))
    starts, ends = expected_walls(plan)
    assert len(dims) == len(starts)
    room = Polygon(starts)
    for dim, a, b in zip(dims, starts, ends, strict=True):
        ends_dim = sorted([tuple(dim.dxf.defpoint2)[:2], tuple(dim.dxf.defpoint3)[:2]])
        np.testing.assert_allclose(ends_dim, sorted([tuple(a), tuple(b)]), atol=1e-9)
        length = float(np.linalg.norm(b - a))
        assert dim.get_measurement() == pytest.approx(length)
        line_point = Point(tuple(dim.dxf.defpoint)[:2])  # on the dimension line
        assert not room.contains(line_point) and LineString([a, b]).distance(line_point) > 0
        texts = [e for e in dim.get_geometry_block() if e.dxftype() == "MTEXT"]
        assert [t.plain_text() for t in texts] == [format_length(length)]
        assert -90 < (texts[0].dxf.get("rotation", 0.0) + 180) % 360 - 180 <= 90  # never upside down


def test_dxf_dimension_text_of_a_wall_running_left_is_upright(tmp_path):
    """The top wall of a counter-clockwise room runs towards -X; its text must still read left to right."""
    doc = ezdxf.readfile(write_dxf(room_plan(DIAGONAL, 1.0), tmp_path / "p.dxf"))
    dims = doc.modelspace().query("DIMENSION")
    top = next(d for d in dims if abs(d.dxf.defpoint2[1] - 2.0) < 1e-9 and abs(d.dxf.defpoint3[1] - 2.0) < 1e-9)
    text = next(e for e in top.get_geometry_block() if e.dxftype() == "MTEXT")
    assert text.dxf.get("rotation", 0.0) == pytest.approx(0.0, abs=1e-9)
    assert top.dxf.defpoint[1] > 2.0  # above the top wall: outside


# --------------------------------------------------------------------------------------------------
# PNG: wall lengths outside the room
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["l", "diagonal"])
def test_png_wall_labels_lie_outside_the_room_beside_each_wall(monkeypatch, name):
    plan = ROOMS[name]()
    with_labels = plan_image(plan, size=1000)
    monkeypatch.setattr(png_module, "_draw_wall_lengths", lambda *args, **kw: None)
    without = plan_image(plan, size=1000)
    changed = np.argwhere((with_labels != without).any(axis=-1))  # (row, col)
    assert len(changed) > 100
    sheet = plan_sheet(plan)
    k = with_labels.shape[1] / sheet.width
    xz = np.stack([changed[:, 1] / k + sheet.x0, -(changed[:, 0] / k + sheet.y0)], -1)  # metres
    starts, ends = expected_walls(plan)
    room = Polygon(starts)
    assert not any(room.contains(Point(p)) for p in xz[:: max(1, len(xz) // 2000)])
    nearest = np.argmin([[LineString([a, b]).distance(Point(p)) for a, b in zip(starts, ends, strict=True)]
                         for p in xz[:: max(1, len(xz) // 400)]], axis=1)
    assert set(nearest) == set(range(len(starts)))  # every wall of these rooms is long enough for a label


# --------------------------------------------------------------------------------------------------
# Camera numbers and the legend, at many views
# --------------------------------------------------------------------------------------------------
def many_views(n: int = 12) -> FloorPlan:
    rng = np.random.default_rng(3)
    poses = [Pose.identity()] + [Pose(float(rng.uniform(-180, 180)), tuple(rng.uniform(-1.2, 1.2, 2)))
                                 for _ in range(n - 1)]
    poses[2] = Pose(5.0, (0.02, 0.01))  # on top of view 0
    names = [f"floor_01_partial_room_{i:02d}_pano_{i + 10}_with_a_long_suffix.jpg" for i in range(n)]
    return FloorPlan(DIAGONAL.copy(), 1.7, poses, [], names)


def _boxes_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(np.minimum(a[2:], b[2:]) - np.maximum(a[:2], b[:2]) > 1e-9))


def test_place_labels_keeps_labels_apart_and_off_the_points():
    points = np.array([(0.0, 0.0), (0.0, 0.0), (0.01, 0.0), (5.0, 5.0)])
    sizes = np.full((4, 2), 0.4)
    centres = place_labels(points, sizes, 0.1, (-10, -10, 10, 10))
    boxes = np.concatenate([centres - 0.2, centres + 0.2], 1)
    for i in range(4):
        for j in range(4):
            if i != j:
                assert not _boxes_overlap(boxes[i], boxes[j])
            dot = np.concatenate([points[j] - 0.1, points[j] + 0.1])
            assert not _boxes_overlap(boxes[i], dot)
    # A heading tick to the right of a camera sends its label elsewhere.
    alone = place_labels(np.zeros((1, 2)), np.array([(0.4, 0.4)]), 0.1, (-10, -10, 10, 10))[0]
    blocked = place_labels(np.zeros((1, 2)), np.array([(0.4, 0.4)]), 0.1, (-10, -10, 10, 10),
                           obstacles=np.array([(0.15, 0.0), (0.3, 0.0), (0.45, 0.0)]))[0]
    assert alone[0] > 0.2 and not blocked[0] > 0.2
    # A label stays inside the bounds where it can: the point is at the right edge.
    c = place_labels(np.array([(9.95, 0.0)]), np.array([(0.4, 0.4)]), 0.1, (-10, -10, 10, 10))[0]
    assert c[0] + 0.2 <= 10


def test_svg_numbers_cameras_and_lists_them_in_a_legend_at_twelve_views(tmp_path):
    plan = many_views()
    root = ET.parse(write_svg(plan, tmp_path / "p.svg")).getroot()
    x0, y0, w, h = map(float, root.get("viewBox").split())
    sheet = plan_sheet(plan)
    cams = next(g for g in root.iter(f"{SVG_NS}g") if g.get("id") == "cameras")
    numbers = [t for t in cams.iter(f"{SVG_NS}text")]
    assert [t.text for t in numbers] == [str(i) for i in range(12)]
    f = sheet.font
    boxes = []
    for t in numbers:  # the box each number was placed in (text-anchor middle, baseline 0.35 f under it)
        cx, cy = float(t.get("x")), float(t.get("y")) - 0.35 * f
        half = np.array([CHAR_WIDTH * f * len(t.text) * 0.4, 0.5 * f])
        boxes.append(np.concatenate([[cx, cy] - half, [cx, cy] + half]))
    for i in range(12):
        assert x0 <= boxes[i][0] and boxes[i][2] <= x0 + w and y0 <= boxes[i][1] and boxes[i][3] <= y0 + h
        for j in range(i):
            assert not _boxes_overlap(boxes[i], boxes[j]), (i, j)
    legend = {t.get("id"): t for t in root.iter(f"{SVG_NS}text") if t.get("id", "").startswith("legend-")}
    for i, name in enumerate(plan.names):
        label, entry = legend[f"legend-label-{i}"], legend[f"legend-name-{i}"]
        assert label.text == str(i) and entry.text == short_name(name)
        right = float(entry.get("x")) + len(entry.text) * CHAR_WIDTH * sheet.legend_font
        assert x0 < float(label.get("x")) and right <= x0 + w
        assert float(label.get("y")) <= y0 + h
        assert float(label.get("y")) > -min(p[1] for p in plan.polygon) * plan.camera_height_m  # under the plan
    assert all(t.text != name for t in root.iter(f"{SVG_NS}text") for name in plan.names)  # no long names


def test_png_at_twelve_views_draws_nothing_off_the_picture():
    img = plan_image(many_views(), size=900)
    frame = np.concatenate([img[:2].reshape(-1, 3), img[-2:].reshape(-1, 3), img[:, :2].reshape(-1, 3),
                            img[:, -2:].reshape(-1, 3)])
    assert (frame == 255).all()  # text running off an edge would touch it
    assert max(img.shape[:2]) == 900
