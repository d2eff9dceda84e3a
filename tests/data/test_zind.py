"""ZInD loader: parsing, frame map, GT poses, pairs and the error policy."""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np
import pytest

from gprcli.data.zind import (
    Panorama,
    find_pairs,
    first_of_each_kind,
    gt_pose,
    load_root,
    load_tour,
    ours_to_zind,
    zind_to_ours,
)
from gprcli.errors import DataError
from gprcli.geometry.equirect import rotate_xz
from tests.conftest import SAMPLE as ZIND_SAMPLE

SAMPLE = ZIND_SAMPLE / "000"


@pytest.fixture(scope="module")
def sample(zind_sample) -> list[Panorama]:
    return load_tour(zind_sample / "000", require_images=False)


# ------------------------------------------------------------------------------------------------
# A tiny synthetic tour written to tmp_path
# ------------------------------------------------------------------------------------------------
def _square(cx: float = 0.0, cy: float = 0.0, r: float = 1.5) -> list[list[float]]:
    return [[cx - r, cy - r], [cx + r, cy - r], [cx + r, cy + r], [cx - r, cy + r]]


def _pano_record(name: str, rotation: float = 0.0, translation=(0.0, 0.0), scale=0.5) -> dict:
    layout = {"vertices": _square(), "doors": [[1.5, -0.5], [1.5, 0.5], [-1.0, 0.2]], "windows": [],
              "openings": []}
    return {
        "image_path": f"panos/{name}.jpg", "is_inside": True, "is_primary": True, "is_ceiling_flat": True,
        "camera_height": 1.0, "ceiling_height": 1.6,
        "floor_plan_transformation": {"rotation": rotation, "translation": list(translation), "scale": scale},
        "layout_raw": layout, "layout_complete": dict(layout, internal=[]), "layout_visible": layout,
    }


def _write_tour(root: Path, name: str = "0001", images=("pano_1", "pano_2"), **overrides) -> Path:
    tour = root / name
    (tour / "panos").mkdir(parents=True)
    panos = {"pano_1": _pano_record("pano_1"), "pano_2": _pano_record("pano_2", 90.0, (0.2, 0.1))}
    for key, value in overrides.items():
        panos[key] = value
    data = {"scale_meters_per_coordinate": {"floor_01": 3.0},
            "merger": {"floor_01": {"complete_room_01": {"partial_room_01": panos}}}}
    (tour / "zind_data.json").write_text(json.dumps(data))
    for im in images:
        (tour / "panos" / f"{im}.jpg").write_bytes(b"not read by the loader")
    return tour


# ------------------------------------------------------------------------------------------------
# Frame map and poses
# ------------------------------------------------------------------------------------------------
def test_convention_zind_frame_map():
    """ZInD (x, y) -> ours (X, Z) = (-x, y); ZInD +y (image centre) is our +Z (u = 0.5)."""
    np.testing.assert_array_equal(zind_to_ours(np.array([[1.0, 2.0]])), [[-1.0, 2.0]])
    np.testing.assert_array_equal(ours_to_zind(zind_to_ours(np.array([3.0, -4.0]))), [3.0, -4.0])


def test_convention_zind_rotation_is_ry():
    """A ZInD counter-clockwise Rot(alpha) on (x, y) is exactly R_y(alpha) on our (X, Z)."""
    rng = np.random.default_rng(0)
    p = rng.normal(size=(10, 2))
    alpha = 0.7
    rot = np.array([[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]])
    np.testing.assert_allclose(zind_to_ours(p @ rot.T), rotate_xz(zind_to_ours(p), alpha), atol=1e-15)


def test_gt_pose_maps_layout_complete_for_every_sample_pair(sample):
    pairs = find_pairs(sample)
    assert len(pairs) == 71
    for pair in pairs:
        moved = pair.a_from_b.apply(pair.b.layout_complete)
        np.testing.assert_allclose(moved, pair.a.layout_complete, atol=1e-9, err_msg=pair.key)
        np.testing.assert_allclose(pair.a_from_b.inverse().apply(pair.a.layout_complete),
                                   pair.b.layout_complete, atol=1e-9, err_msg=pair.key)


def test_first_of_each_kind_keeps_the_order_within_each_kind(sample):
    pairs = find_pairs(sample)
    chosen = first_of_each_kind(pairs, 3)
    same = [p for p in pairs if p.same_partial_room]
    across = [p for p in pairs if not p.same_partial_room]
    assert chosen == same[:3] + across[:3]
    assert first_of_each_kind(pairs, 1000) == same + across


