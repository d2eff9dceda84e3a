"""The appearance cue: do the two panoramas show the same room at all, whatever the pose?

Two views of one room see the same walls, doors, windows and furniture, from other places; two rooms of
one home share at most their paint. So each panorama is described by what stands around it, and the
pair's similarity weighs against a registration whose geometric evidence is weak:

1. Description (:func:`describe`): the ImageNet EfficientNet-Lite0 (the package's backbone, with its
   1280-channel head conv: features trained to name objects) runs on the panorama at ``width`` x
   ``width / 2``; the middle half of its rows (the walls and what stands against them, not the ceiling
   or the tripod) is cut into ``tiles`` sectors of longitude, and each sector pooled (generalised mean,
   power ``power``) into one unit vector.
2. Similarity (:func:`similarity`): each sector of one view is matched to its most similar sector of the
   other (cosine), in both directions, and the best scores averaged: the yaw between the views does not
   matter, and neither does what only one view sees, as long as most of it is shared.
3. Evidence (:func:`log_odds`): similarities above ``neutral`` say nothing (two views of one room can
   look alike for no reason the pose explains, and the geometry already speaks for them); below it, each
   ``scale`` of similarity costs one unit of log-odds of the registration being right, at most
   ``max_penalty``.

On the real ZInD sample (``python bench/rejection.py``) the 17 rightly registered same-room pairs measured
0.568 to 0.715 (median 0.632), the 14 wrong poses of different rooms that 5 or more SIFT matches fit
0.422 to 0.623 (median 0.505).

The network loads on first use, on ONNX Runtime where it is installed (:func:`gprcli.runtime.load_describer`);
:class:`AppearanceCue` keeps each image's description, so a reconstruction of many views describes each once.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from gprcli.image import PerImage


@dataclass(frozen=True)
class AppearanceConfig:
    """Settings of the appearance cue (the module docstring).

    Attributes:
        width: the panorama is described at width x width / 2 pixels.
        tiles: sectors of longitude, each pooled into one vector.
        rows: the band of rows pooled, as fractions of the height from the top.
        power: of the generalised mean pooling each sector (1: the mean; larger: towards the maximum).
        neutral: similarity at and above which the cue gives no evidence.
        scale: similarity below ``neutral`` worth one unit of log-odds against the registration.
        max_penalty: the most log-odds the cue can take away.
    """

    width: int = 1024
    tiles: int = 12
    rows: tuple[float, float] = (0.25, 0.75)
    power: float = 3.0
    neutral: float = 0.60
    scale: float = 0.03
    max_penalty: float = 6.0


def describe(network, image: np.ndarray, config: AppearanceConfig = AppearanceConfig()) -> np.ndarray:
    """A panorama's description: (tiles, C) unit vectors, one per sector of longitude (step 1).

    Args:
        network: the cue's network as :func:`gprcli.runtime.load_describer` gives it: a
            (1, 3, H, W) float32 batch -> (1, C, h, w) features, numpy.
        image: (H, W, 3) RGB float in [0, 1], equirectangular.
    """
    import cv2

    size = (config.width, config.width // 2)
    resized = cv2.resize(np.ascontiguousarray(image, dtype=np.float32), size, interpolation=cv2.INTER_AREA)
    features = network(np.transpose(resized, (2, 0, 1))[None])[0]
    height, width = features.shape[1:]
    top, bottom = (int(round(f * height)) for f in config.rows)
    band = np.maximum(features[:, top:max(bottom, top + 1)], 1e-6) ** config.power
    edges = np.round(np.linspace(0, width, config.tiles + 1)).astype(int)
    pooled = np.stack([band[:, :, a:b].mean(axis=(1, 2)) for a, b in zip(edges[:-1], edges[1:], strict=True)])
    pooled = pooled ** (1.0 / config.power)
    return pooled / np.linalg.norm(pooled, axis=1, keepdims=True)


def similarity(description_a: np.ndarray, description_b: np.ndarray) -> float:
    """The pair's similarity in [-1, 1] (step 2): the mean, over both views' sectors, of each sector's best
    cosine with a sector of the other view. Symmetric; 1 for two views of the same description."""
    cosines = description_a @ description_b.T
    return float((cosines.max(axis=1).mean() + cosines.max(axis=0).mean()) / 2.0)


def log_odds(value: float, config: AppearanceConfig = AppearanceConfig()) -> float:
    """The cue's evidence on the registration being right (step 3): 0 at or above ``neutral``, else
    ``-(neutral - value) / scale`` and at least ``-max_penalty``."""
    return -min(config.max_penalty, max(0.0, (config.neutral - value) / config.scale))


class AppearanceCue:
    """Describes images on demand, each once (by its pixels), and gives a pair's similarity.

    The network loads on the first description: pairs whose geometric evidence decides alone never pay
    for it (:func:`gprcli.registration.verifier.verify`). Threads may share one.
    """

    def __init__(self, config: AppearanceConfig = AppearanceConfig(), keep: int = 64, runtime: str = "auto"):
        self.config = config
        self.runtime = runtime
        self._network = None
        self._descriptions = PerImage(keep)
        self._loading = threading.Lock()

    def description(self, image: np.ndarray) -> np.ndarray:
        return self._descriptions.get(image, self._describe)

    def _describe(self, image: np.ndarray) -> np.ndarray:
        with self._loading:
            if self._network is None:
                from gprcli.runtime import load_describer

                self._network = load_describer(self.runtime, (self.config.width, self.config.width // 2))
        return describe(self._network, image, self.config)

    def similarity(self, image_a: np.ndarray, image_b: np.ndarray) -> float:
        return similarity(self.description(image_a), self.description(image_b))


__all__ = ["AppearanceConfig", "AppearanceCue", "describe", "similarity", "log_odds"]
