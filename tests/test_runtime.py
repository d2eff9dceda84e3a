"""Inference on ONNX Runtime: the shipped exports belong to the shipped weights and give torch's numbers;
an export round trip; runtime choice and its errors; a cold `gpr register` that never imports torch."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gprcli.errors import InputError
from gprcli.estimate import DEFAULT_WEIGHTS, Estimator
from gprcli.geometry.pose import Pose
from gprcli.runtime import load_describer, load_network
from gprcli.runtime.files import SHA_KEY, appearance_path, file_sha256, part_paths

ort = pytest.importorskip("onnxruntime")
ROOT = Path(__file__).resolve().parents[1]
# ONNX Runtime and torch sum in other orders: float32 rounding, measured below 3e-5 on the shipped network's
# outputs (ceiling and floor v, correspondence u, covisibility) for rendered and real panoramas.
TOLERANCE = 1e-4


@pytest.fixture(scope="module")
def rooms():
    from tests.registration.test_verifier import GT, render_square_room

    return render_square_room(Pose.identity(), 512), render_square_room(GT, 512)


def _inputs(network, rooms):
    from gprcli.image import resize_panorama

    return [resize_panorama(r, network.input_size) for r in rooms]


def _assert_same_prediction(a, b, tolerance=TOLERANCE):
    np.testing.assert_array_equal(a.u, b.u)
    for field in ("ceiling_v", "floor_v", "covisibility", "open_ceiling_v", "open_floor_v"):
        if getattr(b, field) is None:
            assert getattr(a, field) is None, field
            continue
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), atol=tolerance, err_msg=field)
    cyclic = (a.correspondence - b.correspondence + 0.5) % 1.0 - 0.5
    assert np.abs(cyclic).max() < tolerance


def test_the_shipped_exports_are_of_the_shipped_weights():
    """Retraining without exporting again fails here, not on a user's machine (the runtime would fall back
    to torch, or refuse without it)."""
    sha = file_sha256(DEFAULT_WEIGHTS)
    for path in part_paths(DEFAULT_WEIGHTS).values():
        meta = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).get_modelmeta()
        assert meta.custom_metadata_map[SHA_KEY] == sha, f"{path.name}: export it again"
    assert appearance_path().is_file()


def test_onnx_and_torch_give_the_same_prediction(rooms):
    pytest.importorskip("torch")
    onnx, torch_ = load_network(DEFAULT_WEIGHTS, "onnx"), load_network(DEFAULT_WEIGHTS, "torch")
    assert (onnx.runtime, torch_.runtime) == ("onnx", "torch") and onnx.input_size == torch_.input_size
    a, b = _inputs(onnx, rooms)
    maps_onnx = onnx.backbone_maps(a)
    maps_torch = torch_.backbone_maps(a).numpy()
    assert maps_onnx.shape == maps_torch.shape
    np.testing.assert_allclose(maps_onnx, maps_torch, atol=TOLERANCE * np.abs(maps_torch).max())
    _assert_same_prediction(onnx.predict_from_maps(maps_onnx, onnx.backbone_maps(b)),
                            torch_.predict_from_maps(torch_.backbone_maps(a), torch_.backbone_maps(b)))


def test_onnx_and_torch_register_a_pair_alike(rooms):
    pytest.importorskip("torch")
    estimates = [Estimator("auto", runtime=r).estimate(*_inputs(load_network(DEFAULT_WEIGHTS, r), rooms),
                                                        *rooms) for r in ("onnx", "torch")]
    onnx, torch_ = (e.registration for e in estimates)
    assert onnx.ok and torch_.ok
    assert onnx.a_from_b.rotation_deg == pytest.approx(torch_.a_from_b.rotation_deg, abs=1e-3)
    np.testing.assert_allclose(onnx.a_from_b.t, torch_.a_from_b.t, atol=1e-3)
    assert onnx.confidence == pytest.approx(torch_.confidence, abs=1e-3)


def test_the_appearance_network_agrees_with_torch(rooms):
    """Its weights are ImageNet's float32 rounded to float16: the similarity moves by less than 2e-3 (the cue
    weighs 0.03 of similarity as one unit of log-odds)."""
    pytest.importorskip("torch")
    from gprcli.registration.appearance import AppearanceConfig, describe, similarity

    config = AppearanceConfig()
    size = (config.width, config.width // 2)
    onnx, torch_ = load_describer("onnx", size), load_describer("torch", size)
    assert onnx.runtime == "onnx" and torch_.runtime == "torch"
    noise = np.random.default_rng(0).random(rooms[0].shape).astype(np.float32)
    pairs = [(rooms[0], rooms[1]), (rooms[0], noise)]
    for a, b in pairs:
        got = similarity(describe(onnx, a, config), describe(onnx, b, config))
        want = similarity(describe(torch_, a, config), describe(torch_, b, config))
        assert got == pytest.approx(want, abs=2e-3)
    with pytest.raises(InputError, match="takes 1024x512"):
        load_describer("onnx", (256, 128))
    assert load_describer("auto", (256, 128)).runtime == "torch"


def test_export_round_trip(tiny_weights, tmp_path, rooms):
    """A checkpoint exported, read back on ONNX Runtime: torch's numbers; ``auto`` takes the export."""
    pytest.importorskip("onnxscript")
    from gprcli.runtime.export import export_network

    weights = tmp_path / tiny_weights.name
    shutil.copy(tiny_weights, weights)
    assert load_network(weights, "auto").runtime == "torch"  # no export yet
    with pytest.raises(InputError, match="no ONNX backbone"):
        load_network(weights, "onnx")
    paths = export_network(weights)
    assert paths == part_paths(weights) and all(p.is_file() for p in paths.values())
    onnx, torch_ = load_network(weights, "auto"), load_network(weights, "torch")
    assert onnx.runtime == "onnx" and onnx.input_size == (128, 64)
    a, b = _inputs(onnx, rooms)
    _assert_same_prediction(onnx.predict_from_maps(onnx.backbone_maps(a), onnx.backbone_maps(b)),
                            torch_.predict_from_maps(torch_.backbone_maps(a), torch_.backbone_maps(b)))
    with pytest.raises(InputError, match="takes 128x64"):
        onnx.backbone_maps(rooms[0])


