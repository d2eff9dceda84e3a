"""Procedural, tileable textures and wall decals for the synthetic panorama renderer.

Every function takes a ``numpy.random.Generator`` and returns float32 RGB images in [0, 1] (linear-ish
albedo, shading is applied by :mod:`gprcli.data.synth.render`). Textures tile seamlessly (they are sampled
with ``cv2.BORDER_WRAP``); decals (doors, windows, pictures, openings) are drawn once per room and
stretched over their wall rectangle.
"""

from __future__ import annotations

import cv2
import numpy as np

# Realistic paint colours (RGB): whites, creams, beiges, greys, muted pastels.
WALL_PAINTS = np.array(
    [
        [0.92, 0.91, 0.88],
        [0.90, 0.87, 0.80],
        [0.86, 0.82, 0.74],
        [0.80, 0.78, 0.74],
        [0.93, 0.92, 0.92],
        [0.78, 0.80, 0.80],
        [0.85, 0.80, 0.70],
        [0.74, 0.78, 0.72],
        [0.72, 0.76, 0.82],
        [0.86, 0.76, 0.70],
        [0.66, 0.66, 0.64],
        [0.88, 0.84, 0.62],
        [0.60, 0.52, 0.46],
        [0.95, 0.94, 0.90],
        [0.82, 0.84, 0.86],
    ],
    dtype=np.float32,
)
WOODS = np.array(
    [
        [0.62, 0.40, 0.22],
        [0.70, 0.52, 0.32],
        [0.48, 0.30, 0.17],
        [0.78, 0.64, 0.45],
        [0.55, 0.42, 0.32],
        [0.36, 0.24, 0.16],
        [0.74, 0.58, 0.38],
    ],
    dtype=np.float32,
)
CARPETS = np.array(
    [
        [0.50, 0.46, 0.42],
        [0.58, 0.55, 0.50],
        [0.42, 0.40, 0.40],
        [0.62, 0.56, 0.46],
        [0.36, 0.38, 0.42],
        [0.55, 0.50, 0.44],
        [0.46, 0.42, 0.34],
    ],
    dtype=np.float32,
)


def _jitter(rng: np.random.Generator, colour: np.ndarray, amount: float = 0.05) -> np.ndarray:
    return np.clip(colour * (1.0 + rng.uniform(-amount, amount, 3)), 0.0, 1.0).astype(np.float32)


def tileable_noise(rng: np.random.Generator, size: int, cells: int) -> np.ndarray:
    """Smooth value noise (size, size) float32 in about [0, 1] that tiles; ``cells`` must divide ``size``."""
    cells = max(1, min(cells, size))
    grid = rng.random((cells, cells)).astype(np.float32)
    pad = 2
    padded = np.pad(grid, pad, mode="wrap")
    step = size // cells
    up = cv2.resize(padded, (padded.shape[1] * step, padded.shape[0] * step), interpolation=cv2.INTER_CUBIC)
    return up[pad * step : pad * step + size, pad * step : pad * step + size]


def blur_wrap(img: np.ndarray, sigma_x: float, sigma_y: float) -> np.ndarray:
    """Gaussian blur of a tileable image that keeps it tileable (wrap-around borders)."""
    pad = int(3 * max(sigma_x, sigma_y)) + 1
    padded = np.pad(img, [(pad, pad), (pad, pad)] + [(0, 0)] * (img.ndim - 2), mode="wrap")
    out = cv2.GaussianBlur(np.ascontiguousarray(padded), (0, 0), sigmaX=sigma_x, sigmaY=sigma_y)
    return out[pad:-pad, pad:-pad]


def fractal_noise(rng: np.random.Generator, size: int, octaves: tuple[int, ...] = (4, 16, 64)) -> np.ndarray:
    """Sum of tileable noise octaves, normalised to zero mean and unit-ish range, (size, size) float32."""
    acc = np.zeros((size, size), np.float32)
    weight = 1.0
    for cells in octaves:
        acc += weight * (tileable_noise(rng, size, cells) - 0.5)
        weight *= 0.55
    return acc


