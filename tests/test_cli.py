import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from gprcli import __version__
from gprcli.cli import app
from gprcli.data.targets import pair_targets
from gprcli.data.zind import find_pairs, load_root, load_tour
from gprcli.estimate import Estimator
from tests.helpers import needs_ifcopenshell

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def pair(synth_tour):
    pairs = find_pairs(load_tour(synth_tour))
    return pairs[0]


@pytest.fixture()
def oracle_predict(monkeypatch, pair):
    """The network replaced by the GT targets of the synthetic pair (images A, B in that order)."""
    target = pair_targets(pair, 256)  # the shipped network's column count

    def predict(self, image_a, image_b):
        return target

    monkeypatch.setattr(Estimator, "predict", predict)
    return target


def test_version_is_the_installed_packages():
    from importlib.metadata import version

    result = invoke("--version")
    assert result.exit_code == 0 and result.output.strip() == f"gpr {__version__}"
    assert __version__ == version("gprcli")


def test_register_writes_pose_json(pair, tiny_weights, oracle_predict, tmp_path):
    out = tmp_path / "pose.json"
    result = invoke("register", pair.a.image_path, pair.b.image_path, "-o", out, "--weights", tiny_weights)
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    assert doc["format"] == "gpr-pose/1" and doc["status"] == "ok" and doc["method"] == "auto"
    assert doc["rotation_from"] and doc["translation_from"] in ("bearings", "gprnet")  # auto says which cue
    assert doc["hypotheses"] >= 1 and doc["margin"] > 0 and "appearance_similarity" in doc
    rot = doc["a_from_b"]["rotation_deg"]
    assert abs((rot - pair.a_from_b.rotation_deg + 180) % 360 - 180) < 1.0
    np.testing.assert_allclose(doc["a_from_b"]["translation"], pair.a_from_b.translation, atol=0.05)
    np.testing.assert_allclose(doc["translation_m"], np.array(doc["a_from_b"]["translation"]) * 1.6)
    assert "rotation" in result.output and "confidence" in result.output


def test_register_failure_exits_3_with_failed_json(pair, tiny_weights, tmp_path):
    out = tmp_path / "pose.json"
    result = invoke("register", pair.a.image_path, pair.a.image_path, "-o", out, "--weights", tiny_weights)
    assert result.exit_code == 3
    doc = json.loads(out.read_text())
    assert doc["status"] == "failed" and doc["a_from_b"] is None and "same image" in doc["reason"]


def test_reconstruct_writes_every_file(pair, tiny_weights, oracle_predict, tmp_path):
    mesh = tmp_path / "room.obj"
    preview = tmp_path / "preview.png"
    result = invoke(
        "reconstruct", pair.a.image_path, pair.b.image_path, "-o", mesh, "--weights", tiny_weights,
        "--camera-height", 1.5, "--preview", preview,
    )
    assert result.exit_code == 0, result.output
    for suffix in (".obj", ".svg", ".dxf", ".json"):
        assert mesh.with_suffix(suffix).stat().st_size > 0
    assert cv2.imread(str(preview)) is not None
    room = json.loads(mesh.with_suffix(".json").read_text())
    assert room["camera_height_m"] == 1.5 and len(room["views"]) == 2
    assert "m^2" in result.output


def test_reconstruct_failure_exits_3_and_still_draws_the_preview(pair, tiny_weights, oracle_predict, tmp_path):
    mesh, preview = tmp_path / "room.obj", tmp_path / "preview.png"
    result = invoke("reconstruct", pair.a.image_path, pair.a.image_path, "-o", mesh, "--weights", tiny_weights,
                    "--preview", preview)
    assert result.exit_code == 3, result.output
    assert "registration failed" in result.output and "same image" in result.output
    assert cv2.imread(str(preview)) is not None and not mesh.exists()


@pytest.fixture()
def blank_fails(monkeypatch, tmp_path):
    """A flat grey panorama whose every pair fails to register; returns its path."""
    import dataclasses

    from gprcli.registration import Registration

    estimate = Estimator.estimate

    def failing(self, image_a, image_b, *args, **kwargs):
        out = estimate(self, image_a, image_b, *args, **kwargs)
        if min(float(np.std(image_a)), float(np.std(image_b))) < 1e-6:
            return dataclasses.replace(out, registration=Registration.failed("nothing to see", self.method))
        return out

    monkeypatch.setattr(Estimator, "estimate", failing)
    path = tmp_path / "blank.png"
    cv2.imwrite(str(path), np.full((256, 512, 3), 128, np.uint8))
    return path


