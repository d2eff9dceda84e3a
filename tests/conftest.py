"""Fixtures shared by the whole test run: a tiny synthetic tour, a tiny random checkpoint, the ZInD sample."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

# Modules that exercise torch itself (the network's parts, checkpoints, training, the W/D/O detector): not
# collected where torch is not installed (the inference-only install, README "Install without torch").
NEEDS_TORCH = [
    "geometry/test_equirect.py", "model/test_backbone.py", "model/test_checkpoint.py", "model/test_gprnet.py",
    "model/test_losses.py", "test_train.py", "test_weights.py", "wdo/test_model.py", "wdo/test_shipped.py",
]
TORCH = importlib.util.find_spec("torch") is not None
collect_ignore = [] if TORCH else NEEDS_TORCH


def pytest_terminal_summary(terminalreporter):
    if not TORCH:
        terminalreporter.write_line(f"torch is not installed: the {len(NEEDS_TORCH)} test modules that exercise "
                                    f"it were not collected ({', '.join(NEEDS_TORCH)})")


SAMPLE = Path(__file__).resolve().parents[2] / "shared" / "zind_sample"
TINY_MODEL = dict(
    num_queries=32, num_encoder_layers=1, num_decoder_layers=1, d_model=64, nhead=4,
    dim_feedforward=128, dropout=0.0, image_height=64, image_width=128,
)


@pytest.fixture(scope="session")
def zind_sample() -> Path:
    if not (SAMPLE / "000" / "zind_data.json").exists():
        pytest.skip("the ZInD sample (../shared/zind_sample) is not here")
    return SAMPLE


@pytest.fixture(scope="session")
def synth_tour(tmp_path_factory) -> Path:
    """One synthetic ZInD-format tour at 256x128 (seed 7)."""
    from gprcli.data.synth import synthesize

    out = tmp_path_factory.mktemp("synth")
    return synthesize(out, 1, seed=7, size=(256, 128))[0]


@pytest.fixture(scope="session")
def tiny_weights(tmp_path_factory) -> Path:
    """A randomly initialised tiny GPR-Net checkpoint (128x64 input, 32 columns)."""
    torch = pytest.importorskip("torch")
    from gprcli.model.checkpoint import save_checkpoint
    from gprcli.model.gprnet import GPRNet, ModelConfig

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("weights") / "tiny.safetensors"
    save_checkpoint(path, GPRNet(ModelConfig(**TINY_MODEL)).eval())
    return path


@pytest.fixture()
def without_ifcopenshell(monkeypatch):
    """IfcOpenShell made unimportable, as on a machine without the ``ifc`` extra."""
    import sys

    from gprcli.export.ifc import _API_MODULES

    for name in ("ifcopenshell", "ifcopenshell.api", *(f"ifcopenshell.api.{m}" for m in _API_MODULES)):
        monkeypatch.setitem(sys.modules, name, None)