def _colourise(base: np.ndarray, field: np.ndarray, amount: float) -> np.ndarray:
    return np.clip(base[None, None, :] * (1.0 + amount * field[..., None]), 0.0, 1.0).astype(np.float32)


def wall_texture(rng: np.random.Generator, size: int = 256) -> np.ndarray:
    """Paint, textured plaster, or wallpaper (stripes / dots), tileable (size, size, 3)."""
    base = _jitter(rng, WALL_PAINTS[rng.integers(len(WALL_PAINTS))], 0.06)
    kind = rng.choice(["paint", "plaster", "stripes", "dots"], p=[0.45, 0.3, 0.15, 0.1])
    if kind == "paint":
        return _colourise(base, fractal_noise(rng, size, (2, 8, 128)), rng.uniform(0.02, 0.06))
    if kind == "plaster":
        field = fractal_noise(rng, size, (8, 32, 128, 256))
        return _colourise(base, field, rng.uniform(0.06, 0.14))
    second = _jitter(rng, base * rng.uniform(0.75, 0.95), 0.08)
    x = np.arange(size, dtype=np.float32)
    if kind == "stripes":
        period = size // int(rng.choice([4, 8, 16]))
        duty = rng.uniform(0.2, 0.6)
        stripe = ((x % period) < duty * period).astype(np.float32)
        mask = np.broadcast_to(stripe[None, :], (size, size))
    else:
        period = size // int(rng.choice([8, 16]))
        yy, xx = np.meshgrid(x % period - period / 2, x % period - period / 2, indexing="ij")
        mask = (xx * xx + yy * yy < (period * rng.uniform(0.12, 0.3)) ** 2).astype(np.float32)
    mask = blur_wrap(mask, 0.8, 0.8)[..., None]
    img = base[None, None] * (1 - mask) + second[None, None] * mask
    return _colourise(np.ones(3, np.float32), fractal_noise(rng, size, (4, 64)), 0.03) * img


