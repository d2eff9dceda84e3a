"""Benchmark: the floor-boundary refinement on image edges, per view, against ground truth.

``python bench/boundary.py --data ROOT [--limit 100] [--weights W] [--config JSON]`` (``--config``:
:class:`~gprcli.layout.boundary.BoundaryConfig` fields, e.g. ``'{"search": 24}'``) predicts each pair once and scores
every view's boundaries and single-view layout (the default polygon, :class:`~gprcli.layout.LayoutConfig`;
2D IoU against the view's ``layout_visible``) three ways:

1. ``network``: the network's boundaries (``--no-refine``);
2. ``floor refined``: :func:`gprcli.layout.boundary.refine_boundaries` with ``joint`` off, the depth from the
   floor's edge alone and the network's height;
3. ``floor and ceiling (default)``: :func:`gprcli.layout.boundary.refine_boundaries`, the height where the
   ceiling's edge lies above the refined floor, the depth searched on both edges.

``--per-view`` also prints each view's IoU.

Boundary errors are in pixels of a 512-row panorama, over all columns of all views.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import torch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", required=True)
    parser.add_argument("--limit", type=int, default=100)
    parser.add_argument("--weights", default=None)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--config", default="{}", help="BoundaryConfig fields as JSON")
    parser.add_argument("--per-view", action="store_true", help="print each view's 2D IoU")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from gprcli.data.targets import pair_targets
    from gprcli.data.zind import find_pairs, load_root
    from gprcli.estimate import Estimator
    from gprcli.layout import LayoutConfig, layout_from_boundaries
    from gprcli.layout.boundary import BoundaryConfig, refine_boundaries
    from gprcli.metrics import iou2d
    from gprcli.pipeline import read_inputs

    config = BoundaryConfig(**json.loads(args.config))
    pairs = find_pairs(load_root(Path(args.data)))[: args.limit]
    estimator = Estimator("gprnet", args.weights)
    layout_config = LayoutConfig()
    names = ("network", "floor refined", "floor and ceiling (default)")
    configs = (None, dataclasses.replace(config, joint=False), config)
    floor_err, ceiling_err, iou = ({name: [] for name in names} for _ in range(3))
    views = []
    for k, pair in enumerate(pairs):
        images, full = read_inputs([pair.a.image_path, pair.b.image_path], estimator)
        prediction = estimator.predict(*images)
        truth = pair_targets(pair, prediction.columns)
        for name, variant in zip(names, configs, strict=True):
            refined = prediction if variant is None else refine_boundaries(prediction, *full, variant)
            for view, pano in enumerate((pair.a, pair.b)):
                layout = layout_from_boundaries(refined.ceiling_v[view], refined.floor_v[view], prediction.u,
                                                layout_config)
                iou[name].append(iou2d(layout.polygon, pano.layout_visible))
                floor_err[name].append(np.abs(refined.floor_v[view] - truth.floor_v[view]) * 256)
                ceiling_err[name].append(np.abs(refined.ceiling_v[view] - truth.ceiling_v[view]) * 256)
        views += [pair.a.key, pair.b.key]
        print(f"\r{k + 1}/{len(pairs)}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    print(f"python bench/boundary.py {' '.join(sys.argv[1:])}   ({2 * len(pairs)} views)")
    print(f"{'':32s} {'floor px median':>15s} {'p90':>6s} {'ceiling px median':>17s} {'p90':>6s} {'view IoU2D':>10s}")
    for name in names:
        f, c = np.concatenate(floor_err[name]), np.concatenate(ceiling_err[name])
        print(f"{name:32s} {np.median(f):15.2f} {np.percentile(f, 90):6.2f} {np.median(c):17.2f} "
              f"{np.percentile(c, 90):6.2f} {np.mean(iou[name]):10.3f}")
    if args.per_view:
        print(f"\n{'view':40s} " + " ".join(f"{name:>28s}" for name in names))
        for i, view in enumerate(views):
            print(f"{view:40s} " + " ".join(f"{iou[name][i]:28.3f}" for name in names))


if __name__ == "__main__":
    main()
