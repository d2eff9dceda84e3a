"""Augmentations of a training pair that keep its per-column ground truth exact.

A sample is the two images (H, W, 3) and a :class:`Prediction` of GT targets at N columns. Yaw rolls move
whole target columns (W / N image columns each); the mirror reflects both views at once (X -> -X), which
keeps the pair a valid pair of a mirrored room; the swap exchanges A and B.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gprcli.types import Prediction


def roll_targets(target: Prediction, view: int, columns: int) -> Prediction:
    """Targets of one view yawed by ``columns`` target columns (to the right).

    The view's own per-column arrays roll with it, and the other view's correspondence into this view
    (u values) shifts by columns / N.
    """
    n = target.columns
    other = 1 - view

    def roll_own(a: np.ndarray) -> np.ndarray:
        a = a.copy()
        a[view] = np.roll(a[view], columns)
        return a

    correspondence = roll_own(target.correspondence)
    correspondence[other] = (correspondence[other] + columns / n) % 1.0
    return Prediction(
        u=target.u,
        ceiling_v=roll_own(target.ceiling_v),
        floor_v=roll_own(target.floor_v),
        correspondence=correspondence,
        covisibility=roll_own(target.covisibility),
    )


def roll_view(
    images: tuple[np.ndarray, np.ndarray], target: Prediction, view: int, columns: int
) -> tuple[tuple[np.ndarray, np.ndarray], Prediction]:
    """Yaw one view by ``columns`` target columns, images (by columns * W / N pixels) and targets together."""
    n = target.columns
    width = images[view].shape[1]
    if width % n:
        raise ValueError(f"image width {width} is not a multiple of the {n} target columns")
    new_images = list(images)
    new_images[view] = np.roll(images[view], columns * (width // n), axis=1)
    return (new_images[0], new_images[1]), roll_targets(target, view, columns)


def mirror_targets(target: Prediction) -> Prediction:
    """Targets of both views mirrored left-right: u -> 1 - u (X -> -X in every frame)."""
    flip = lambda a: a[:, ::-1].copy()  # noqa: E731 - column i <- column N-1-i
    return Prediction(
        u=target.u,
        ceiling_v=flip(target.ceiling_v),
        floor_v=flip(target.floor_v),
        correspondence=(1.0 - flip(target.correspondence)) % 1.0,
        covisibility=flip(target.covisibility),
    )


def mirror(
    images: tuple[np.ndarray, np.ndarray], target: Prediction
) -> tuple[tuple[np.ndarray, np.ndarray], Prediction]:
    """Mirror both views left-right, images and targets."""
    return (images[0][:, ::-1].copy(), images[1][:, ::-1].copy()), mirror_targets(target)


def swap(
    images: tuple[np.ndarray, np.ndarray], target: Prediction
) -> tuple[tuple[np.ndarray, np.ndarray], Prediction]:
    """Exchange views A and B."""
    return (images[1], images[0]), target.swapped()


def colour_jitter(image: np.ndarray, rng: np.random.Generator, strength: float = 0.2) -> np.ndarray:
    """Random brightness, contrast, per-channel gain (white balance) and gamma on a float image in [0, 1]."""
    gain = 1.0 + rng.uniform(-strength, strength, 3)
    brightness = rng.uniform(-strength, strength) * 0.5
    contrast = 1.0 + rng.uniform(-strength, strength)
    gamma = np.exp(rng.uniform(-strength, strength))
    mean = image.mean()
    out = (image * gain - mean) * contrast + mean + brightness
    return np.clip(np.clip(out, 0.0, 1.0) ** gamma, 0.0, 1.0).astype(np.float32)


@dataclass(frozen=True)
class Augmentation:
    """One draw of the pair augmentations: yaw of each view in target columns, joint mirror, A/B swap."""

    roll_a: int = 0
    roll_b: int = 0
    mirror: bool = False
    swap: bool = False

    @classmethod
    def draw(cls, rng: np.random.Generator, columns: int, step: int = 1) -> Augmentation:
        """Random yaws in multiples of ``step`` target columns, mirror and swap each with probability 1/2."""
        k = columns // step
        return cls(int(rng.integers(k)) * step, int(rng.integers(k)) * step, bool(rng.random() < 0.5),
                   bool(rng.random() < 0.5))

    def targets(self, target: Prediction, heights: np.ndarray) -> tuple[Prediction, np.ndarray]:
        """Apply to GT targets and the (2,) per-view ceiling heights."""
        target = roll_targets(roll_targets(target, 0, self.roll_a), 1, self.roll_b)
        if self.mirror:
            target = mirror_targets(target)
        if self.swap:
            target, heights = target.swapped(), heights[::-1].copy()
        return target, heights

    def maps(self, a, b, columns: int):
        """Apply to two per-view maps (..., W) whose last axis is the panorama's width (images as
        (H, W, C) must be moved to (C, H, W) first): numpy arrays or torch tensors."""
        out = []
        for m, k in ((a, self.roll_a), (b, self.roll_b)):
            width = m.shape[-1]
            if (k * width) % columns:
                raise ValueError(f"a roll of {k} of {columns} columns is not whole on a width of {width}")
            shift = k * width // columns
            if isinstance(m, np.ndarray):
                m = np.roll(m, shift, axis=-1)
                m = m[..., ::-1].copy() if self.mirror else m
            else:
                import torch

                m = torch.roll(m, shift, dims=-1)
                m = torch.flip(m, dims=(-1,)) if self.mirror else m
            out.append(m)
        return (out[1], out[0]) if self.swap else (out[0], out[1])


def augment(
    images: tuple[np.ndarray, np.ndarray], target: Prediction, rng: np.random.Generator, jitter: float = 0.2
) -> tuple[tuple[np.ndarray, np.ndarray], Prediction]:
    """Random independent yaw per view, joint mirror, A/B swap and colour jitter (images (H, W, 3))."""
    aug = Augmentation.draw(rng, target.columns)
    target, _ = aug.targets(target, np.ones(2))
    a, b = aug.maps(np.moveaxis(images[0], -1, 0), np.moveaxis(images[1], -1, 0), target.columns)
    images = (np.ascontiguousarray(np.moveaxis(a, 0, -1)), np.ascontiguousarray(np.moveaxis(b, 0, -1)))
    if jitter > 0:
        images = (colour_jitter(images[0], rng, jitter), colour_jitter(images[1], rng, jitter))
    return images, target
