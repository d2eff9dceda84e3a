import pytest
import torch

from gprcli.errors import InputError
from gprcli.wdo.model import (
    TAP_CHANNELS,
    TAP_STRIDES,
    WDOConfig,
    WDONet,
    load_wdo,
    resample_columns,
    save_wdo,
)


def maps(batch: int = 2, height: int = 64) -> list[torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return [torch.randn(batch, c, height // s, 2 * height // s, generator=g) for c, s in zip(TAP_CHANNELS, TAP_STRIDES, strict=True)]


def test_shapes_and_checkpoint_round_trip(tmp_path):
    config = WDOConfig(image_height=64, image_width=128, columns=32, reduce=4, width=8, dilations=(1, 2))
    model = WDONet(config).eval()
    x = maps()
    logits, log_distance = model(x)
    assert logits.shape == (2, 4, 32) and log_distance.shape == (2, 32)
    save_wdo(tmp_path / "w.safetensors", model, {"note": 1})
    loaded, extra = load_wdo(tmp_path / "w.safetensors")
    assert extra == {"note": 1} and loaded.config == config
    assert torch.allclose(loaded(x)[0], logits, atol=0.05)  # float16 weights
    assert torch.allclose(loaded(x)[1], log_distance, atol=0.05)


def test_turning_the_maps_turns_the_columns():
    # Circular everywhere: a turn of the maps by one stride-32 cell turns the output by columns / cells.
    config = WDOConfig(image_height=64, image_width=128, columns=32, reduce=4, width=8, dilations=(1, 2))
    model = WDONet(config).eval()
    x = maps()
    turned = [torch.roll(m, 32 // s, dims=-1) for m, s in zip(x, TAP_STRIDES, strict=True)]
    for out, out_turned in zip(model(x), model(turned), strict=True):
        assert torch.allclose(torch.roll(out, 32 // 4, dims=-1), out_turned, atol=1e-5)


def test_resample_columns_reads_each_cell_at_its_own_u():
    x = torch.arange(4.0).view(1, 1, 4)  # stride 32 over 128 px: cell j at pixel 32 j + 31
    out = resample_columns(x, 32, 128, 128)
    assert out[0, 0, 31].item() == pytest.approx(0.0, abs=1e-6)  # column c's centre is pixel c
    assert out[0, 0, 63].item() == pytest.approx(1.0)
    assert out[0, 0, 47].item() == pytest.approx(0.5)


def test_bad_checkpoint_and_config(tmp_path):
    with pytest.raises(InputError):
        load_wdo(tmp_path / "missing.safetensors")
    (tmp_path / "bad.safetensors").write_bytes(b"not a checkpoint")
    with pytest.raises(InputError):
        load_wdo(tmp_path / "bad.safetensors")
    with pytest.raises(InputError):
        WDOConfig(image_height=100, image_width=200)
    with pytest.raises(InputError):
        WDOConfig.from_dict({"colums": 3})
