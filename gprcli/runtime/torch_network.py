"""GPR-Net and the appearance cue's network on torch, behind the same numpy interface as
:mod:`gprcli.runtime.onnx_network` (for training, export, and where ONNX Runtime or an export is missing)."""

from __future__ import annotations

import os

import numpy as np

from gprcli.types import Prediction


class TorchNetwork:
    """A :class:`gprcli.model.gprnet.GPRNet` (loaded from ``weights``, or ``model`` as it is)."""

    runtime = "torch"

    def __init__(self, weights: str | os.PathLike | None = None, model=None):
        if model is None:
            from gprcli.model.checkpoint import load_checkpoint

            model, _, _ = load_checkpoint(weights)
        self.model = model

    @property
    def input_size(self) -> tuple[int, int]:
        return self.model.config.image_width, self.model.config.image_height

    def backbone_maps(self, image: np.ndarray):
        """One panorama (H, W, 3) -> its backbone map (1, C, h, w), a torch tensor."""
        from gprcli.model.gprnet import backbone_maps

        return backbone_maps(self.model, image)

    def predict_from_maps(self, maps_a, maps_b) -> Prediction:
        from gprcli.model.gprnet import predict_from_maps

        return predict_from_maps(self.model, maps_a, maps_b)


def describer():
    """The appearance cue's network (:mod:`gprcli.registration.appearance`): the ImageNet EfficientNet-Lite0
    with its head conv, circular padding, in eval mode."""
    from gprcli.model.backbone import build_backbone

    return build_backbone("efficientnet-lite0", head_conv=True, circular=True).eval()


class TorchDescriber:
    """:func:`describer`'s network: (1, 3, H, W) float32 numpy -> features, at any 2:1 size."""

    runtime = "torch"
    size = None

    def __init__(self):
        self.network = describer()

    def __call__(self, batch: np.ndarray) -> np.ndarray:
        import torch

        with torch.inference_mode():
            return self.network(torch.from_numpy(np.ascontiguousarray(batch, dtype=np.float32))).numpy()