def floor_texture(rng: np.random.Generator, size: int = 256) -> tuple[np.ndarray, float]:
    """Wood planks, tiles, carpet or concrete; returns (texture (size, size, 3), tile size in metres)."""
    kind = rng.choice(["wood", "tiles", "carpet", "concrete", "vinyl"], p=[0.32, 0.2, 0.3, 0.1, 0.08])
    x = np.arange(size)
    if kind == "wood":
        tile_m = rng.uniform(1.2, 2.4)
        base = _jitter(rng, WOODS[rng.integers(len(WOODS))], 0.1)
        rows = int(rng.choice([8, 16]))
        per_row = int(rng.choice([1, 2]))
        row_h = size // rows
        row = x // row_h
        offsets = rng.integers(0, size, rows)
        plank_len = size // per_row
        xs = (x[None, :] + offsets[row][:, None]) % size
        plank = (xs // plank_len) + per_row * row[:, None]
        tones = rng.uniform(0.8, 1.15, rows * per_row).astype(np.float32)
        img = base[None, None] * tones[plank][..., None]
        grain = blur_wrap(fractal_noise(rng, size, (64, 128, 256)), 6.0, 0.4)
        img = img * (1.0 + 0.5 * grain[..., None])
        gap = ((x % row_h) == 0)[:, None] | ((xs % plank_len) == 0)
        img[gap] *= 0.55
    elif kind == "tiles":
        tile_m = rng.uniform(0.6, 1.6)
        n = int(rng.choice([2, 4]))
        base = _jitter(
            rng,
            np.array(
                rng.choice(
                    [
                        [0.85, 0.84, 0.80],
                        [0.70, 0.66, 0.60],
                        [0.55, 0.52, 0.50],
                        [0.80, 0.74, 0.64],
                        [0.40, 0.40, 0.42],
                    ]
                ),
                np.float32,
            ),
        )
        cell = size // n
        idx = (x // cell)[:, None] * n + (x // cell)[None, :]
        tones = rng.uniform(0.9, 1.08, n * n).astype(np.float32)
        if rng.random() < 0.3:
            tones = tones * np.where((np.arange(n * n) // n + np.arange(n * n) % n) % 2 == 0, 1.0, 0.7)
        img = base[None, None] * tones[idx][..., None]
        img = img * (1.0 + 0.06 * fractal_noise(rng, size, (8, 32, 128))[..., None])
        grout_w = max(1, size // 128)
        grout = ((x % cell) < grout_w)[:, None] | ((x % cell) < grout_w)[None, :]
        img[grout] = base * rng.uniform(0.45, 1.2)
    elif kind == "carpet":
        tile_m = rng.uniform(0.8, 1.6)
        base = _jitter(rng, CARPETS[rng.integers(len(CARPETS))], 0.08)
        field = 0.6 * fractal_noise(rng, size, (128, 256)) + 0.4 * fractal_noise(rng, size, (4, 16))
        img = _colourise(base, field, rng.uniform(0.2, 0.35))
    elif kind == "concrete":
        tile_m = rng.uniform(1.5, 3.0)
        base = _jitter(rng, np.array([0.58, 0.57, 0.55], np.float32), 0.12)
        img = _colourise(base, fractal_noise(rng, size, (2, 8, 32, 128)), rng.uniform(0.15, 0.3))
    else:  # vinyl / linoleum with a soft mottled pattern
        tile_m = rng.uniform(0.8, 2.0)
        base = _jitter(rng, np.array([0.70, 0.64, 0.54], np.float32), 0.15)
        img = _colourise(base, fractal_noise(rng, size, (8, 16, 64)), 0.18)
    return np.clip(img, 0.0, 1.0).astype(np.float32), float(tile_m)


def ceiling_texture(rng: np.random.Generator, size: int = 256) -> np.ndarray:
    """Near-white ceiling with fine popcorn/plaster noise, tileable (size, size, 3)."""
    base = _jitter(rng, np.array([0.93, 0.92, 0.90], np.float32) * rng.uniform(0.85, 1.0), 0.03)
    return _colourise(base, fractal_noise(rng, size, (16, 128, 256)), rng.uniform(0.03, 0.1))


def box_texture(rng: np.random.Generator, size: int = 64) -> np.ndarray:
    """Furniture material: wood, painted panel or fabric, tileable (size, size, 3)."""
    kind = rng.choice(["wood", "paint", "fabric"])
    if kind == "wood":
        base = _jitter(rng, WOODS[rng.integers(len(WOODS))], 0.1)
        field = cv2.resize(fractal_noise(rng, size, (16, 64)), (size, size))
        return _colourise(base, field, 0.15)
    if kind == "paint":
        base = rng.uniform(0.15, 0.95, 3).astype(np.float32)
        return _colourise(base, fractal_noise(rng, size, (4, 16)), 0.05)
    base = rng.uniform(0.2, 0.75, 3).astype(np.float32)
    return _colourise(base, fractal_noise(rng, size, (32, 64)), 0.25)


def leaf_texture(rng: np.random.Generator, size: int = 64) -> np.ndarray:
    """An open door's leaf: stained wood or off-white paint with faint grain, tileable (size, size, 3)."""
    if rng.random() < 0.45:
        base = _jitter(rng, WOODS[rng.integers(len(WOODS))], 0.1)
        return _colourise(base, blur_wrap(fractal_noise(rng, size, (16, 64)), 0.3, 3.0), 0.25)
    base = _jitter(rng, np.full(3, rng.uniform(0.82, 0.95), np.float32), 0.03)
    return _colourise(base, fractal_noise(rng, size, (4, 16)), 0.03)


def _frame(img: np.ndarray, colour: np.ndarray, px: int) -> None:
    img[:px] = colour
    img[-px:] = colour
    img[:, :px] = colour
    img[:, -px:] = colour


def door_decal(
    rng: np.random.Generator, width_m: float, height_m: float, open_chance: float = 0.35
) -> tuple[np.ndarray, bool]:
    """A door with its frame, (rows, cols, 3) with row 0 at the TOP; returns (decal, is_open).

    ``open_chance``: probability of a painted view into a room beyond instead of a closed leaf.
    """
    h = 200
    w = max(16, int(round(h * width_m / height_m)))
    trim = _jitter(rng, WOODS[rng.integers(len(WOODS))] if rng.random() < 0.6 else np.full(3, 0.9), 0.08)
    is_open = bool(rng.random() < open_chance)
    if is_open:  # a view into a dimmer room beyond
        beyond = _jitter(rng, WALL_PAINTS[rng.integers(len(WALL_PAINTS))] * rng.uniform(0.35, 0.7), 0.1)
        img = np.broadcast_to(beyond, (h, w, 3)).copy()
        fl = int(h * rng.uniform(0.72, 0.85))
        img[fl:] = _jitter(rng, CARPETS[rng.integers(len(CARPETS))] * 0.6, 0.1)
        img *= 1.0 + 0.15 * cv2.resize(fractal_noise(rng, 32, (4, 8)), (w, h))[..., None]
    else:
        leaf = trim if rng.random() < 0.5 else _jitter(rng, WOODS[rng.integers(len(WOODS))], 0.1)
        img = np.broadcast_to(leaf, (h, w, 3)).copy()
        grain = cv2.resize(fractal_noise(rng, 64, (8, 32)), (w, h))
        img *= 1.0 + 0.08 * grain[..., None]
        if rng.random() < 0.4:  # panels
            for y0, y1 in ((0.08, 0.45), (0.52, 0.92)):
                cv2.rectangle(
                    img, (int(w * 0.18), int(h * y0)), (int(w * 0.82), int(h * y1)), (leaf * 0.8).tolist(), 1
                )
        knob_x = int(w * (0.85 if rng.random() < 0.5 else 0.15))
        cv2.circle(img, (knob_x, int(h * 0.52)), max(1, w // 30), (0.75, 0.72, 0.6), -1)
    _frame(img, trim * 0.95, max(2, w // 14))
    img[-1:] = img[-2:-1]  # no frame across the floor
    return np.clip(img, 0.0, 1.0).astype(np.float32), is_open


def window_decal(rng: np.random.Generator, width_m: float, height_m: float) -> np.ndarray:
    """A window with frame, mullions and a bright outside view (values may exceed 1: blown out)."""
    h = 128
    w = max(16, int(round(h * width_m / height_m)))
    sky = np.linspace(1.0, 0.85, h, dtype=np.float32)[:, None, None] * _jitter(
        rng, np.array([0.88, 0.93, 1.0], np.float32), 0.05
    )
    img = np.broadcast_to(sky, (h, w, 3)).copy()
    horizon = int(h * rng.uniform(0.3, 0.8))
    green = _jitter(rng, np.array([0.45, 0.55, 0.35], np.float32), 0.2)
    field = cv2.resize(fractal_noise(rng, 64, (8, 32)), (w, h - horizon))
    img[horizon:] = green * (1.0 + 0.8 * field[..., None]) + 0.25
    if rng.random() < 0.4:  # blinds
        img[(np.arange(h) % 8) < 3] *= 0.8
    img *= rng.uniform(1.2, 2.2)
    frame = np.full(3, 0.95, np.float32) if rng.random() < 0.6 else WOODS[rng.integers(len(WOODS))]
    _frame(img, frame, max(2, w // 20))
    for k in range(1, int(rng.integers(1, 4))):
        x = int(w * k / max(1, int(rng.integers(2, 4))))
        img[:, max(0, x - 1) : x + 1] = frame
    return img.astype(np.float32)


def blown_window_decal(rng: np.random.Generator, width_m: float, height_m: float) -> np.ndarray:
    """A window as real-estate photos show it (the homes world): the glass blown out to white.

    Exposed for the room, the outside is several stops brighter, so most of the time (70%) the glass is
    a flat near-white far above the tone curve's shoulder; otherwise a faint, washed-out view (sky,
    greenery) at the shoulder. Frame and mullions as :func:`window_decal`; values above 1 are light.
    """
    h = 128
    w = max(16, int(round(h * width_m / height_m)))
    white = _jitter(rng, np.array([0.97, 0.99, 1.0], np.float32), 0.03)
    view = np.broadcast_to(np.linspace(1.0, 0.8, h, dtype=np.float32)[:, None, None], (h, w, 3)).copy()
    horizon = int(h * rng.uniform(0.35, 0.85))
    green = _jitter(rng, np.array([0.5, 0.6, 0.42], np.float32), 0.2)
    field = cv2.resize(fractal_noise(rng, 64, (8, 32)), (w, h - horizon))
    view[horizon:] = green * (1.0 + 0.8 * field[..., None]) + 0.2
    if rng.random() < 0.7:  # blown out: a faint texture that the tone curve clips away
        img = white * np.float32(rng.uniform(2.4, 4.0)) * (1.0 + 0.05 * (view - 0.8))
    else:  # a faint view: mostly white light, the outside at low contrast
        alpha = rng.uniform(0.2, 0.5)
        img = (white * (1 - alpha) + view * alpha) * np.float32(rng.uniform(1.15, 1.6))
    if rng.random() < 0.25:  # blinds, lit from behind
        img[(np.arange(h) % 8) < 3] *= 0.85
    frame = np.full(3, 0.95, np.float32) if rng.random() < 0.7 else WOODS[rng.integers(len(WOODS))]
    _frame(img, frame, max(2, w // 24))
    for k in range(1, int(rng.integers(1, 4))):
        x = int(w * k / max(1, int(rng.integers(2, 4))))
        img[:, max(0, x - 1) : x + 1] = frame
    return img.astype(np.float32)


def picture_decal(rng: np.random.Generator, width_m: float, height_m: float) -> np.ndarray:
    """A framed picture or mirror: abstract colourful content."""
    h = 64
    w = max(8, int(round(h * width_m / height_m)))
    small = rng.uniform(0.05, 0.95, (int(rng.integers(2, 6)), int(rng.integers(2, 6)), 3)).astype(np.float32)
    img = cv2.resize(
        small, (w, h), interpolation=cv2.INTER_CUBIC if rng.random() < 0.5 else cv2.INTER_NEAREST
    )
    img *= 1.0 + 0.2 * cv2.resize(fractal_noise(rng, 32, (4, 16)), (w, h))[..., None]
    _frame(img, rng.uniform(0.05, 0.8) * np.ones(3, np.float32), max(2, h // 12))
    return np.clip(img, 0.0, 1.0).astype(np.float32)


def opening_decal(rng: np.random.Generator, width_m: float, height_m: float) -> np.ndarray:
    """An open passage to a dimmer neighbouring space, with a thin trim."""
    h = 128
    w = max(16, int(round(h * width_m / height_m)))
    beyond = _jitter(rng, WALL_PAINTS[rng.integers(len(WALL_PAINTS))] * rng.uniform(0.4, 0.8), 0.1)
    img = np.broadcast_to(beyond, (h, w, 3)).copy()
    fl = int(h * rng.uniform(0.75, 0.9))
    img[fl:] = _jitter(rng, CARPETS[rng.integers(len(CARPETS))] * 0.7, 0.1)
    img *= 1.0 + 0.2 * cv2.resize(fractal_noise(rng, 32, (4, 8)), (w, h))[..., None]
    trim = np.full(3, rng.uniform(0.6, 0.95), np.float32)
    img[: max(2, h // 30)] = trim
    img[:, : max(1, w // 40)] = trim
    img[:, -max(1, w // 40) :] = trim
    return np.clip(img, 0.0, 1.0).astype(np.float32)


def mip_pyramid(texture: np.ndarray, levels: int = 4) -> list[np.ndarray]:
    """Texture and its successive 2x box-downsampled versions (wrap-consistent for tileable sizes)."""
    out = [texture]
    for _ in range(levels - 1):
        t = out[-1]
        if min(t.shape[:2]) < 8:
            break
        out.append(cv2.resize(t, (t.shape[1] // 2, t.shape[0] // 2), interpolation=cv2.INTER_AREA))
    return out
