"""Benchmark: synthetic panoramas per second on one core (``python bench/synth.py --size 1024x512``).

``--world homes`` measures the multi-room world (see-through doors); the default is ``rooms``.

Renders whole tours in-process (geometry, textures, rendering, JPEG encoding; no disk writes) with
OpenCV/numpy/torch limited to one thread, and prints the command and the figure.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"


def main() -> None:
    import cv2

    from gprcli.data.synth import DEFAULT_WORLD, WORLDS, render_tour

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--size", default="1024x512")
    parser.add_argument("--tours", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--world", choices=WORLDS, default=DEFAULT_WORLD)
    args = parser.parse_args()
    width, height = (int(x) for x in args.size.split("x"))
    cv2.setNumThreads(1)
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass
    render_tour(args.seed, 10_000, (width, height), args.world)  # warm-up
    start = time.perf_counter()
    cpu0 = time.process_time()
    n = 0
    for i in range(args.tours):
        _, images = render_tour(args.seed, i, (width, height), args.world)
        n += len(images)
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu0
    print(f"$ python {' '.join(sys.argv)}")
    print(
        f"{args.world}: {n} panoramas {width}x{height} in {wall:.2f} s wall ({cpu:.2f} s CPU): "
        f"{n / wall:.1f} panoramas/s wall, {n / cpu:.1f} panoramas/s per CPU-second (1 thread)"
    )


if __name__ == "__main__":
    main()
