"""Edge kinds in the files a user opens: walls solid and dimensioned, openings and occlusions dashed on
their own layers, neither dimensioned nor built (gprcli/export/, gprcli/layout/edges.py)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import ezdxf
import numpy as np
import pytest

from gprcli.export import plan_image, read_room_json, write_all, write_dxf, write_room_json, write_svg
from gprcli.export.png import plan_image as png_plan_image
from gprcli.export.svg import plan_sheet, to_sheet
from gprcli.export.walls import edge_runs, plan_walls
from gprcli.fusion import FloorPlan
from gprcli.geometry.pose import Pose
from gprcli.layout.edges import OCCLUSION, OPENING, WALL
from tests.export.test_exports import SVG_NS
from tests.helpers import needs_ifcopenshell

# A 5 x 4 room, counter-clockwise in (X, Z); the edge from (5, 4) to (0, 4) is an occlusion, the one from
# (0, 4) to (0, 0) an opening, as one view saw them.
ROOM = np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 4.0], [0.0, 4.0]])
KINDS = (WALL, WALL, OCCLUSION, OPENING)


def kinds_plan(kinds=KINDS) -> FloorPlan:
    return FloorPlan(ROOM.copy(), 1.6, [Pose.identity()], [ROOM.copy()], ["a.jpg"], camera_height_m=1.5,
                     view_edge_kinds=[tuple(kinds)])


def test_edge_runs_split_a_ring_into_stretches_of_one_kind():
    assert [(list(run), closed) for run, closed in edge_runs(np.array([True] * 4))] == [([0, 1, 2, 3], True)]
    runs = edge_runs(np.array([True, True, False, True]))  # edges 3, 0, 1 are one stretch across vertex 0
    assert [(list(run), closed) for run, closed in runs] == [([3, 0, 1, 2], False)]
    assert edge_runs(np.array([False] * 3)) == []


def test_plan_walls_carry_the_views_kinds():
    walls = plan_walls(kinds_plan())
    assert walls.kind == KINDS
    np.testing.assert_array_equal(walls.is_wall, [True, True, False, False])
    assert plan_walls(kinds_plan((WALL,) * 4)).kind == (WALL,) * 4
    no_kinds = FloorPlan(ROOM.copy(), 1.6, [Pose.identity()], [ROOM.copy()], ["a.jpg"])
    assert plan_walls(no_kinds).kind == (WALL,) * 4  # a plan from before kinds: every edge a wall


def test_svg_dimensions_walls_only_and_draws_the_others_on_their_own_paths(tmp_path):
    root = ET.parse(write_svg(kinds_plan(), tmp_path / "plan.svg")).getroot()
    labels = [t for t in root.iter(f"{SVG_NS}text") if t.get("class") == "wall-length"]
    assert [t.get("id") for t in labels] == ["wall-length-0", "wall-length-1"]
    assert [t.text for t in labels] == ["7.50 m", "6.00 m"]  # 5 and 4 camera heights at 1.5 m
    paths = {p.get("id"): p for p in root.iter(f"{SVG_NS}path")}
    assert {"room", "walls", "occlusions", "openings"} <= set(paths)
    assert paths["walls"].get("d").count("M ") == 1 and not paths["walls"].get("d").endswith("Z")
    assert paths["occlusions"].get("class") == OCCLUSION and paths["occlusions"].get("stroke-dasharray")
    assert paths["openings"].get("class") == OPENING and paths["openings"].get("stroke-dasharray")
    # All walls: one closed path, no other kind drawn.
    root = ET.parse(write_svg(kinds_plan((WALL,) * 4), tmp_path / "walls.svg")).getroot()
    ids = [p.get("id") for p in root.iter(f"{SVG_NS}path")]
    assert "occlusions" not in ids and "openings" not in ids
    assert next(p for p in root.iter(f"{SVG_NS}path") if p.get("id") == "walls").get("d").endswith(" Z")


def test_dxf_has_a_dimension_per_wall_and_the_other_edges_on_their_layers(tmp_path):
    doc = ezdxf.readfile(write_dxf(kinds_plan(), tmp_path / "plan.dxf"))
    msp = doc.modelspace()
    assert len(msp.query("DIMENSION")) == 2
    walls = msp.query('LWPOLYLINE[layer=="WALLS"]')
    assert len(walls) == 1 and not walls[0].closed
    np.testing.assert_allclose(np.array(walls[0].get_points("xy")), [[0, 0], [7.5, 0], [7.5, 6]])
    (occlusion,) = msp.query('LWPOLYLINE[layer=="OCCLUSIONS"]')
    np.testing.assert_allclose(np.array(occlusion.get_points("xy")), [[7.5, 6], [0, 6]])
    (opening,) = msp.query('LWPOLYLINE[layer=="OPENINGS"]')
    np.testing.assert_allclose(np.array(opening.get_points("xy")), [[0, 6], [0, 0]])
    assert doc.layers.get("OPENINGS").dxf.linetype == "DASHED"
    assert doc.layers.get("OCCLUSIONS").dxf.linetype == "DOT"


def test_room_json_carries_the_kinds_and_reads_them_back(tmp_path):
    path = write_room_json(kinds_plan(), tmp_path / "room.json")
    import json

    doc = json.loads(path.read_text())
    assert doc["edge_kinds"] == list(KINDS) and doc["views"][0]["edge_kinds"] == list(KINDS)
    back = read_room_json(path)
    assert back.view_edge_kinds == [KINDS] and "edge_kinds" not in back.extra
    assert plan_walls(back).kind == KINDS


def test_png_draws_no_solid_wall_along_an_occlusion(tmp_path):
    def pixel_at_middle_of_edge(plan, edge):
        image = png_plan_image(plan, size=800)
        sheet = plan_sheet(plan)
        k = 800 / max(sheet.width, sheet.height)
        walls = plan_walls(plan)
        mid = (to_sheet(walls.midpoint[edge]) - (sheet.x0, sheet.y0)) * k
        return image[int(round(mid[1])), int(round(mid[0]))]

    assert (pixel_at_middle_of_edge(kinds_plan((WALL,) * 4), 2) < 60).all()  # a wall: black
    assert (pixel_at_middle_of_edge(kinds_plan(), 2) > 100).all()  # an occlusion: a grey dot or the floor
    assert plan_image(kinds_plan()).shape[2] == 3


@pytest.mark.ifc
def test_ifc_builds_walls_only(tmp_path):
    ifcopenshell = needs_ifcopenshell()
    path = tmp_path / "room.ifc"
    write_all(kinds_plan(), path)
    model = ifcopenshell.open(str(path))
    assert len(model.by_type("IfcWall")) == 2 and len(model.by_type("IfcSpace")) == 1
