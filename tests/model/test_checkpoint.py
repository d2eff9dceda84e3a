"""Checkpoints: bit-exact round trip, config and extra carried, mismatches refused with a message."""

from __future__ import annotations

import json

import pytest
import torch
from safetensors import safe_open
from safetensors.torch import save_file

from gprcli.errors import InputError
from gprcli.model import GPRNet, ModelConfig, load_checkpoint, save_checkpoint
from gprcli.model.checkpoint import FORMAT

TINY = dict(num_queries=16, num_encoder_layers=1, num_decoder_layers=1, d_model=32, nhead=4,
            dim_feedforward=64, dropout=0.0, image_height=64, image_width=128, pretrained=False)


@pytest.fixture(scope="module")
def model() -> GPRNet:
    torch.manual_seed(0)
    net = GPRNet(ModelConfig(**TINY))
    with torch.no_grad():  # non-trivial BatchNorm statistics too
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.normal_()
    return net.eval()


def test_round_trip_is_bit_exact(tmp_path, model):
    path = tmp_path / "ckpt.safetensors"
    save_checkpoint(path, model, model.config, {"epoch": 3, "val": {"iou": 0.8}})
    loaded, config, extra = load_checkpoint(path)
    assert config == model.config and extra == {"epoch": 3, "val": {"iou": 0.8}}
    ref, got = model.state_dict(), loaded.state_dict()
    assert ref.keys() == got.keys()
    assert all(torch.equal(ref[k], got[k]) and ref[k].dtype == got[k].dtype for k in ref)
    x = torch.rand(1, 3, 64, 128)
    with torch.no_grad():
        assert torch.equal(model(x, x).floor_v, loaded(x, x).floor_v)
    assert [p.name for p in tmp_path.iterdir()] == ["ckpt.safetensors"]  # atomic: no temporary left
    with safe_open(str(path), framework="pt") as f:
        meta = f.metadata()
    assert meta["format"] == FORMAT == "gprcli-ckpt/1"
    assert json.loads(meta["config"]) == model.config.to_dict()


def test_fp16_checkpoint_is_smaller_and_loads(tmp_path, model):
    full, half = tmp_path / "full.safetensors", tmp_path / "half.safetensors"
    save_checkpoint(full, model)
    save_checkpoint(half, model, fp16=True)
    assert half.stat().st_size < 0.6 * full.stat().st_size
    loaded, _, _ = load_checkpoint(half)
    w = loaded.boundary_head.layers[0].weight
    assert w.dtype == torch.float32
    torch.testing.assert_close(w, model.boundary_head.layers[0].weight.half().float(), atol=0, rtol=0)


def _rewrite(path, out, edit_tensors=None, edit_meta=None):
    with safe_open(str(path), framework="pt") as f:
        meta, tensors = f.metadata(), {k: f.get_tensor(k) for k in f.keys()}
    if edit_tensors:
        edit_tensors(tensors)
    if edit_meta:
        edit_meta(meta)
    save_file(tensors, str(out), metadata=meta)


def test_mismatched_tensors_are_refused_with_a_list(tmp_path, model):
    path = tmp_path / "ckpt.safetensors"
    save_checkpoint(path, model)

    def edit(t):
        del t["decoder_norm.weight"]
        t["surprise.weight"] = torch.zeros(2)
        t["input_proj.bias"] = torch.zeros(7)

    _rewrite(path, tmp_path / "bad.safetensors", edit_tensors=edit)
    with pytest.raises(InputError) as err:
        load_checkpoint(tmp_path / "bad.safetensors")
    msg = str(err.value)
    assert "missing keys: decoder_norm.weight" in msg and "unexpected keys: surprise.weight" in msg
    assert "input_proj.bias: file (7,) vs model (32,)" in msg


def test_other_config_is_refused(tmp_path, model):
    path = tmp_path / "ckpt.safetensors"
    save_checkpoint(path, model)

    def bigger(meta):
        meta["config"] = json.dumps({**json.loads(meta["config"]), "d_model": 64})

    _rewrite(path, tmp_path / "other.safetensors", edit_meta=bigger)
    with pytest.raises(InputError, match="shape mismatches"):
        load_checkpoint(tmp_path / "other.safetensors")

    def unknown(meta):
        meta["config"] = json.dumps({**json.loads(meta["config"]), "colour": "red"})

    _rewrite(path, tmp_path / "unknown.safetensors", edit_meta=unknown)
    with pytest.raises(InputError, match="unknown key.*'colour'"):
        load_checkpoint(tmp_path / "unknown.safetensors")


def test_bad_files_are_refused(tmp_path, model):
    path = tmp_path / "ckpt.safetensors"
    save_checkpoint(path, model)
    _rewrite(path, tmp_path / "v2.safetensors", edit_meta=lambda m: m.update(format="gprcli-ckpt/2"))
    with pytest.raises(InputError, match="checkpoint format 'gprcli-ckpt/2'"):
        load_checkpoint(tmp_path / "v2.safetensors")
    (tmp_path / "junk.safetensors").write_bytes(b"\x00" * 20)
    with pytest.raises(InputError, match="not a safetensors checkpoint"):
        load_checkpoint(tmp_path / "junk.safetensors")
    with pytest.raises(InputError, match="no such checkpoint"):
        load_checkpoint(tmp_path / "missing.safetensors")
    with pytest.raises(InputError, match="JSON"):
        save_checkpoint(tmp_path / "x.safetensors", model, extra={"f": object()})
    assert not (tmp_path / "x.safetensors").exists()
