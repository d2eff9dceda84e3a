"""Benchmark (a probe, nothing shipped uses it): does the floor's texture, seen from above, register two views?

``python bench/floor_texture.py --data ROOT [--per-kind N] [--kind across|within|all] [--mask visible|disk]
[--feature highpass|gradient|log]``

Pairs across partial rooms share few SIFT matches (``docs/results/homes_test.md``). SALVe (Lambert et al.,
ECCV 2022) compares the two views' floors and ceilings rendered from above. This probe asks whether the
floor alone, with no learned verifier, gives the translation: each view's floor is resampled onto a
plan grid (``--cell`` camera heights, out to ``--extent``) from its panorama (the floor at Y = -1, as
``docs/conventions.md``), B's turned by the hypothesised rotation; a masked normalised cross-correlation
(Padfield, "Masked object registration in the Fourier domain", 2012) scores every translation at once by
FFT. Under each of the four rotations the truth's own rotation plus a multiple of 90 deg (the wall
directions give the rotation up to that multiple), the best translation; the pair counts right where the
best of the four is the truth's rotation and lies within a quarter of the camera distance (at least 0.25
camera heights) of the truth's translation.

``--mask visible`` keeps only the floor inside each view's annotated ``layout_visible`` (an upper bound:
no estimate is that good); ``disk`` every floor point from 0.3 to ``--reach`` camera heights, walls and
furniture included. The feature is the grey level less its blur (``highpass``), its gradient's magnitude
(``gradient``) or its logarithm (``log``).
"""

from __future__ import annotations

import argparse
import math
import sys

import cv2
import numpy as np
from pairs import add_pair_arguments, load_pairs  # bench/pairs.py


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_pair_arguments(parser)
    parser.add_argument("--kind", choices=("across", "within", "all"), default="across")
    parser.add_argument("--mask", choices=("visible", "disk"), default="visible")
    parser.add_argument("--feature", choices=("highpass", "gradient", "log"), default="highpass")
    parser.add_argument("--cell", type=float, default=0.04, help="plan grid cell, camera heights")
    parser.add_argument("--extent", type=float, default=5.0, help="the grid runs from -extent to +extent")
    parser.add_argument("--reach", type=float, default=4.0, help="farthest floor point kept, camera heights")
    args = parser.parse_args()
    import shapely

    from gprcli.geometry.equirect import lon_to_u, rotate_xz, u_to_column
    from gprcli.image import read_panorama

    pairs = load_pairs(args)
    if args.kind != "all":
        pairs = [p for p in pairs if p.same_partial_room == (args.kind == "within")]
    n = int(round(2 * args.extent / args.cell))
    centres = (np.arange(n) + 0.5) * args.cell - args.extent
    grid = np.stack(np.meshgrid(centres, centres), -1).reshape(-1, 2)  # (X, Z); rows are Z, columns X
    greys: dict[str, np.ndarray] = {}

    def floor_view(pano, rotation_deg: float) -> tuple[np.ndarray, np.ndarray]:
        """The pano's floor on the grid (grey, mask), the grid turned by ``rotation_deg`` into A's axes."""
        if pano.key not in greys:
            greys[pano.key] = cv2.cvtColor(read_panorama(pano.image_path, (1024, 512)), cv2.COLOR_RGB2GRAY)
        grey = greys[pano.key]
        h, w = grey.shape
        points = rotate_xz(grid, math.radians(-rotation_deg))  # grid cell -> the pano's own frame
        distance = np.hypot(points[:, 0], points[:, 1])
        u = lon_to_u(np.arctan2(points[:, 0], points[:, 1]))
        row = (2.0 * np.arctan2(1.0, distance) / math.pi + 1.0) / 2.0 * h - 0.5  # v = -lat / (pi / 2)
        value = cv2.remap(grey, u_to_column(u, w).astype(np.float32).reshape(n, n),
                          row.astype(np.float32).reshape(n, n), cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        mask = (distance > 0.3) & (distance < args.reach)
        if args.mask == "visible":
            mask &= shapely.contains_xy(shapely.Polygon(pano.layout_visible), points[:, 0], points[:, 1])
        return value, mask.reshape(n, n)

    def feature(value: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if args.feature == "highpass":
            f = cv2.GaussianBlur(value - cv2.GaussianBlur(value, (0, 0), 6.0), (0, 0), 0.7)
        elif args.feature == "gradient":
            smooth = cv2.GaussianBlur(value, (0, 0), 1.0)
            f = np.hypot(cv2.Sobel(smooth, cv2.CV_32F, 1, 0), cv2.Sobel(smooth, cv2.CV_32F, 0, 1))
        else:
            f = np.log(value + 0.02)
        inner = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(np.float64)
        return f.astype(np.float64) * inner, inner

    def masked_ncc(f, mf, g, mg) -> np.ndarray:
        """score[t]: g's cell q laid on f's cell q + t, over the cells both masks keep (Padfield 2012)."""
        shape = (2 * n, 2 * n)
        fft = [np.fft.rfft2(x, shape) for x in (f, mf, f * f, g, mg, g * g)]
        Ff, Fmf, Fff, Fg, Fmg, Fgg = fft

        def corr(a, b):
            return np.fft.irfft2(a * np.conj(b), shape)

        overlap = np.maximum(corr(Fmf, Fmg), 1.0)
        sf, sg = corr(Ff, Fmg), corr(Fmf, Fg)
        numerator = corr(Ff, Fg) - sf * sg / overlap
        var_f = np.maximum(corr(Fff, Fmg) - sf * sf / overlap, 1e-9)
        var_g = np.maximum(corr(Fmf, Fgg) - sg * sg / overlap, 1e-9)
        score = numerator / np.sqrt(var_f * var_g)
        score[overlap < max(400.0, 0.04 * min(mf.sum(), mg.sum()))] = -1.0
        return score

    print(f"python bench/floor_texture.py {' '.join(sys.argv[1:])}   ({len(pairs)} pairs)")
    print(f"{'pair':44s} {'distance':>8s} {'best turn':>9s} {'error':>6s}  NCC at the four turns")
    right = 0
    for pair in pairs:
        truth = np.asarray(pair.a_from_b.translation, dtype=np.float64)
        f, mf = feature(*floor_view(pair.a, 0.0))
        best = []
        for turn in range(4):
            g, mg = feature(*floor_view(pair.b, pair.a_from_b.rotation_deg + 90.0 * turn))
            score = masked_ncc(f, mf, g, mg)
            iz, ix = np.unravel_index(int(np.argmax(score)), score.shape)
            shift = np.array([ix if ix < n else ix - 2 * n, iz if iz < n else iz - 2 * n]) * args.cell
            best.append((float(score[iz, ix]), turn, shift))
        score, turn, shift = max(best, key=lambda b: b[0])
        error = float(np.linalg.norm(shift - truth)) if turn == 0 else math.inf
        ok = turn == 0 and error <= 0.25 * max(1.0, float(np.linalg.norm(truth)))
        right += ok
        scores = " ".join(f"{b[0]:.3f}" for b in best)
        print(f"{pair.key:44s} {np.linalg.norm(truth):8.2f} {90 * turn:9d} {error:6.2f}  {scores}"
              f"{'  right' if ok else ''}", flush=True)
    print(f"\nright: {right} of {len(pairs)} pairs (the truth's rotation wins and the translation is within a "
          f"quarter of the camera distance)")


if __name__ == "__main__":
    main()
