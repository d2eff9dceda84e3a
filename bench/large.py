"""Benchmark: panoramas at a 360 camera's full size, decoded at a fraction of it or whole.

Modern 360 cameras write 5760 x 2880 to 11904 x 5952 JPEGs; the pipeline measures everything at 1024 x 512
at most (``gprcli.pipeline.FEATURE_SIZE``). ``python bench/large.py [--width 11008] [--rounds 3] [IMAGES]``
enlarges each panorama (default: the shared sample's six open-plan views, else examples/pair1) to
``--width`` (bicubic, JPEG quality 92, into a temporary folder), then runs as fresh processes, in turn:
a cold ``gpr register`` of the first two and a cold ``gpr reconstruct`` of all, each as shipped (a large
JPEG decoded at 1/2, 1/4 or 1/8 of its size: :func:`gprcli.image.read_panorama`'s ``needed_width``) and
with every image decoded whole (``gprcli.image.DECODE_MARGIN`` set beyond any size). Prints the median
wall seconds and peak memory (max RSS) of each, after one warm-up round that fills the disk cache.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

from cold import ROOT, run  # bench/cold.py: wall seconds and peak memory of a fresh process

SAMPLE = ROOT.parent / "shared/zind_sample/000/panos"
OPEN_PLAN = [SAMPLE / f"floor_01_partial_room_{room}_pano_{n}.jpg" for room, n in
             (("09", 2), ("09", 4), ("09", 5), ("09", 6), ("17", 7), ("17", 8))]
EXAMPLE_PAIR = [ROOT / "examples/pair1/a.jpg", ROOT / "examples/pair1/b.jpg"]
# gpr's command line with every image decoded whole: no width is four times any width needed.
WHOLE = "import gprcli.image as image; image.DECODE_MARGIN = 1 << 40; from gprcli.cli import app; app()"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("images", nargs="*", type=Path)
    parser.add_argument("--width", type=int, default=11008, help="the enlarged panoramas' width (height: half)")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    import cv2

    sources = args.images or next(s for s in (OPEN_PLAN, EXAMPLE_PAIR) if all(p.exists() for p in s))
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for k, source in enumerate(sources):
            image = cv2.imread(str(source), cv2.IMREAD_COLOR)
            if image is None:
                sys.exit(f"{source}: not a readable image")
            large = cv2.resize(image, (args.width, args.width // 2), interpolation=cv2.INTER_CUBIC)
            paths.append(f"{tmp}/{k}_{source.stem}.jpg")
            cv2.imwrite(paths[-1], large, [cv2.IMWRITE_JPEG_QUALITY, 92])
        shipped = [sys.executable, "-m", "gprcli.cli"]
        whole = [sys.executable, "-c", WHOLE]
        jobs = {}
        for name, gpr in (("shipped", shipped), ("decoded whole", whole)):
            jobs[f"register, {name}"] = [*gpr, "register", *paths[:2], "-o", f"{tmp}/pose.json"]
            if len(paths) > 2:
                jobs[f"reconstruct of {len(paths)}, {name}"] = [*gpr, "reconstruct", *paths, "-o", f"{tmp}/room.obj"]
        times: dict[str, list[tuple[float, float]]] = {name: [] for name in jobs}
        for round_ in range(args.rounds + 1):
            for name, command in jobs.items():
                result = run(command)
                if round_:  # round 0 fills the disk cache
                    times[name].append(result)
    print(f"python bench/large.py {' '.join(sys.argv[1:])}   ({len(paths)} panoramas at {args.width} x "
          f"{args.width // 2}, median of {args.rounds} rounds)")
    print(f"{'':32s} {'seconds':>8s} {'peak MB':>8s}")
    for name, results in times.items():
        print(f"{name:32s} {statistics.median(s for s, _ in results):8.2f} "
              f"{statistics.median(m for _, m in results):8.0f}")


if __name__ == "__main__":
    main()
