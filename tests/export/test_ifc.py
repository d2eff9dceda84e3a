"""IFC export (gprcli/export/ifc.py), read back with IfcOpenShell as a BIM user's tools would.

The tests that read a model back skip where the ``ifc`` extra is not installed (the README's install);
CI installs it and runs them again (``python -m pytest -m ifc``). The others need no IfcOpenShell.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import MultiPoint, Point, Polygon
from shapely.ops import unary_union

from gprcli.errors import InputError
from gprcli.export import write_all
from gprcli.export.ifc import MISSING_MESSAGE, write_ifc
from gprcli.export.walls import DEFAULT_WALL_THICKNESS_M
from tests.export.test_walls import (
    DIAGONAL,
    DIAGONAL_ANGLES,
    DIAGONAL_LENGTHS,
    ROOMS,
    expected_walls,
    room_plan,
)
from tests.helpers import needs_ifcopenshell

pytestmark = pytest.mark.ifc


@pytest.fixture(scope="module")
def ifc():
    return needs_ifcopenshell()


def _open(ifcopenshell, path):
    import ifcopenshell.geom  # noqa: F401  (submodules the tests read with)
    import ifcopenshell.util.element  # noqa: F401
    import ifcopenshell.util.placement  # noqa: F401
    import ifcopenshell.util.shape  # noqa: F401
    import ifcopenshell.util.unit  # noqa: F401

    return ifcopenshell.open(str(path))


def _world_shape(ifcopenshell, product) -> tuple[np.ndarray, float]:
    """(V, 3) world-coordinate vertices and the volume of a product's body."""
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    shape = ifcopenshell.geom.create_shape(settings, product)
    verts = np.asarray(shape.geometry.verts, dtype=np.float64).reshape(-1, 3)
    return verts, float(ifcopenshell.util.shape.get_volume(shape.geometry))


def _body(product):
    reps = [r for r in product.Representation.Representations if r.RepresentationIdentifier == "Body"]
    assert len(reps) == 1 and reps[0].RepresentationType == "SweptSolid"
    (item,) = reps[0].Items
    assert item.is_a("IfcExtrudedAreaSolid")
    return item


def test_ifc_spatial_tree_units_and_space(ifc, tmp_path):
    plan = room_plan(DIAGONAL, camera_height_m=1.5)
    model = _open(ifc, write_ifc(plan, tmp_path / "room.ifc"))
    assert model.schema == "IFC4"
    assert ifc.util.unit.calculate_unit_scale(model) == 1.0  # lengths in metres
    (project,) = model.by_type("IfcProject")
    (site,) = model.by_type("IfcSite")
    (building,) = model.by_type("IfcBuilding")
    (storey,) = model.by_type("IfcBuildingStorey")
    get_aggregate = ifc.util.element.get_aggregate
    assert get_aggregate(site) == project and get_aggregate(building) == site and get_aggregate(storey) == building
    (space,) = model.by_type("IfcSpace")
    assert get_aggregate(space) == storey
    assert "default, not measured" in project.Description
    # The space: the floor polygon extruded up by the room's height.
    body = _body(space)
    assert body.Depth == pytest.approx(plan.height_m)
    assert tuple(body.ExtrudedDirection.DirectionRatios) == (0.0, 0.0, 1.0)
    verts, volume = _world_shape(ifc, space)
    area = Polygon(DIAGONAL * 1.5).area
    assert volume == pytest.approx(area * plan.height_m, rel=1e-6)
    assert verts[:, 2].min() == pytest.approx(0.0, abs=1e-9) and verts[:, 2].max() == pytest.approx(plan.height_m)
    # Seen from above, the model is the unmirrored plan: IFC (x, y) = (X, Z).
    footprint = MultiPoint(verts[:, :2]).convex_hull
    assert footprint.symmetric_difference(Polygon(DIAGONAL * 1.5).convex_hull).area < 1e-9
    qto = ifc.util.element.get_psets(space)["Qto_SpaceBaseQuantities"]
    assert qto["NetFloorArea"] == pytest.approx(area) and qto["Height"] == pytest.approx(plan.height_m)


