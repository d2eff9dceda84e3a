"""GPR-Net network: config, positional encoding, output shapes and ranges, query independence, predict."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from gprcli.errors import InputError
from gprcli.geometry import equirect
from gprcli.model import GPRNet, ModelConfig, PredictionTensors, predict
from gprcli.model.gprnet import grid_coordinates, lin_sine
from gprcli.types import Prediction

TINY = dict(num_queries=32, num_encoder_layers=1, num_decoder_layers=1, d_model=32, nhead=4,
            dim_feedforward=64, dropout=0.0, image_height=64, image_width=128)


@pytest.fixture(scope="module")
def model() -> GPRNet:
    torch.manual_seed(0)
    return GPRNet(ModelConfig(**TINY)).eval()


def _images(batch: int = 2, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return torch.rand(batch, 3, 64, 128, generator=g), torch.rand(batch, 3, 64, 128, generator=g)


# ---------------------------------------------------------------- config
def test_config_defaults_and_round_trip():
    config = ModelConfig()
    assert (config.backbone, config.d_model, config.nhead, config.dim_feedforward) == ("efficientnet-lite0", 256,
                                                                                       8, 1024)
    assert (config.num_encoder_layers, config.num_decoder_layers, config.num_queries) == (3, 3, 256)
    assert ModelConfig.from_dict(ModelConfig(**TINY).to_dict()) == ModelConfig(**TINY)
    assert ModelConfig.from_dict({"dropout": 0}).dropout == 0.0


def test_config_rejects_unknown_keys_and_bad_values():
    with pytest.raises(InputError, match="unknown key.*'d_modle'"):
        ModelConfig.from_dict({"d_modle": 128})
    with pytest.raises(InputError, match="nhead must be an integer"):
        ModelConfig.from_dict({"nhead": "8"})
    with pytest.raises(InputError, match="pretrained must be a boolean"):
        ModelConfig.from_dict({"pretrained": 1})
    with pytest.raises(InputError, match="multiple of 4 and of nhead"):
        ModelConfig(d_model=36, nhead=8)
    with pytest.raises(InputError, match="unknown backbone"):
        ModelConfig(backbone="vgg")
    with pytest.raises(InputError, match="2:1"):
        ModelConfig(image_height=64, image_width=160)


# ---------------------------------------------------------------- positional encoding
def test_lin_sine_known_values():
    enc = lin_sine(torch.tensor([0.5]), 2)
    expected = [math.sin(0.5 * math.pi), math.sin(math.pi), math.cos(0.5 * math.pi), math.cos(math.pi)]
    torch.testing.assert_close(enc[0], torch.tensor(expected), atol=1e-6, rtol=0)


def test_convention_cyclic_x_encoding_wraps_at_the_seam():
    u = torch.tensor([0.01, 0.99, 0.25])
    cyc = lin_sine(torch.cat([u, u + 1.0]), 16, cyclic=True)
    torch.testing.assert_close(cyc[:3], cyc[3:], atol=1e-4, rtol=0)
    # similarity depends on the cyclic distance: 0.01 and 0.99 are neighbours across the seam
    assert float(cyc[0] @ cyc[1]) > float(cyc[0] @ cyc[2])
    lin = lin_sine(u, 16)  # COTR's lin_sine: neighbours across the seam look unrelated
    assert float(lin[0] @ lin[1]) < 0.25 * float(cyc[0] @ cyc[1])


def test_grid_coordinates_use_receptive_field_centres():
    # Lite0: cell j over input pixel 31 + 32 j of a 512-wide image -> u = (31.5 + 32 j) / 512
    x = grid_coordinates(16, 31.0, 32, 512)
    torch.testing.assert_close(x[[0, 15]], torch.tensor([31.5 / 512, (31.5 + 480) / 512]))


# ---------------------------------------------------------------- forward
def test_forward_shapes_and_ranges(model):
    a, b = _images()
    with torch.no_grad():
        out = model(a, b)
    assert isinstance(out, PredictionTensors)
    for name in ("ceiling_v", "floor_v", "correspondence", "covisibility_logit", "floor_depth", "ceiling_depth"):
        assert getattr(out, name).shape == (2, 2, 32), name
    assert out.ceiling_height.shape == (2, 2) and out.correspondence_vec.shape == (2, 2, 32, 2)
    torch.testing.assert_close(out.u, torch.from_numpy(equirect.column_centres(32)).float())
    assert bool(((out.ceiling_v > -1) & (out.ceiling_v < 0)).all())
    assert bool(((out.floor_v > 0) & (out.floor_v < 1)).all())
    assert bool(((out.correspondence >= 0) & (out.correspondence < 1)).all())
    assert bool(((out.covisibility > 0) & (out.covisibility < 1)).all())
    assert bool((out.floor_depth > 0).all() and (out.ceiling_height > 1).all())


def test_depths_follow_the_equirect_geometry(model):
    with torch.no_grad():
        out = model(*_images())
    height = equirect.ceiling_height_from_boundaries(out.ceiling_v, out.floor_v)
    torch.testing.assert_close(out.ceiling_height, height)
    torch.testing.assert_close(out.floor_depth, equirect.boundary_v_to_depth(out.floor_v, 1.0))
    torch.testing.assert_close(out.ceiling_depth,
                               equirect.boundary_v_to_depth(out.ceiling_v, (height - 1.0)[..., None]))


def test_queries_are_answered_independently(model):
    """No query self-attention: a column's answer does not depend on which other columns are asked."""
    a, b = _images(batch=1)
    with torch.no_grad():
        memory = model.encode(a, b)
        full = model.decode_columns(memory)
        single = model.decode(memory, full.u[5:6], 1)
        shifted = model.decode(memory, full.u[5:6] + 1.0, 1)  # u wraps cyclically
    torch.testing.assert_close(single.floor_v[0, 0], full.floor_v[0, 1, 5])
    torch.testing.assert_close(single.correspondence[0, 0], full.correspondence[0, 1, 5])
    torch.testing.assert_close(shifted.floor_v, single.floor_v)


