"""Benchmark: the floor-boundary refinement on image edges, per view, against ground truth.

``python bench/boundary.py --data ROOT [--limit 100] [--weights W] [--config JSON]`` (``--config``:
:class:`~gprcli.boundary.BoundaryConfig` fields, e.g. ``'{"search": 24}'``) predicts each pair once and scores
every view's boundaries and single-view layout (the default polygon, :class:`~gprcli.layout.LayoutConfig`;
2D IoU against the view's ``layout_visible``) four ways:

1. ``network``: the network's boundaries (``--no-refine``);
2. ``floor refined (default)``: :func:`gprcli.boundary.refine_floor`, the layout's depth from the refined
   floor alone;
3. ``floor refined, network ceiling``: the refined floor averaged with the network's ceiling, as the
   layout treats two independent boundaries;
4. ``floor and ceiling refined``: both boundaries searched on the edges.

Boundary errors are in pixels of a 512-row panorama, over all columns of all views.
"""

from __future__ import annotations

import argparse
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
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from gprcli.boundary import BoundaryConfig, edge_gradients, refine_boundary, refine_floor
    from gprcli.data.targets import pair_targets
    from gprcli.data.zind import find_pairs, load_root
    from gprcli.layout import LayoutConfig, layout_from_boundaries
    from gprcli.metrics import iou2d
    from gprcli.pipeline import Estimator, read_inputs

    config = BoundaryConfig(**json.loads(args.config))
    pairs = find_pairs(load_root(Path(args.data)))[: args.limit]
    estimator = Estimator("gprnet", args.weights)
    layout_config = LayoutConfig()
    names = ("network", "floor refined (default)", "floor refined, network ceiling", "floor and ceiling refined")
    floor_err, ceiling_err, iou = ({name: [] for name in names} for _ in range(3))
    for k, pair in enumerate(pairs):
        images, full = read_inputs([pair.a.image_path, pair.b.image_path], estimator)
        prediction = estimator.predict(*images)
        default = refine_floor(prediction, *full, config)
        truth = pair_targets(pair, prediction.columns)
        for view, (pano, image) in enumerate(zip((pair.a, pair.b), full, strict=True)):
            gradients = edge_gradients(image, config)
            ceiling, floor = prediction.ceiling_v[view], prediction.floor_v[view]
            refined_ceiling = refine_boundary(ceiling, gradients, config)
            # (ceiling, floor) of the layout, and the ceiling whose error is reported: the default's ceiling
            # is derived from its floor, so its boundary error is the network's.
            variants = {
                names[0]: (ceiling, floor, ceiling),
                names[1]: (default.ceiling_v[view], default.floor_v[view], ceiling),
                names[2]: (ceiling, default.floor_v[view], ceiling),
                names[3]: (refined_ceiling, default.floor_v[view], refined_ceiling),
            }
            for name, (c, f, reported) in variants.items():
                layout = layout_from_boundaries(c, f, prediction.u, layout_config)
                iou[name].append(iou2d(layout.polygon, pano.layout_visible))
                floor_err[name].append(np.abs(f - truth.floor_v[view]) * 256)
                ceiling_err[name].append(np.abs(reported - truth.ceiling_v[view]) * 256)
        print(f"\r{k + 1}/{len(pairs)}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    print(f"python bench/boundary.py {' '.join(sys.argv[1:])}   ({2 * len(pairs)} views)")
    print(f"{'':32s} {'floor px median':>15s} {'p90':>6s} {'ceiling px median':>17s} {'p90':>6s} {'view IoU2D':>10s}")
    for name in names:
        f, c = np.concatenate(floor_err[name]), np.concatenate(ceiling_err[name])
        print(f"{name:32s} {np.median(f):15.2f} {np.percentile(f, 90):6.2f} {np.median(c):17.2f} "
              f"{np.percentile(c, 90):6.2f} {np.mean(iou[name]):10.3f}")


if __name__ == "__main__":
    main()