@pytest.mark.parametrize("name", ROOMS)
def test_ifc_one_wall_per_plan_wall_with_the_room_height(ifc, tmp_path, name):
    plan = ROOMS[name]()
    t = 0.15
    model = _open(ifc, write_ifc(plan, tmp_path / "room.ifc", thickness=t))
    walls = model.by_type("IfcWall")
    starts, ends = expected_walls(plan)
    assert len(walls) == len(starts)
    (storey,) = model.by_type("IfcBuildingStorey")
    room = Polygon(starts)
    feet = []
    for wall, a, b in zip(walls, starts, ends, strict=True):
        assert ifc.util.element.get_container(wall) == storey
        body = _body(wall)
        assert body.Depth == pytest.approx(plan.height_m)
        assert tuple(body.ExtrudedDirection.DirectionRatios) == (0.0, 0.0, 1.0)
        # Placement: at the wall's start, local x along the wall (its angle in the plan).
        m = ifc.util.placement.get_local_placement(wall.ObjectPlacement)
        np.testing.assert_allclose(m[:2, 3], a, atol=1e-9)
        d = (b - a) / np.linalg.norm(b - a)
        np.testing.assert_allclose(m[:2, 0], d, atol=1e-9)
        qto = ifc.util.element.get_psets(wall)["Qto_WallBaseQuantities"]
        assert qto["Length"] == pytest.approx(np.linalg.norm(b - a))
        assert qto["Width"] == pytest.approx(t) and qto["Height"] == pytest.approx(plan.height_m)
        verts, volume = _world_shape(ifc, wall)
        assert verts[:, 2].min() == pytest.approx(0.0, abs=1e-9)
        assert verts[:, 2].max() == pytest.approx(plan.height_m)
        foot = MultiPoint(verts[:, :2]).convex_hull
        assert foot.intersection(room).area < 1e-9  # outside the room line
        assert foot.distance(Point(a)) < 1e-9 and foot.distance(Point(b)) < 1e-9  # on it
        assert volume == pytest.approx(foot.area * plan.height_m, rel=1e-6)
        feet.append(foot)
    # Together the walls are the room's outline thickened outward, mitred, without gaps or overlaps.
    shell = room.buffer(t, join_style="mitre", mitre_limit=10.0).difference(room)
    assert unary_union(feet).symmetric_difference(shell).area < 1e-6
    assert sum(f.area for f in feet) == pytest.approx(shell.area, rel=1e-6)


def test_ifc_walls_of_a_room_with_a_diagonal_wall_keep_their_angles_and_lengths(ifc, tmp_path):
    model = _open(ifc, write_ifc(room_plan(DIAGONAL, camera_height_m=1.0), tmp_path / "room.ifc"))
    angles, lengths = [], []
    for wall in model.by_type("IfcWall"):
        m = ifc.util.placement.get_local_placement(wall.ObjectPlacement)
        angles.append(math.degrees(math.atan2(m[1, 0], m[0, 0])))
        lengths.append(ifc.util.element.get_psets(wall)["Qto_WallBaseQuantities"]["Length"])
        assert ifc.util.element.get_psets(wall)["Qto_WallBaseQuantities"]["Width"] == DEFAULT_WALL_THICKNESS_M
    np.testing.assert_allclose(angles, DIAGONAL_ANGLES, atol=1e-9)
    np.testing.assert_allclose(lengths, DIAGONAL_LENGTHS)


def test_write_all_with_ifc_as_output_or_beside_the_mesh(ifc, tmp_path):
    plan = room_plan(DIAGONAL)
    written = write_all(plan, tmp_path / "a" / "room.ifc")
    assert [p.name for p in written] == ["room.ifc", "room.svg", "room.dxf", "room.json"]
    written = write_all(plan, tmp_path / "b" / "room.obj", ifc=True, wall_thickness=0.2)
    assert [p.name for p in written] == ["room.obj", "room.svg", "room.dxf", "room.json", "room.ifc"]
    model = _open(ifc, tmp_path / "b" / "room.ifc")
    assert len(model.by_type("IfcWall")) == 5
    assert {ifc.util.element.get_psets(w)["Qto_WallBaseQuantities"]["Width"] for w in model.by_type("IfcWall")} == {0.2}
    written = write_all(plan, tmp_path / "c" / "room.ifc", ifc=True, svg=None, dxf=None, json=None)
    assert [p.name for p in written] == ["room.ifc"]  # the model once, not twice


def test_a_failed_ifc_write_keeps_the_previous_file(ifc, tmp_path, monkeypatch):
    good = write_ifc(room_plan(DIAGONAL), tmp_path / "room.ifc")
    before = good.read_bytes()

    def half_then_fail(self, path, *args, **kwargs):
        with open(path, "w") as fh:
            fh.write("ISO-10303-21;")
        raise RuntimeError("disk full")

    monkeypatch.setattr(ifc.file, "write", half_then_fail)
    with pytest.raises(RuntimeError, match="disk full"):
        write_ifc(room_plan(DIAGONAL * 2), tmp_path / "room.ifc")
    assert good.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["room.ifc"]


def test_bad_thickness_is_an_input_error_before_writing(tmp_path):
    with pytest.raises(InputError, match="thickness"):
        write_all(room_plan(DIAGONAL), tmp_path / "room.obj", ifc=True, wall_thickness=-0.1)
    assert list(tmp_path.iterdir()) == []


def test_missing_ifcopenshell_is_one_clear_line_and_nothing_is_written(without_ifcopenshell, tmp_path):
    with pytest.raises(InputError) as err:
        write_ifc(room_plan(DIAGONAL), tmp_path / "room.ifc")
    assert str(err.value) == MISSING_MESSAGE == 'IFC export needs IfcOpenShell: pip install "gprcli[ifc]"'
    for target, option in ((tmp_path / "room.ifc", None), (tmp_path / "room.obj", True),
                           (tmp_path / "room.glb", tmp_path / "model.ifc")):
        with pytest.raises(InputError, match="needs IfcOpenShell"):
            write_all(room_plan(DIAGONAL), target, ifc=option)
    assert list(tmp_path.iterdir()) == []
    write_all(room_plan(DIAGONAL), tmp_path / "room.obj")  # no IFC asked for: no IfcOpenShell needed
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".dxf", ".json", ".obj", ".svg"]