def test_views_are_distinguished(model):
    """Swapping the inputs swaps the views (same weights), it does not give the same answer."""
    a, b = _images(batch=1)
    with torch.no_grad():
        ab, ba = model(a, b), model(b, a)
    assert float((ab.floor_v[:, 0] - ba.floor_v[:, 0]).abs().max()) > 0


def test_bad_images_raise_input_error(model):
    a, _ = _images(batch=1)
    with pytest.raises(InputError, match="2:1"):
        model(a[..., :96], a[..., :96])
    with pytest.raises(InputError, match="one shape"):
        model(a, a[:, :1])


# ---------------------------------------------------------------- predict
def test_predict_returns_numpy_prediction_and_restores_mode():
    torch.manual_seed(0)
    net = GPRNet(ModelConfig(**{**TINY, "dropout": 0.1})).train()
    rng = np.random.default_rng(0)
    image_a, image_b = rng.random((64, 128, 3), dtype=np.float32), rng.random((64, 128, 3), dtype=np.float32)
    p1 = predict(net, image_a, image_b)
    p2 = predict(net, image_a, torch.from_numpy(image_b).permute(2, 0, 1))
    assert isinstance(p1, Prediction) and net.training
    assert p1.u.shape == (32,) and p1.floor_v.shape == (2, 32) and p1.floor_v.dtype == np.float64
    np.testing.assert_allclose(p1.floor_v, p2.floor_v, atol=1e-6)  # eval mode: dropout off, deterministic
    assert np.all((p1.covisibility > 0) & (p1.covisibility < 1))
    with pytest.raises(InputError, match="RGB panorama"):
        predict(net, image_a[..., :1], image_b)


@pytest.mark.parametrize("layers", [0, 1])
def test_an_added_open_boundary_head_starts_as_the_boundary_head(model, layers):
    """``with_open_boundary`` keeps every weight and starts the new head (and its own last decoder layer)
    as a copy: the same boundaries; the open head's outputs reach the numpy prediction, and a swap
    exchanges them with the views."""
    from gprcli.model.gprnet import with_open_boundary

    grown = with_open_boundary(model, layers).eval()
    assert grown.config.open_boundary and grown.config.open_layers == layers and not model.config.open_boundary
    a, b = _images(1)
    with torch.no_grad():
        out, before = grown(a, b), model(a, b)
        assert torch.equal(out.floor_v, before.floor_v) and torch.equal(out.open_floor_v, out.floor_v)
        assert torch.equal(out.open_ceiling_v, out.ceiling_v)
        grown.open_boundary_head.layers[-1].bias.add_(1.0)
        moved = grown(a, b)
    assert torch.equal(moved.floor_v, before.floor_v) and not torch.equal(moved.open_floor_v, before.floor_v)
    pred = predict(grown, a[0], b[0])
    np.testing.assert_array_equal(pred.swapped().open_floor_v, pred.open_floor_v[::-1])
    assert predict(model, a[0], b[0]).open_floor_v is None


def test_frozen_backbone_batchnorm_stays_in_eval_mode():
    net = GPRNet(ModelConfig(**TINY)).train()
    bns = [m for m in net.backbone.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    assert bns and not any(m.training for m in bns) and net.decoder.training
    net2 = GPRNet(ModelConfig(**{**TINY, "freeze_backbone_bn": False})).train()
    assert all(m.training for m in net2.backbone.modules() if isinstance(m, torch.nn.BatchNorm2d))