def test_reconstruct_partial_builds_the_plan_from_the_views_that_register(
    pair, tiny_weights, oracle_predict, blank_fails, tmp_path
):
    mesh, preview = tmp_path / "room.obj", tmp_path / "preview.png"
    args = ("reconstruct", pair.a.image_path, blank_fails, pair.b.image_path, "-o", mesh,
            "--weights", tiny_weights, "--preview", preview)
    assert invoke(*args).exit_code == 3 and not mesh.exists()
    result = invoke(*args, "--partial")
    assert result.exit_code == 0, result.output
    assert "left out, not registered" in result.output and "blank.png" in result.output
    assert "(2 of its pairs tried, none registered; the first that failed: " in result.output
    room = json.loads(mesh.with_suffix(".json").read_text())
    assert [v["name"] for v in room["views"]] == [Path(pair.a.image_path).name, Path(pair.b.image_path).name]
    assert room["left_out"] == ["blank.png"]
    assert [(r["parent"], r["child"]) for r in room["registrations"]] == [
        (Path(pair.a.image_path).name, Path(pair.b.image_path).name)]
    assert f"{Path(pair.b.image_path).name} -> {Path(pair.a.image_path).name}" in result.output
    assert cv2.imread(str(preview)) is not None


def test_reconstruct_flags_turn_files_off(pair, tiny_weights, oracle_predict, tmp_path):
    mesh = tmp_path / "room.glb"
    result = invoke(
        "reconstruct", pair.a.image_path, pair.b.image_path, "-o", mesh, "--weights", tiny_weights,
        "--no-dxf", "--svg", tmp_path / "plan.svg",
    )
    assert result.exit_code == 0, result.output
    assert mesh.exists() and (tmp_path / "plan.svg").exists()
    assert not mesh.with_suffix(".dxf").exists() and mesh.with_suffix(".json").exists()


def test_layout_of_one_view(pair, tiny_weights, oracle_predict, tmp_path):
    mesh = tmp_path / "one.ply"
    result = invoke("layout", pair.a.image_path, "-o", mesh, "--weights", tiny_weights)
    assert result.exit_code == 0, result.output
    assert mesh.exists() and mesh.with_suffix(".svg").exists()


def _write_bytes(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _write(path: Path, image: np.ndarray) -> Path:
    cv2.imwrite(str(path), image)
    return path


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda d: d / "missing.jpg", "no such file"),
        (lambda d: _write(d / "square.png", np.zeros((64, 64, 3), np.uint8)), "not an equirectangular"),
        (lambda d: _write(d / "tiny.png", np.zeros((32, 64, 3), np.uint8)), "64x32 is too small"),
        (lambda d: _write_bytes(d / "text.jpg", b"not an image"), "not a readable"),
        (lambda d: _write_bytes(d / "cut.jpg", cv2.imencode(".jpg", np.zeros((64, 128, 3), np.uint8))[1][:300].tobytes()),
         "truncated"),
    ],
)
def test_bad_inputs_exit_2_with_one_line(make, message, pair, tiny_weights, tmp_path):
    bad = make(tmp_path)
    out = tmp_path / "pose.json"
    result = invoke("register", pair.a.image_path, bad, "-o", out, "--weights", tiny_weights)
    assert result.exit_code == 2
    assert message in result.output and str(bad) in result.output
    assert "Traceback" not in result.output
    assert not out.exists()


@pytest.fixture()
def no_long_work(monkeypatch):
    """Registration and evaluation replaced by a failure: a bad output path must stop the CLI before them."""

    def never(*args, **kwargs):
        raise AssertionError("the long work ran before the output paths were checked")

    import gprcli.evaluate
    import gprcli.pipeline

    for module, name in ((gprcli.pipeline, "register_files"), (gprcli.pipeline, "reconstruct_files"),
                         (gprcli.pipeline, "layout_file"), (gprcli.evaluate, "evaluate")):
        monkeypatch.setattr(module, name, never)


