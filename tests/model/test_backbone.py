"""Backbones: published weights load strictly, Lite0 classifies a cat, panorama padding is yaw-equivariant."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from skimage.data import chelsea

from gprcli.errors import InputError
from gprcli.model.backbone import (
    EfficientNetLite0,
    ResNet50,
    _same_pads,
    build_backbone,
    lite0_weights_path,
    load_state_dict_file,
)

IMAGENET_CATS = range(281, 286)  # tabby, tiger cat, Persian, Siamese, Egyptian cat


def _params(module: torch.nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def test_lite0_package_weights_load_strictly():
    state = load_state_dict_file(lite0_weights_path())
    model = EfficientNetLite0()
    model.load_state_dict(state, strict=True)
    assert len(state) == 296
    assert _params(model) == 4_652_008


def test_lite0_trunk_size_and_stride32_map():
    backbone = build_backbone("efficientnet-lite0", circular=True).eval()
    assert _params(backbone) == 2_958_848
    assert backbone.out_channels == 320 and backbone.stride == 32
    with torch.no_grad():
        out = backbone(torch.rand(1, 3, 256, 512))
    assert out.shape == (1, 320, 8, 16)


def test_lite0_head_conv_option_reports_1280_channels():
    backbone = build_backbone("efficientnet-lite0", head_conv=True).eval()
    with torch.no_grad():
        assert backbone(torch.rand(1, 3, 64, 128)).shape == (1, 1280, 2, 4)
    assert backbone.out_channels == 1280


def test_lite0_imagenet_weights_classify_chelsea_as_cat():
    model = EfficientNetLite0(include_head=True, include_top=True, circular=False)
    model.load_state_dict(load_state_dict_file(lite0_weights_path()), strict=True)
    model.eval()
    image = chelsea().astype(np.float32) / 255.0  # (300, 451, 3) RGB
    h, w = image.shape[:2]
    scale = 256 / min(h, w)
    image = cv2.resize(image, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
    top, left = (image.shape[0] - 224) // 2, (image.shape[1] - 224) // 2
    x = torch.from_numpy(image[top:top + 224, left:left + 224]).permute(2, 0, 1)[None]
    with torch.no_grad():
        probs = model((x - 0.5) / 0.5).softmax(-1)[0]
    assert int(probs.argmax()) in IMAGENET_CATS
    assert float(probs[list(IMAGENET_CATS)].sum()) > 0.8


def test_tensorflow_same_padding_is_asymmetric_at_stride_2():
    assert _same_pads(64, 3, 2) == (0, 1)
    assert _same_pads(64, 5, 2) == (1, 2)
    assert _same_pads(64, 3, 1) == (1, 1)
    assert _same_pads(64, 5, 1) == (2, 2)


@pytest.mark.parametrize("name", ["efficientnet-lite0", "resnet50"])
def test_convention_circular_padding_is_yaw_equivariant(name):
    """Rolling the panorama by one stride (32 px) rolls the feature map by exactly one column."""
    torch.manual_seed(0)
    backbone = build_backbone(name, pretrained=name != "resnet50", circular=True).eval()
    x = torch.rand(1, 3, 64, 256)
    with torch.no_grad():
        f = backbone(x)
        f_rolled = backbone(torch.roll(x, 32, dims=-1))
    torch.testing.assert_close(f_rolled, torch.roll(f, 1, dims=-1), atol=1e-4, rtol=1e-4)


def test_zero_padding_is_not_yaw_equivariant():
    backbone = build_backbone("efficientnet-lite0", circular=False).eval()
    x = torch.rand(1, 3, 64, 256)
    with torch.no_grad():
        diff = backbone(torch.roll(x, 32, dims=-1)) - torch.roll(backbone(x), 1, dims=-1)
    assert float(diff.abs().max()) > 1e-3


def test_resnet50_torchvision_keys_and_user_weights(tmp_path):
    trunk = ResNet50()
    keys = set(trunk.state_dict())
    assert {"conv1.weight", "bn1.running_mean", "layer1.0.downsample.0.weight", "layer4.2.bn3.weight"} <= keys
    assert len(keys) == 318 and _params(trunk) == 23_508_032  # torchvision resnet50 minus fc
    torch.manual_seed(1)
    state = {k: torch.randn_like(v.float()).to(v.dtype) for k, v in ResNet50().state_dict().items()}
    state["fc.weight"], state["fc.bias"] = torch.zeros(1000, 2048), torch.zeros(1000)
    path = tmp_path / "resnet50.pth"
    torch.save(state, path)
    backbone = build_backbone("resnet50", weights=path)
    assert torch.equal(backbone.trunk.layer3[1].conv2.weight, state["layer3.1.conv2.weight"])
    assert backbone.out_channels == 2048


def test_mismatched_backbone_weights_are_refused(tmp_path):
    state = ResNet50().state_dict()
    del state["layer2.0.conv1.weight"]
    state["layer9.weight"] = torch.zeros(1)
    path = tmp_path / "bad.pth"
    torch.save(state, path)
    with pytest.raises(InputError, match=r"missing keys: layer2\.0\.conv1\.weight.*unexpected keys: layer9"):
        build_backbone("resnet50", weights=path)


def test_bad_backbone_requests_raise_input_error(tmp_path):
    with pytest.raises(InputError, match="unknown backbone"):
        build_backbone("vgg16")
    with pytest.raises(InputError, match="ships without weights"):
        build_backbone("resnet50", pretrained=True)
    with pytest.raises(InputError, match="no such weights file"):
        build_backbone("efficientnet-lite0", weights=tmp_path / "nope.pth")
    (tmp_path / "junk.pth").write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="not a readable state dict"):
        build_backbone("efficientnet-lite0", weights=tmp_path / "junk.pth")