def test_export_of_an_open_boundary_head(tiny_weights, tmp_path, rooms):
    """A network with an open boundary head exports it as two more outputs, read back as torch's."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("onnxscript")
    from gprcli.model.checkpoint import load_checkpoint, save_checkpoint
    from gprcli.model.gprnet import with_open_boundary
    from gprcli.runtime.export import export_network

    model = with_open_boundary(load_checkpoint(tiny_weights)[0])
    with torch.no_grad():
        model.open_boundary_head.layers[-1].bias.add_(0.5)  # the two heads differ
    weights = tmp_path / "open.safetensors"
    save_checkpoint(weights, model)
    export_network(weights)
    onnx, torch_ = load_network(weights, "onnx"), load_network(weights, "torch")
    a, b = _inputs(onnx, rooms)
    got = onnx.predict_from_maps(onnx.backbone_maps(a), onnx.backbone_maps(b))
    _assert_same_prediction(got, torch_.predict_from_maps(torch_.backbone_maps(a), torch_.backbone_maps(b)))
    assert got.open_floor_v is not None and np.abs(got.open_floor_v - got.floor_v).min() > 1e-3


def test_an_export_of_other_weights_is_not_used(tmp_path, tiny_weights):
    """The shipped network's export beside a checkpoint of the same name is stale: ``onnx`` refuses it,
    ``auto`` runs torch."""
    weights = tmp_path / DEFAULT_WEIGHTS.name
    shutil.copy(tiny_weights, weights)
    for path in part_paths(DEFAULT_WEIGHTS).values():
        shutil.copy(path, tmp_path / path.name)
    with pytest.raises(InputError, match="not the ONNX backbone"):
        load_network(weights, "onnx")
    assert load_network(weights, "auto").runtime == "torch"


def test_unknown_runtime_is_an_input_error():
    with pytest.raises(InputError, match="unknown runtime"):
        Estimator("auto", runtime="tensorflow")
    with pytest.raises(InputError, match="unknown runtime"):
        load_network(DEFAULT_WEIGHTS, "jax")


BLOCK_TORCH = """
import runpy, sys
class NoTorch:
    def find_spec(self, name, path=None, target=None):
        if name == "torch" or name.startswith("torch."):
            raise ImportError("torch is blocked")
sys.meta_path.insert(0, NoTorch())
sys.argv = ["gpr", *sys.argv[1:]]
try:
    runpy.run_module("gprcli.cli", run_name="__main__")
finally:
    assert "torch" not in sys.modules
"""


def test_register_runs_without_torch(tmp_path):
    """`gpr register` of the bundled pair with torch unimportable: ONNX Runtime does all the inference;
    what needs torch says so."""
    out = tmp_path / "pose.json"
    pair = [str(ROOT / "examples/pair1/a.jpg"), str(ROOT / "examples/pair1/b.jpg")]
    done = subprocess.run([sys.executable, "-c", BLOCK_TORCH, "register", *pair, "-o", str(out)],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert out.is_file() and "rotation" in done.stdout
    refused = subprocess.run([sys.executable, "-c", BLOCK_TORCH, "register", *pair, "--runtime", "torch"],
                             capture_output=True, text=True, cwd=ROOT)
    assert refused.returncode != 0 and "needs torch" in refused.stderr + refused.stdout
    training = subprocess.run([sys.executable, "-c", BLOCK_TORCH, "train", "--data", str(tmp_path), "--out",
                               str(tmp_path / "run")], capture_output=True, text=True, cwd=ROOT)
    assert training.returncode == 2 and "gpr train needs torch" in training.stderr + training.stdout