@pytest.mark.parametrize(
    "args, taken",
    [
        (lambda p, t, d: ["register", p.a.image_path, p.b.image_path, "-o", d / "out"], "out"),
        (lambda p, t, d: ["reconstruct", p.a.image_path, p.b.image_path, "-o", d / "room.obj"], "room.obj"),
        (lambda p, t, d: ["reconstruct", p.a.image_path, p.b.image_path, "-o", d / "x.obj", "--svg", d / "out"],
         "out"),
        (lambda p, t, d: ["reconstruct", p.a.image_path, p.b.image_path, "-o", d / "x.obj", "--preview", d / "out"],
         "out"),
        (lambda p, t, d: ["reconstruct", p.a.image_path, p.b.image_path, "-o", d / "room.obj"], "room.dxf"),
        (lambda p, t, d: ["layout", p.a.image_path, "-o", d / "room.glb"], "room.json"),
        (lambda p, t, d: ["eval", "--zind", t, "--report", d / "out"], "out"),
        (lambda p, t, d: ["eval", "--zind", t, "--csv", d / "out"], "out"),
        (lambda p, t, d: ["inspect", "--zind", t, "-o", d / "out"], "out"),
    ],
    ids=["register", "reconstruct", "svg", "preview", "dxf-beside-mesh", "layout-json", "report", "csv",
         "inspect"],
)
def test_an_output_that_is_a_directory_exits_2_with_one_line(args, taken, pair, synth_tour, tiny_weights,
                                                            no_long_work, tmp_path):
    (tmp_path / taken).mkdir()
    argv = args(pair, synth_tour, tmp_path)
    if argv[0] in ("register", "reconstruct", "layout"):
        argv += ["--weights", tiny_weights]
    result = invoke(*argv)
    assert result.exit_code == 2, result.output
    assert result.output.strip().splitlines() == [f"error: {tmp_path / taken}: is a directory, not a file"]
    assert (tmp_path / taken).is_dir() and not any((tmp_path / taken).iterdir())


def test_an_output_below_a_file_exits_2_and_a_missing_folder_is_made(pair, tiny_weights, oracle_predict,
                                                                    tmp_path):
    (tmp_path / "file").write_text("not a folder")
    out = tmp_path / "file" / "pose.json"
    result = invoke("register", pair.a.image_path, pair.b.image_path, "-o", out, "--weights", tiny_weights)
    assert result.exit_code == 2 and f"{out}: {tmp_path / 'file'} is not a directory" in result.output
    assert "Traceback" not in result.output
    out = tmp_path / "new" / "folder" / "pose.json"
    result = invoke("register", pair.a.image_path, pair.b.image_path, "-o", out, "--weights", tiny_weights)
    assert result.exit_code == 0, result.output
    assert json.loads(out.read_text())["status"] == "ok"


@pytest.mark.parametrize(
    "convert",
    [
        lambda im: cv2.cvtColor(im, cv2.COLOR_BGR2GRAY),
        lambda im: cv2.cvtColor(im, cv2.COLOR_BGR2BGRA),
        lambda im: im.astype(np.uint16) * 257,
    ],
    ids=["grey", "rgba", "16-bit"],
)
def test_other_image_kinds_are_read(convert, pair, tiny_weights, oracle_predict, tmp_path):
    image = cv2.imread(str(pair.b.image_path))
    path = _write(tmp_path / "b.png", convert(image))
    result = invoke("register", pair.a.image_path, path, "--weights", tiny_weights)
    assert result.exit_code == 0, result.output


