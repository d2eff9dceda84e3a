"""Benchmark: single-view plans through openings, for a network with an open boundary head.

``python bench/openings.py --data ROOT --weights W [--widths 0,0.65,0.8,1.0] [--limit N] [--json OUT]`` runs
the network on every annotated view of ROOT as ``gpr layout`` does (``bench/walls.py``: the panorama as
both views, the boundaries refined on the image's edges, straight walls) and scores the plan's 2D IoU
against ``layout_visible`` per view, with each view's boundary taken:

- ``closed``: from the closed boundary head (what a network without an open head gives);
- ``open``: from the open boundary head, every column;
- ``wX``: the closed boundary but over the gaps wider than X camera heights, where the open one
  (:func:`gprcli.layout.openings.through_openings` at ``OpeningConfig(min_width=X)``; ``w0`` opens every gap);
- ``wXd`` (with ``--doors``): the same, but a gap that a door found by the W/D/O detector covers
  (:mod:`gprcli.wdo`, the shipped detector over the network's backbone) stays closed.

It prints the mean IoU per kind of view (``bench/walls.py``'s :func:`view_kind`) and per view, with each
view's gaps (:func:`gprcli.layout.openings.gaps`: first column of 256, columns, width in camera heights) and
how much farther the open boundary's floor lies than the closed one's at most (``farthest``). The weights
must have an open boundary head (``gpr train --model '{"open_boundary": true}'``, model card).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from walls import view_kind  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True)
    parser.add_argument("--weights", required=True, help="a checkpoint with an open boundary head")
    parser.add_argument("--widths", default="0,0.65,0.8,1.0", help="door widths to try, camera heights")
    parser.add_argument("--limit", type=int, default=None, help="at most this many views")
    parser.add_argument("--json", default=None, help="write the per-view IoUs here")
    parser.add_argument("--doors", action="store_true", help="also each width with the detected doors kept closed")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from gprcli.data.zind import load_root
    from gprcli.estimate import Estimator
    from gprcli.fusion import fuse
    from gprcli.geometry.equirect import boundary_v_to_depth
    from gprcli.geometry.pose import Pose
    from gprcli.layout import LayoutConfig, layout_from_boundaries
    from gprcli.layout.openings import OpeningConfig, gaps, through_openings
    from gprcli.metrics import iou2d
    from gprcli.pipeline import read_inputs

    panoramas = load_root(Path(args.data))
    views = [p for p in panoramas if p.is_inside and p.layout_visible is not None][: args.limit]
    partial_rooms: dict[str, set[str]] = {}
    for pano in panoramas:
        partial_rooms.setdefault(pano.room_key, set()).add(pano.partial_room)
    estimator = Estimator("gprnet", args.weights, LayoutConfig())
    widths = [float(w) for w in args.widths.split(",")]
    variants = ["closed", "open"] + [f"w{w:g}" for w in widths]
    gated = [f"w{w:g}d" for w in widths] if args.doors else []
    rows = []
    for k, pano in enumerate(views):
        (image,), (full,) = read_inputs([pano.image_path], estimator)
        if args.doors:
            prediction, segments = estimator.predict_and_detect(image, image)
            doors = tuple([s for s in found if s.kind == "door"] for found in segments)
        else:
            prediction, doors = estimator.predict(image, image), None
        if prediction.open_floor_v is None:
            sys.exit(f"{args.weights}: the network has no open boundary head")
        frame = estimator.wall_frame(full)
        direction = None if frame is None else frame.plan_direction
        row = {"view": pano.key, "kind": view_kind(pano, partial_rooms),
               "gaps": [(int(run[0]), int(run.size), round(width, 2))
                        for run, width in gaps(prediction.u, prediction.floor_v[0], prediction.open_floor_v[0])],
               "farthest": float(np.max(boundary_v_to_depth(prediction.open_floor_v[0], 1.0)
                                        / boundary_v_to_depth(prediction.floor_v[0], 1.0)))}
        for name, width in zip(variants + gated, [None, None] + widths + widths, strict=True):
            if name == "closed":
                chosen = prediction
            elif name == "open":
                chosen = dataclasses.replace(prediction, floor_v=prediction.open_floor_v,
                                             ceiling_v=prediction.open_ceiling_v)
            else:
                chosen = through_openings(prediction, OpeningConfig(min_width=width),
                                          doors if name.endswith("d") else None)
            # The choice made here, not again in the estimator's own pass.
            chosen = dataclasses.replace(chosen, open_floor_v=None, open_ceiling_v=None)
            refined = estimator.refined(chosen, full, full)
            layout = layout_from_boundaries(refined.ceiling_v[0], refined.floor_v[0], refined.u, LayoutConfig(),
                                            direction)
            row[name] = iou2d(fuse([layout], [Pose.identity()]).polygon, pano.layout_visible)
        rows.append(row)
        print(f"\r{k + 1}/{len(views)}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    if not rows:
        sys.exit(f"{args.data}: no panorama with an image and a layout_visible")
    print(f"python bench/openings.py {' '.join(sys.argv[1:])}   ({len(rows)} views; 2D IoU)")
    variants += gated
    header = " ".join(f"{v:>7s}" for v in variants)
    print(f"{'kind of view':12s} {'views':>5s} {header}")
    for kind in sorted({r["kind"] for r in rows}) + ["all"]:
        of_kind = [r for r in rows if kind == "all" or r["kind"] == kind]
        print(f"{kind:12s} {len(of_kind):5d} " + " ".join(f"{np.mean([r[v] for r in of_kind]):7.3f}" for v in variants))
    print(f"\n{'view':34s} {'kind':12s} {header} {'farthest':>8s}  gaps")
    for row in rows:
        print(f"{row['view']:34s} {row['kind']:12s} " + " ".join(f"{row[v]:7.3f}" for v in variants)
              + f" {row['farthest']:8.2f}  {row['gaps']}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
