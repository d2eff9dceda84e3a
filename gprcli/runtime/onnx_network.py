"""GPR-Net and the appearance cue's network on ONNX Runtime: numpy in, numpy out, no torch.

The files come from :mod:`gprcli.runtime.export`; a network is made only from files exported from the very
checkpoint asked for (the SHA-256 in their metadata), so a retrained checkpoint never runs with stale ONNX.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gprcli.errors import InputError
from gprcli.geometry.equirect import column_centres
from gprcli.runtime.files import OPEN_OUTPUTS, PAIR_OUTPUTS, PART_KEY, SHA_KEY, file_sha256, part_paths
from gprcli.types import Prediction


def available() -> bool:
    """Whether ONNX Runtime is installed."""
    try:
        import onnxruntime  # noqa: F401
    except ImportError:
        return False
    return True


def inference_session(path: str | os.PathLike):
    """An ONNX Runtime ``InferenceSession`` on ``path``, on the CPU, quiet (errors only), one thread per core.

    Its threads do not spin between runs: spinning, the backbone's threads held the cores while the pair
    part ran, and a new pair's forward took 179 ms instead of 106 ms. Memory patterns are off: the same
    speed, and six views' reconstruction peaked 120 MB lower (``python bench/multiview.py``)."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.log_severity_level = 3
    options.intra_op_num_threads = os.cpu_count() or 1
    options.enable_mem_pattern = False
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    try:
        return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as err:  # noqa: BLE001 - onnxruntime raises its own, undocumented types
        raise InputError(f"{path}: not a readable ONNX model ({err})") from err


def metadata(sess) -> dict[str, str]:
    return dict(sess.get_modelmeta().custom_metadata_map)


class OnnxNetwork:
    """A checkpoint's network from its two exported parts: ``backbone_maps`` per view, ``predict_from_maps``
    per pair, the same numbers as :class:`gprcli.runtime.torch_network.TorchNetwork` within float32 rounding
    (``tests/test_runtime.py``).

    Raises:
        InputError: a part is missing, unreadable, or exported from other weights.
    """

    runtime = "onnx"

    def __init__(self, weights: str | os.PathLike):
        weights = Path(weights)
        paths = part_paths(weights)
        for part, path in paths.items():
            if not path.is_file():
                raise InputError(f"{path}: no ONNX {part} for {weights.name} "
                                 "(export it with `python -m gprcli.runtime.export --weights ...`, which needs torch)")
        self.backbone = inference_session(paths["backbone"])
        self.pair = inference_session(paths["pair"])
        sha = file_sha256(weights) if weights.is_file() else None
        for part, sess in (("backbone", self.backbone), ("pair", self.pair)):
            meta = metadata(sess)
            if meta.get(PART_KEY) != part or (sha is not None and meta.get(SHA_KEY) != sha):
                raise InputError(f"{paths[part]}: not the ONNX {part} of {weights} (export it again)")
        _, _, height, width = self.backbone.get_inputs()[0].shape
        self.input_size = (int(width), int(height))
        columns = self.pair.get_outputs()[0].shape[-1]
        self.u = column_centres(int(columns))
        names = {out.name for out in self.pair.get_outputs()}
        self.outputs = list(PAIR_OUTPUTS) + [name for name in OPEN_OUTPUTS if name in names]

    def backbone_maps(self, image: np.ndarray) -> np.ndarray:
        """One panorama (H, W, 3) RGB in [0, 1] at :attr:`input_size` -> its backbone map (1, C, h, w)."""
        if image.ndim != 3 or image.shape[2] != 3:
            raise InputError(f"expected an RGB panorama (H, W, 3), got shape {image.shape}")
        if (image.shape[1], image.shape[0]) != self.input_size:
            raise InputError(f"panorama of {image.shape[1]}x{image.shape[0]}: this network takes "
                             f"{self.input_size[0]}x{self.input_size[1]}")
        x = np.ascontiguousarray(np.transpose(image, (2, 0, 1))[None], dtype=np.float32)
        return self.backbone.run(None, {"image": x})[0]

    def predict_from_maps(self, maps_a: np.ndarray, maps_b: np.ndarray) -> Prediction:
        """Both views' :meth:`backbone_maps` -> the pair's :class:`~gprcli.types.Prediction` (float64)."""
        outputs = self.pair.run(self.outputs, {"maps_a": maps_a, "maps_b": maps_b})
        ceiling, floor, corr, logit, *opened = (out[0].astype(np.float64) for out in outputs)
        open_ceiling, open_floor = opened or (None, None)
        return Prediction(u=self.u.copy(), ceiling_v=ceiling, floor_v=floor, correspondence=corr,
                          covisibility=1.0 / (1.0 + np.exp(-logit)), open_ceiling_v=open_ceiling,
                          open_floor_v=open_floor)


class OnnxDescriber:
    """The appearance cue's network (:func:`gprcli.runtime.torch_network.describer`) from its export:
    (1, 3, H, W) float32 -> (1, C, h, w) features, at the one size it was exported for (:attr:`size`)."""

    runtime = "onnx"

    def __init__(self, path: str | os.PathLike):
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: no ONNX appearance network")
        self.runner = inference_session(path)
        _, _, height, width = self.runner.get_inputs()[0].shape
        self.size = (int(width), int(height))

    def __call__(self, batch: np.ndarray) -> np.ndarray:
        return self.runner.run(None, {"image": np.ascontiguousarray(batch, dtype=np.float32)})[0]
