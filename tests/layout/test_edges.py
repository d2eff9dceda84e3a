"""Edge kinds (gprcli/layout/edges.py): walls the cameras saw, openings, occlusions along a camera ray."""

import math

import numpy as np
import pytest

from gprcli.fusion import fuse
from gprcli.geometry.pose import Pose
from gprcli.layout import LayoutConfig, layout_from_boundaries
from gprcli.layout.edges import (
    MAX_GRAZING_DEG,
    OCCLUSION,
    OPENING,
    WALL,
    grazing_deg,
    layout_edge_kinds,
    outline_edge_kinds,
)
from tests.helpers import ROOMS, boundaries

# The L room seen from the far end of its lower arm: its reflex corner (0.5, 0.5) hides the upper arm's
# right-hand wall, and the visible outline runs from that corner along the camera's ray to the far wall.
CAMERA = np.array([2.0, -1.5])
CORNER = np.array([0.5, 0.5])
FAR = CORNER + (3.0 - CORNER[1]) / (CORNER - CAMERA)[1] * (CORNER - CAMERA)  # where that ray meets z = 3


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * (b - a))))


def _on_room_walls(edge_start, edge_end, room) -> bool:
    """Whether an edge lies along the room's walls (its ends and middle within 0.05 of them)."""
    walls = list(zip(room, np.roll(room, -1, axis=0), strict=True))
    return all(min(_segment_distance(p, a, b) for a, b in walls) < 0.05
               for p in (edge_start, edge_end, 0.5 * (edge_start + edge_end)))


def _occluded_view(polygon: str = "walls"):
    room = np.array(ROOMS["L"]) - CAMERA  # in the camera's frame
    u, ceiling_v, floor_v = boundaries(room, 1.8)
    return room, layout_from_boundaries(ceiling_v, floor_v, u, LayoutConfig(polygon=polygon))


def test_grazing_angle_known_values():
    square = np.array([[1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0]])
    np.testing.assert_allclose(grazing_deg(square), [90.0] * 4)  # every wall face on at its middle
    along_a_ray = np.array([[1.0, 1.0], [3.0, 3.0], [0.0, 3.0]])
    assert grazing_deg(along_a_ray)[0] == pytest.approx(0.0, abs=1e-9)
    assert grazing_deg(along_a_ray)[1] == pytest.approx(math.degrees(math.atan2(3.0, 1.5)))  # (3, 3)->(0, 3)
    np.testing.assert_allclose(grazing_deg(square + 10.0, camera=np.array([10.0, 10.0])), [90.0] * 4)


@pytest.mark.parametrize("polygon", ["walls", "raw"])
def test_an_occluded_corner_is_an_occlusion_edge_along_the_ray_and_the_rest_walls(polygon):
    room, layout = _occluded_view(polygon)
    kinds = layout.edge_kinds
    ring = layout.polygon
    assert len(kinds) == len(ring) and set(kinds) <= {WALL, OCCLUSION}
    starts, ends = ring, np.roll(ring, -1, axis=0)
    occluded = [k for k, kind in enumerate(kinds) if kind == OCCLUSION]
    assert len(occluded) == 1
    (k,) = occluded
    near, far = sorted([starts[k], ends[k]], key=lambda p: np.linalg.norm(p))
    np.testing.assert_allclose(near, CORNER - CAMERA, atol=0.1)  # from the corner that hides the wall
    assert far[1] == pytest.approx((FAR - CAMERA)[1], abs=0.05)  # to the far wall, z = 3 in the room
    assert grazing_deg(np.array([near, far, [0.0, 0.0]]))[0] < MAX_GRAZING_DEG  # along the camera's ray
    for j in range(len(ring)):
        if j != k:
            assert _on_room_walls(starts[j], ends[j], room), (j, kinds)
    assert not _on_room_walls(starts[k], ends[k], room)


def test_the_wall_fit_marks_the_edge_no_points_support():
    _, layout = _occluded_view("walls")
    assert layout.walls is not None
    expected = tuple(WALL if w.points > 0 else OCCLUSION for w in layout.walls.walls)
    assert layout.edge_kinds == expected == layout_edge_kinds(layout.polygon, layout.walls)


def test_a_view_that_sees_everything_has_walls_only():
    u, ceiling_v, floor_v = boundaries(np.array(ROOMS["L"]), 1.8)  # from the origin the L hides nothing
    assert set(layout_from_boundaries(ceiling_v, floor_v, u).edge_kinds) == {WALL}


