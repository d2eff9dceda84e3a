"""Benchmark: many views of one room, `gpr reconstruct`'s chain, timed, with the plan's quality.

``python bench/multiview.py --data ROOT [--room complete_room_06] [--pairs all|ranked] [--runtime auto]``
reconstructs each complete room of ROOT that has three or more views with an image and a visible layout
(or only ``--room``) with :func:`gprcli.pipeline.reconstruct_files`, warm (the network loaded before the
clock starts), and prints per room: views, pairs registered, views placed, seconds, the peak resident
memory of the process so far, and the 2D IoU of the plan with ``layout_complete`` (view 0's frame) and
the rotation error of each placed view against the ground truth. Then, as fresh processes, the room's
cold ``gpr reconstruct`` (seconds, peak memory) against a cold ``gpr register`` of its first two views:
the reconstruction's cost in cold pairs.

``--pairs all`` registers every pair (:data:`gprcli.multiview.ALL_PAIRS`); ``ranked`` (the default) the
likeliest first, until every view is placed (:func:`gprcli.multiview.reconstruct`). ``--pairs-ahead N``
registers N pairs at once in the warm runs (:data:`gprcli.multiview.PAIRS_AHEAD`; 1: one at a time); the
cold processes always run the default. ``--no-cold`` leaves the cold processes out.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

from cold import run as cold  # bench/cold.py: wall seconds and peak memory of a fresh process


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", required=True)
    parser.add_argument("--room", default=None, help="one complete room id, e.g. complete_room_06")
    parser.add_argument("--pairs", choices=("all", "ranked"), default="ranked")
    parser.add_argument("--threads", type=int, default=2, help="torch's threads (with --runtime torch)")
    parser.add_argument("--runtime", default="auto", help="auto, onnx or torch (gprcli.runtime)")
    parser.add_argument("--pairs-ahead", type=int, default=None, help="pairs registered at once, warm runs")
    parser.add_argument("--no-cold", action="store_true", help="leave the cold processes out")
    args = parser.parse_args()
    if args.runtime == "torch":
        import torch

        torch.set_num_threads(args.threads)
    from gprcli.data.zind import gt_pose, load_root
    from gprcli.estimate import Estimator
    from gprcli.metrics import iou2d, rotation_error_deg
    from gprcli.pipeline import reconstruct_files

    if args.pairs_ahead is not None:
        import gprcli.multiview

        gprcli.multiview.PAIRS_AHEAD = args.pairs_ahead

    rooms: dict[str, list] = {}
    for p in load_root(Path(args.data)):
        if p.is_inside and p.layout_visible is not None and (args.room is None or p.complete_room == args.room):
            rooms.setdefault(p.room_key, []).append(p)
    rooms = {k: v for k, v in rooms.items() if len(v) >= 3}
    if not rooms:
        sys.exit(f"{args.data}: no complete room with three or more views")
    estimator = Estimator("auto", runtime=args.runtime)
    estimator.network  # noqa: B018 - warm: the network loaded before the clock starts
    print(f"python bench/multiview.py {' '.join(sys.argv[1:])}")
    print(f"{'room':36s} {'views':>5s} {'pairs':>5s} {'placed':>6s} {'seconds':>7s} {'peak MB':>7s} "
          f"{'IoU complete':>12s}  rotation errors (deg)")
    for key, views in rooms.items():
        start = time.perf_counter()
        rec = reconstruct_files([p.image_path for p in views], estimator, partial=True, pairs=args.pairs)
        seconds = time.perf_counter() - start
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        a = views[0]
        errors = []
        for view, pose in zip(views[1:], rec.poses[1:], strict=True):
            if pose is not None:
                gt = gt_pose(a, view)
                errors.append(f"{rotation_error_deg(pose, gt):.1f}")
            else:
                errors.append("-")
        iou = iou2d(rec.plan.polygon, a.layout_complete) if rec.plan is not None else float("nan")
        placed = sum(p is not None for p in rec.poses)
        print(f"{key:36s} {len(views):5d} {len(rec.estimates):5d} {placed:6d} {seconds:7.1f} {peak:7.0f} "
              f"{iou:12.3f}  {' '.join(errors)}", flush=True)
    if args.no_cold:
        return
    gpr = [sys.executable, "-m", "gprcli.cli"]
    options = ["--runtime", args.runtime] + (["--all-pairs"] if args.pairs == "all" else [])
    print(f"cold processes ({estimator.network.runtime}): {'room':24s} {'reconstruct s':>13s} {'peak MB':>7s} "
          f"{'register s':>10s} {'in cold pairs':>13s}")
    with tempfile.TemporaryDirectory() as tmp:
        for key, views in rooms.items():
            paths = [str(p.image_path) for p in views]
            cold(gpr + ["register", *paths[:2], "--runtime", args.runtime])  # warms the disk cache
            pair_s, _ = cold(gpr + ["register", *paths[:2], "--runtime", args.runtime])
            room_s, room_mb = cold(gpr + ["reconstruct", *paths, "-o", f"{tmp}/room.obj", "--partial", *options])
            print(f"{'':29s} {key[-24:]:24s} {room_s:13.1f} {room_mb:7.0f} {pair_s:10.2f} {room_s / pair_s:13.1f}")


if __name__ == "__main__":
    main()
