"""Augmentations of a training pair that keep its per-column ground truth exact.

A sample is the two images (H, W, 3) and a :class:`Prediction` of GT targets at N columns. Yaw rolls move
whole target columns (W / N image columns each); the mirror reflects both views at once (X -> -X), which
keeps the pair a valid pair of a mirrored room; the swap exchanges A and B.
"""

from __future__ import annotations

import numpy as np

from gprcli.types import Prediction


def roll_view(
    images: tuple[np.ndarray, np.ndarray], target: Prediction, view: int, columns: int
) -> tuple[tuple[np.ndarray, np.ndarray], Prediction]:
    """Yaw one view by ``columns`` target columns (to the right), images and targets together.

    The image moves by columns * W / N pixels; the view's own per-column arrays roll with it, and the
    other view's correspondence into this view (u values) shifts by columns / N.
    """
    n = target.columns
    width = images[view].shape[1]
    if width % n:
        raise ValueError(f"image width {width} is not a multiple of the {n} target columns")
    pixels = columns * (width // n)
    new_images = list(images)
    new_images[view] = np.roll(images[view], pixels, axis=1)
    other = 1 - view

    def roll_own(a: np.ndarray) -> np.ndarray:
        a = a.copy()
        a[view] = np.roll(a[view], columns)
        return a

    correspondence = roll_own(target.correspondence)
    correspondence[other] = (correspondence[other] + columns / n) % 1.0
    rolled = Prediction(
        u=target.u,
        ceiling_v=roll_own(target.ceiling_v),
        floor_v=roll_own(target.floor_v),
        correspondence=correspondence,
        covisibility=roll_own(target.covisibility),
    )
    return (new_images[0], new_images[1]), rolled


def mirror(
    images: tuple[np.ndarray, np.ndarray], target: Prediction
) -> tuple[tuple[np.ndarray, np.ndarray], Prediction]:
    """Mirror both views left-right: u -> 1 - u (X -> -X in every frame)."""
    flip = lambda a: a[:, ::-1].copy()  # noqa: E731 - column i <- column N-1-i
    return (
        (images[0][:, ::-1].copy(), images[1][:, ::-1].copy()),
        Prediction(
            u=target.u,
            ceiling_v=flip(target.ceiling_v),
            floor_v=flip(target.floor_v),
            correspondence=(1.0 - flip(target.correspondence)) % 1.0,
            covisibility=flip(target.covisibility),
        ),
    )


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


def augment(
    images: tuple[np.ndarray, np.ndarray], target: Prediction, rng: np.random.Generator, jitter: float = 0.2
) -> tuple[tuple[np.ndarray, np.ndarray], Prediction]:
    """Random independent yaw per view, joint mirror, A/B swap and colour jitter."""
    n = target.columns
    for view in (0, 1):
        images, target = roll_view(images, target, view, int(rng.integers(n)))
    if rng.random() < 0.5:
        images, target = mirror(images, target)
    if rng.random() < 0.5:
        images, target = swap(images, target)
    if jitter > 0:
        images = (colour_jitter(images[0], rng, jitter), colour_jitter(images[1], rng, jitter))
    return images, target