def test_the_cli_imports_without_torch():
    """Torch is imported only with the network, which loads on a thread beside the image work."""
    import subprocess
    import sys

    code = "import sys, gprcli.cli, gprcli.pipeline; assert 'torch' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_bad_image_exits_2_while_the_network_loads_on_its_thread(tmp_path):
    """The error comes while ONNX Runtime is still loading the network on the loading thread; the
    process must still exit with the input error's code (it aborted, SIGABRT or SIGSEGV, most times)."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    good = root / "examples" / "pair1" / "a.jpg"
    broken = tmp_path / "broken.jpg"
    broken.write_bytes(good.read_bytes()[:1000])
    for command in (["register", good, broken, "-o", tmp_path / "pose.json"],
                    ["reconstruct", good, broken, good, "-o", tmp_path / "room.obj"]) * 2:
        proc = subprocess.run([sys.executable, "-m", "gprcli.cli", *map(str, command)], cwd=root,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 2, proc.stderr[-1500:]
        assert "the image is truncated" in proc.stdout + proc.stderr


def test_missing_weights_is_one_clear_error(pair, tmp_path):
    result = invoke("register", pair.a.image_path, pair.b.image_path, "--weights", tmp_path / "none.safetensors")
    assert result.exit_code == 2 and "no such weights file" in result.output


def test_unknown_method_and_mesh_suffix(pair, tiny_weights, tmp_path):
    assert invoke("register", pair.a.image_path, pair.b.image_path, "--method", "magic").exit_code == 2
    result = invoke("reconstruct", pair.a.image_path, pair.b.image_path, "-o", tmp_path / "room.stl")
    assert result.exit_code == 2 and ".obj" in result.output


def test_register_refuses_two_real_rooms_that_look_different(zind_sample, tmp_path):
    """pano_21 against a closet (pano_29) of the sample: 6 SIFT matches fit a pose by chance, enough for
    a margin that geometry alone would keep, and the appearance says the rooms differ."""
    panos = zind_sample / "000" / "panos"
    out = tmp_path / "pose.json"
    result = invoke("register", panos / "floor_01_partial_room_14_pano_21.jpg",
                    panos / "floor_01_partial_room_02_pano_29.jpg", "-o", out)
    assert result.exit_code == 3, result.output
    doc = json.loads(out.read_text())
    assert doc["status"] == "failed" and "do not look like one room" in doc["reason"]
    assert doc["appearance_similarity"] < 0.6


def test_eval_oracle_on_the_zind_sample(zind_sample, tmp_path):
    report = tmp_path / "report.json"
    csv = tmp_path / "pairs.csv"
    # The raw outline: ground truth through the chain must come back nearly exact.
    result = invoke("eval", "--zind", zind_sample, "--method", "oracle", "--layout", "raw", "--report", report,
                    "--csv", csv)
    assert result.exit_code == 0, result.output
    summary = json.loads(report.read_text())
    expected = len(find_pairs(load_root(zind_sample)))  # every pair whose two images are on disk
    assert expected >= 18
    assert summary["pairs"] == expected and summary["failed"] == 0
    assert summary["R_mAA@5"] >= 0.99 and summary["T_mAA@5"] >= 0.99
    assert summary["iou2d_visible"] >= 0.97
    assert len(csv.read_text().strip().splitlines()) == expected + 1
    # The default wall fit gives up some of the annotation's small detail, not the room.
    result = invoke("eval", "--zind", zind_sample, "--method", "oracle", "--report", report)
    assert result.exit_code == 0, result.output
    assert json.loads(report.read_text())["iou2d_visible"] >= 0.92


def test_eval_oracle_registers_every_annotated_pair_of_the_sample(zind_sample, tmp_path):
    """Exact correspondences fix the pose even when they lie on one wall or are only a few."""
    report = tmp_path / "report.json"
    result = invoke("eval", "--zind", zind_sample, "--method", "oracle", "--no-require-images", "--report", report)
    assert result.exit_code == 0, result.output
    summary = json.loads(report.read_text())
    assert summary["pairs"] == len(find_pairs(load_root(zind_sample, require_images=False)))
    assert summary["failed"] == 0 and summary["T_mAA@5"] >= 0.99


def test_eval_oracle_on_a_synthetic_tour(synth_tour, tmp_path):
    report = tmp_path / "report.json"
    result = invoke("eval", "--zind", synth_tour, "--method", "oracle", "--report", report)
    assert result.exit_code == 0, result.output
    summary = json.loads(report.read_text())
    assert summary["pairs"] >= 1 and summary["R_mAA@5"] >= 0.99
    # The oracle answers every pair, and right; the table runs from no threshold up.
    answering = summary["answering"]
    assert list(answering)[0] == "0.00" and "0.50" in answering and "0.90" in answering
    assert answering["0.00"]["all"] == {"pairs": summary["pairs"], "answered": summary["pairs"],
                                        "right": summary["pairs"]}
    for kinds in answering.values():
        assert sum(kinds[k]["pairs"] for k in kinds if k != "all") == summary["pairs"]
        assert all(row["right"] <= row["answered"] <= row["pairs"] for row in kinds.values())
    assert "answered and right" in result.output


def test_synth_writes_tours(tmp_path):
    result = invoke("synth", tmp_path / "out", "--tours", 1, "--seed", 3, "--size", "128x64")
    assert result.exit_code == 0, result.output
    assert len(load_tour(next((tmp_path / "out").iterdir()))) >= 2
    assert invoke("synth", tmp_path / "bad", "--size", "100x100").exit_code == 2


def test_train_two_steps_then_resume(synth_tour, tmp_path):
    pytest.importorskip("torch")
    model = json.dumps({k: v for k, v in __import__("tests.conftest", fromlist=["x"]).TINY_MODEL.items()})
    run = tmp_path / "run"
    args = ["train", "--data", synth_tour, "--val-data", synth_tour, "--out", run, "--batch-size", 1,
            "--val-every", 2, "--val-pairs", 1, "--model", model, "--workers", 0]
    result = invoke(*args, "--steps", 2)
    assert result.exit_code == 0, result.output
    assert (run / "best.safetensors").exists() and (run / "optimizer.pt").exists()
    lines = [json.loads(x) for x in (run / "log.jsonl").read_text().splitlines()]
    assert any("val" in x for x in lines) and all(np.isfinite(x["total"]) for x in lines if "total" in x)
    result = invoke(*args, "--steps", 3, "--resume")
    assert result.exit_code == 0, result.output
    from gprcli.model.checkpoint import read_checkpoint

    assert read_checkpoint(run / "last.safetensors")[2]["step"] == 3
    result = invoke(*args, "--steps", 1, "--init", run / "last.safetensors", "--out", tmp_path / "head",
                    "--train-only", "boundary_head", "--train-only", "covisibility_head")
    assert result.exit_code == 0, result.output
    result = invoke(*args, "--steps", 1, "--out", tmp_path / "bad", "--train-only", "head")
    assert result.exit_code != 0 and "no part head" in result.output


def test_register_auto_picks_a_method_and_says_which(pair, tiny_weights, oracle_predict, tmp_path):
    out = tmp_path / "pose.json"
    result = invoke("register", pair.a.image_path, pair.b.image_path, "-o", out, "--weights", tiny_weights,
                    "--method", "auto")
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    assert doc["method"] == "auto" and "rotation_from" in doc
    rot = doc["a_from_b"]["rotation_deg"]
    assert abs((rot - pair.a_from_b.rotation_deg + 180) % 360 - 180) < 1.0


def test_register_refines_with_the_images_unless_told_not_to(tmp_path):
    examples = Path(__file__).resolve().parents[1] / "examples" / "pair1"
    docs = {}
    for flag in ("--refine", "--no-refine"):
        out = tmp_path / f"{flag}.json"
        result = invoke("register", examples / "a.jpg", examples / "b.jpg", "-o", out, "--method", "gprnet", flag)
        assert result.exit_code == 0, result.output
        docs[flag] = json.loads(out.read_text())
    assert docs["--refine"]["rotation_snapped"] is True and docs["--refine"]["direction_from_sift"] is True
    assert "rotation_snapped" not in docs["--no-refine"]
    assert docs["--refine"]["a_from_b"] != docs["--no-refine"]["a_from_b"]


def test_layout_refines_the_floor_on_the_image_unless_told_not_to(tmp_path):
    from gprcli.export import read_room_json

    image = Path(__file__).resolve().parents[1] / "examples" / "pair2" / "a.jpg"
    rooms = {}
    for flag in ("--refine", "--no-refine"):
        mesh = tmp_path / flag.strip("-") / "room.obj"
        result = invoke("layout", image, "-o", mesh, flag)
        assert result.exit_code == 0, result.output
        rooms[flag] = read_room_json(mesh.with_suffix(".json")).polygon
    refined, network = rooms["--refine"], rooms["--no-refine"]
    assert refined.shape != network.shape or not np.allclose(refined, network)


def _wall_counts(stem: Path) -> tuple[int, int, int, int]:
    """(SVG length labels, DXF DIMENSIONs, room JSON edges that are walls, room JSON polygon vertices) of the
    plan files at ``stem``."""
    import xml.etree.ElementTree as ET

    import ezdxf

    svg = ET.parse(stem.with_suffix(".svg")).getroot()
    labels = [t for t in svg.iter("{http://www.w3.org/2000/svg}text") if t.get("class") == "wall-length"]
    dims = ezdxf.readfile(stem.with_suffix(".dxf")).modelspace().query('DIMENSION[layer=="DIMENSIONS"]')
    room = json.loads(stem.with_suffix(".json").read_text())
    assert len(room["edge_kinds"]) == len(room["polygon"])
    return len(labels), len(dims), room["edge_kinds"].count("wall"), len(room["polygon"])


@pytest.mark.ifc
def test_reconstruct_dimensions_every_wall_and_writes_ifc(pair, tiny_weights, oracle_predict, tmp_path):
    ifcopenshell = needs_ifcopenshell()
    mesh, model = tmp_path / "out" / "room.obj", tmp_path / "out" / "room.ifc"
    result = invoke("reconstruct", pair.a.image_path, pair.b.image_path, "-o", mesh, "--weights", tiny_weights,
                    "--ifc", model, "--wall-thickness", 0.2)
    assert result.exit_code == 0, result.output
    assert f"wrote {model}" in result.output
    labels, dims, walls, corners = _wall_counts(mesh)
    assert labels == dims == walls and corners >= walls >= 4
    ifc = ifcopenshell.open(str(model))
    assert len(ifc.by_type("IfcWall")) == walls and len(ifc.by_type("IfcSpace")) == 1


@pytest.mark.ifc
def test_layout_writes_an_ifc_model_as_output_and_a_preview(pair, tiny_weights, oracle_predict, tmp_path):
    ifcopenshell = needs_ifcopenshell()
    model, preview = tmp_path / "room.ifc", tmp_path / "preview.png"
    result = invoke("layout", pair.a.image_path, "-o", model, "--weights", tiny_weights, "--preview", preview)
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["room.ifc", "room.svg", "room.dxf", "room.json", "preview.png"])
    labels, dims, walls, corners = _wall_counts(model)
    assert labels == dims == walls == len(ifcopenshell.open(str(model)).by_type("IfcWall")) and walls <= corners
    image = cv2.imread(str(preview))
    assert image is not None and image.shape[1] == 1024 and image.shape[0] > 512  # panorama over plan


@pytest.mark.parametrize(
    "args",
    [
        lambda p, d: ["layout", p.a.image_path, "-o", d / "room.obj", "--ifc", d / "room.ifc"],
        lambda p, d: ["layout", p.a.image_path, "-o", d / "room.ifc"],
        lambda p, d: ["reconstruct", p.a.image_path, p.b.image_path, "-o", d / "room.ifc"],
    ],
    ids=["layout-ifc", "layout-o-ifc", "reconstruct-o-ifc"],
)
def test_ifc_without_ifcopenshell_is_one_line_before_any_work(args, pair, tiny_weights, no_long_work,
                                                             without_ifcopenshell, tmp_path):
    result = invoke(*args(pair, tmp_path), "--weights", tiny_weights)
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == ['error: IFC export needs IfcOpenShell: pip install "gprcli[ifc]"']
    assert list(tmp_path.iterdir()) == []


@pytest.mark.ifc
def test_an_ifc_path_that_is_a_directory_exits_2_before_any_work(pair, tiny_weights, no_long_work, tmp_path):
    needs_ifcopenshell()
    (tmp_path / "room.ifc").mkdir()
    result = invoke("layout", pair.a.image_path, "-o", tmp_path / "room.obj", "--ifc", tmp_path / "room.ifc",
                    "--weights", tiny_weights)
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [f"error: {tmp_path / 'room.ifc'}: is a directory, not a file"]


def test_a_bad_output_suffix_names_the_ifc_choice(pair, tiny_weights, tmp_path):
    result = invoke("layout", pair.a.image_path, "-o", tmp_path / "room.stl", "--weights", tiny_weights)
    assert result.exit_code == 2 and ".obj" in result.output and ".ifc" in result.output