def test_one_view_keeps_its_occlusion_in_the_plan_and_a_second_view_that_sees_past_it_makes_it_wall():
    room, hidden = _occluded_view("walls")
    alone = fuse([hidden], [Pose.identity()])
    assert OCCLUSION in outline_edge_kinds(alone.polygon, alone.view_polygons, alone.view_edge_kinds)
    # A second camera at the room's origin sees the whole L: the fused outline is walls only.
    u, ceiling_v, floor_v = boundaries(room + CAMERA, 1.8)
    seeing = layout_from_boundaries(ceiling_v, floor_v, u)
    both = fuse([hidden, seeing], [Pose.identity(), Pose(0.0, tuple(-CAMERA))])
    kinds = outline_edge_kinds(both.polygon, both.view_polygons, both.view_edge_kinds)
    assert set(kinds) == {WALL}


def test_outline_kinds_take_the_kind_most_of_an_edge_runs_along_a_wall_first():
    square = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])
    view_a = (WALL, OPENING, WALL, OCCLUSION)
    assert outline_edge_kinds(square, [square], [view_a]) == view_a
    # A second view that saw the last edge as a wall: a wall any camera saw is a wall.
    assert outline_edge_kinds(square, [square, square], [view_a, (WALL,) * 4]) == (WALL,) * 4
    # An edge along only a quarter of which a view's occlusion runs is still that occlusion (nothing else
    # lies along it); an edge that no view's edge comes near stays a wall.
    short = np.array([[0.0, 4.0], [0.0, 3.0], [-5.0, 3.0], [-5.0, 0.0], [0.0, 0.0]])
    kinds = outline_edge_kinds(square, [short], [(OCCLUSION,) * 5])
    assert kinds[3] == OCCLUSION and kinds[1] == WALL


def test_convention_edge_i_runs_from_vertex_i_to_the_next():
    ring = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])
    kinds = (WALL, WALL, OPENING, WALL)  # the edge from (4, 4) to (0, 4)
    rolled = np.roll(ring, -1, axis=0)  # the same outline starting one vertex later
    assert outline_edge_kinds(rolled, [ring], [kinds]) == (WALL, OPENING, WALL, WALL)
    camera = np.array([1.0, 0.5])
    assert math.isclose(grazing_deg(ring, camera)[0], math.degrees(math.atan2(0.5, 1.0)))  # (0,0)->(4,0)


def test_rendered_homes_exact_boundaries_give_walls_on_the_annotated_walls(tmp_path):
    """Two homes of the synthetic world (rooms behind doors and openings, occluded corners): each view's
    annotated visible layout made into exact boundaries, through the wall fit; what it marks wall lies on
    the annotation's walls, and it finds them, the occlusions along the camera's rays left out of both."""
    from gprcli.data.synth import synthesize
    from gprcli.data.targets import view_boundaries
    from gprcli.data.zind import load_root
    from gprcli.geometry.equirect import column_centres
    from gprcli.metrics import annotated_edge_kinds, wall_agreement

    synthesize(tmp_path, tours=2, seed=7, size=(256, 128), world="homes")
    u = column_centres(256)
    totals, with_occlusions = np.zeros(4), 0
    for pano in load_root(tmp_path):
        if pano.layout_visible is None:
            continue
        ceiling_v, floor_v, _ = view_boundaries(pano.layout_visible, pano.ceiling_height, u, [])
        layout = layout_from_boundaries(ceiling_v, floor_v, u)
        with_occlusions += OCCLUSION in layout.edge_kinds
        totals += wall_agreement(layout.polygon, layout.edge_kinds, pano.layout_visible,
                                 annotated_edge_kinds(pano.layout_visible))
    on, marked, found, annotated = totals
    assert with_occlusions >= 3
    assert on / marked > 0.95 and found / annotated > 0.9  # 0.976 and 0.929 when written


def test_a_fitted_diagonal_is_no_wall_of_a_room_with_walls_at_right_angles():
    from gprcli.layout.edges import MAX_OFF_GRID_DEG, off_grid_deg
    from gprcli.layout.walls import Wall, WallFit

    assert off_grid_deg(math.radians(100.0), math.radians(10.0)) == pytest.approx(0.0, abs=1e-9)
    assert off_grid_deg(math.radians(40.0), 0.0) == pytest.approx(40.0)
    assert off_grid_deg(math.radians(-50.0), 0.0) == pytest.approx(40.0)
    # A square room whose fit cut one corner with a line of points at 45 deg, and a pentagon with a wall
    # turned just within the fit's snapping angle.
    for tilt, expected in ((45.0, OCCLUSION), (MAX_OFF_GRID_DEG - 1.0, WALL)):
        t = math.radians(tilt)
        cut = np.array([[2.0, -2.0], [2.0, 1.0], [2.0 - 1.0 * math.cos(t), 1.0 + 1.0 * math.sin(t)]])
        ring = np.concatenate([cut, [[-2.0, 2.0], [-2.0, -2.0]]])
        walls = WallFit(tuple(Wall(a, b, 10, 0.01, False) for a, b in zip(ring, np.roll(ring, -1, 0), strict=True)),
                        direction=0.0)
        kinds = layout_edge_kinds(ring, walls)
        assert kinds[1] == expected and set(kinds[:1] + kinds[3:]) == {WALL}