def test_gt_pose_known_value_pano_14_to_15(sample):
    """REFERENCE: 14 -> 15 turns by 37.295 deg, camera 14 sits at ZInD (1.0858, -0.0485) in 15's frame."""
    panos = {p.pano: p for p in sample}
    b_from_a = gt_pose(panos["pano_15"], panos["pano_14"])  # p_15 = R p_14 + t
    assert b_from_a.rotation_deg == pytest.approx(37.295, abs=1e-3)
    np.testing.assert_allclose(b_from_a.translation, [-1.0858, -0.0485], atol=1e-4)
    assert gt_pose(panos["pano_14"], panos["pano_14"]).translation == (0.0, 0.0)


def test_gt_pose_needs_one_floor(sample):
    a = sample[0]
    other = Panorama(**{**{f: getattr(a, f) for f in a.__dataclass_fields__}, "floor": "floor_02"})
    with pytest.raises(DataError, match="different floors"):
        gt_pose(a, other)


# ------------------------------------------------------------------------------------------------
# Loading the sample
# ------------------------------------------------------------------------------------------------
def test_sample_loads_every_pano_without_images(sample):
    assert len(sample) == 32
    p15 = next(p for p in sample if p.pano == "pano_15")
    assert p15.key == "000/floor_01/pano_15"
    assert (p15.complete_room, p15.partial_room) == ("complete_room_01", "partial_room_01")
    assert p15.image_path == (SAMPLE / "panos" / "floor_01_partial_room_01_pano_15.jpg").resolve()
    assert p15.ceiling_height == pytest.approx(1.631486020994743)
    assert p15.meters_per_unit == pytest.approx(1.435, abs=1e-3)
    assert p15.layout_visible.shape == (4, 2) and p15.layout_complete.shape == (4, 2)
    assert p15.doors.shape == (3, 2, 2) and p15.windows.shape == (0, 2, 2)
    assert all(0.0 <= p.rotation_deg < 360.0 for p in sample)
    on_disk = {f.name for f in (SAMPLE / "panos").glob("*.jpg")}
    assert sum(p.image_path is not None for p in sample) == len(on_disk)
    assert {p.image_path.name for p in sample if p.image_path is not None} == on_disk
    assert len(next(p for p in sample if p.pano == "pano_12").complete_internal) == 1
    assert p15.label == "bonus room" and next(p for p in sample if p.pano == "pano_29").label == "closet"


def test_seen_is_what_each_view_sees_of_doors_windows_and_openings(sample):
    by_name = {p.pano: p for p in sample}
    kitchen = by_name["pano_6"]  # an open plan: its visible layout runs on into the living area
    assert {k: len(v) for k, v in kitchen.seen.items()} == {"door": 8, "window": 3, "opening": 3}
    assert all(v.shape[1:] == (2, 2) for v in kitchen.seen.values())
    # Its 3 openings are its partial room's (layout_raw), where the visible layout lists none.
    assert len(kitchen.seen["opening"]) == 3
    pantry = by_name["pano_13"]  # shot from outside (no visible layout): its partial room's own door
    assert pantry.layout_visible is None and len(pantry.seen["door"]) == 1
    assert np.allclose(pantry.seen["door"][0], pantry.doors[0], atol=1e-3)  # raw and complete differ by 1e-4


def test_sample_missing_images_are_skipped_with_a_warning(caplog):
    if not (SAMPLE / "zind_data.json").is_file():
        pytest.skip("ZInD sample tour not found")
    with caplog.at_level(logging.WARNING, logger="gprcli.data.zind"):
        panos = load_tour(SAMPLE)
    on_disk = sorted((SAMPLE / "panos").glob("*.jpg"))
    assert len(panos) <= len(on_disk) and all(p.image_path.is_file() for p in panos)
    assert "000/floor_01/pano_12" in caplog.text and "missing" in caplog.text  # pano_12 has no image
    pairs = find_pairs(panos)
    assert len(pairs) >= 18 and {p.a.pano for p in pairs} | {p.b.pano for p in pairs} <= {p.pano for p in panos}


def test_find_pairs_is_stable_and_only_inside_panos(sample):
    pairs = find_pairs(sample)
    assert [p.key for p in pairs] == [p.key for p in find_pairs(list(reversed(sample)))]
    assert all(p.a.is_inside and p.b.is_inside for p in pairs)
    assert all(p.a.complete_room == p.b.complete_room for p in pairs)
    assert not any("pano_3" in (p.a.pano, p.b.pano) for p in pairs)  # is_inside false
    first = pairs[0]
    assert (first.a.pano, first.b.pano, first.same_partial_room) == ("pano_14", "pano_15", True)
    assert sum(not p.same_partial_room for p in pairs) > 0


# ------------------------------------------------------------------------------------------------
# Error policy on synthetic tours
# ------------------------------------------------------------------------------------------------
def test_synthetic_tour_round_trip(tmp_path):
    tour = _write_tour(tmp_path)
    panos = load_tour(tour)
    assert [p.pano for p in panos] == ["pano_1", "pano_2"]
    p1 = panos[0]
    np.testing.assert_allclose(p1.layout_complete[0], [1.5, -1.5])  # X = -x
    np.testing.assert_allclose(p1.doors[0], [[-1.5, -0.5], [-1.5, 0.5]])
    assert p1.meters_per_unit == pytest.approx(1.5)
    pose = gt_pose(panos[0], panos[1])
    assert pose.rotation_deg == pytest.approx(90.0)
    np.testing.assert_allclose(pose.translation, [-0.4, 0.2])  # Rot(0)(0.2, 0.1) / 0.5, X = -x


def test_malformed_json_names_the_file(tmp_path):
    tour = _write_tour(tmp_path)
    (tour / "zind_data.json").write_text("{not json")
    with pytest.raises(DataError, match="zind_data.json.*not valid JSON"):
        load_tour(tour)


def test_missing_required_field_names_it(tmp_path):
    record = _pano_record("pano_2")
    del record["floor_plan_transformation"]["rotation"]
    tour = _write_tour(tmp_path, pano_2=record)
    with pytest.raises(DataError, match=r"zind_data.json.*pano_2.*'rotation'"):
        load_tour(tour)


def test_bad_vertices_are_a_data_error(tmp_path):
    record = _pano_record("pano_2")
    record["layout_complete"]["vertices"] = [[0, 0], [1, "a"]]
    with pytest.raises(DataError, match="layout_complete.vertices"):
        load_tour(_write_tour(tmp_path, pano_2=record))


def test_missing_image_is_skipped_with_a_warning(tmp_path, caplog):
    tour = _write_tour(tmp_path, images=("pano_1",))
    with caplog.at_level(logging.WARNING, logger="gprcli.data.zind"):
        panos = load_tour(tour)
    assert [p.pano for p in panos] == ["pano_1"]
    assert "0001/floor_01/pano_2" in caplog.text
    assert [p.image_path for p in load_tour(tour, require_images=False)][1] is None


def test_null_scale_and_missing_layout_skip_the_pano(tmp_path, caplog):
    no_scale = _pano_record("pano_2")
    no_scale["floor_plan_transformation"]["scale"] = None
    no_layout = _pano_record("pano_3")
    del no_layout["layout_complete"]
    tour = _write_tour(tmp_path, images=("pano_1", "pano_2", "pano_3"), pano_2=no_scale, pano_3=no_layout)
    with caplog.at_level(logging.WARNING, logger="gprcli.data.zind"):
        panos = load_tour(tour)
    assert [p.pano for p in panos] == ["pano_1"]
    assert "pano_2" in caplog.text and "scale" in caplog.text
    assert "pano_3" in caplog.text and "layout_complete" in caplog.text


def test_unknown_metre_scale_keeps_the_pano(tmp_path):
    tour = _write_tour(tmp_path)
    data = json.loads((tour / "zind_data.json").read_text())
    data["scale_meters_per_coordinate"] = {"floor_01": None}
    (tour / "zind_data.json").write_text(json.dumps(data))
    assert [p.meters_per_unit for p in load_tour(tour)] == [None, None]


def test_load_root_folder_of_tours_and_split(tmp_path):
    _write_tour(tmp_path, "0001")
    _write_tour(tmp_path, "0002")
    assert {p.tour for p in load_root(tmp_path)} == {"0001", "0002"}
    assert {p.tour for p in load_root(tmp_path / "0002")} == {"0002"}
    with pytest.raises(DataError, match="zind_partition.json"):
        load_root(tmp_path, split="test")
    partition = {"train": ["0001"], "val": [], "test": ["0002"]}
    (tmp_path / "zind_partition.json").write_text(json.dumps(partition))
    assert {p.tour for p in load_root(tmp_path, split="test")} == {"0002"}
    assert {p.tour for p in load_root(tmp_path / "0001", split="train")} == {"0001"}
    assert load_root(tmp_path, split="val") == []
    with pytest.raises(DataError, match="unknown split"):
        load_root(tmp_path, split="dev")
    with pytest.raises(DataError, match="neither a ZInD tour"):
        load_root(tmp_path / "0001" / "panos")
