"""Benchmark: what each step of the image refinement adds, on ZInD-format pairs.

``python bench/refine.py --data ROOT [--limit 100] [--weights W]`` predicts each pair once, measures both
views' wall directions and SIFT matches once, then scores the same predictions through:

1. ``network``: RANSAC and the outline refinement alone (``--no-refine``), the default layouts (walls);
2. ``+ rotation snap``: the rotation snapped to the wall directions, the translation refit;
3. ``+ SIFT direction``: the translation's direction from SIFT with the rotation held;
4. ``+ floor on edges``: as 3 on the prediction whose floor boundaries were moved onto the image's
   edges (:mod:`gprcli.layout.boundary`), registration included, the network's own floors where only those
   register (:func:`~gprcli.estimate.estimate_refined`): the default;
5. ``+ manhattan layout``: as 4, with ``--layout manhattan`` along the measured wall directions.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import torch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", required=True)
    parser.add_argument("--limit", type=int, default=100)
    parser.add_argument("--weights", default=None)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from gprcli.data.zind import find_pairs, load_root
    from gprcli.estimate import (
        Estimator,
        PairEstimate,
        estimate_from_prediction,
        estimate_refined,
        refine_with_images,
    )
    from gprcli.evaluate import score_pair
    from gprcli.layout import LayoutConfig
    from gprcli.layout.boundary import refine_boundaries
    from gprcli.layout.manhattan import manhattan_frame
    from gprcli.metrics import aggregate
    from gprcli.pipeline import read_inputs
    from gprcli.registration.snap import snap_registration

    pairs = find_pairs(load_root(Path(args.data)))[: args.limit]
    estimator = Estimator("gprnet", args.weights)
    default, manhattan = LayoutConfig(), LayoutConfig(polygon="manhattan")
    names = ("network", "+ rotation snap", "+ SIFT direction", "+ floor on edges", "+ manhattan layout")
    rows = {name: [] for name in names}
    for k, pair in enumerate(pairs):
        images, full = read_inputs([pair.a.image_path, pair.b.image_path], estimator)
        prediction = estimator.predict(*images)
        frames = tuple(manhattan_frame(f) for f in full)
        network = estimate_from_prediction(prediction, default)
        rows["network"].append(score_pair(pair, network, 0.0))
        reg = snap_registration(network.registration, *frames, network.layout_a, network.layout_b, prediction)
        rows["+ rotation snap"].append(score_pair(pair, dataclasses.replace(network, registration=reg), 0.0))
        reg, _ = refine_with_images(network, frames, *full)
        rows["+ SIFT direction"].append(score_pair(pair, dataclasses.replace(network, registration=reg), 0.0))
        refined = estimate_refined(prediction, refine_boundaries(prediction, *full), default)
        if refined.registration.ok:
            reg, _ = refine_with_images(refined, frames, *full)
            refined = dataclasses.replace(refined, registration=reg)
        rows["+ floor on edges"].append(score_pair(pair, refined, 0.0))
        layouts = estimate_from_prediction(refined.prediction, manhattan, frames=frames)
        manhattan_estimate = PairEstimate(layouts.layout_a, layouts.layout_b, refined.prediction, refined.registration)
        rows["+ manhattan layout"].append(score_pair(pair, manhattan_estimate, 0.0))
        print(f"\r{k + 1}/{len(pairs)}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    print(f"python bench/refine.py {' '.join(sys.argv[1:])}")
    print(f"{'':22s} {'R@5':>6s} {'R@10':>6s} {'T@5':>6s} {'T@10':>6s} {'rot med':>8s} {'dir med':>8s} "
          f"{'IoU2D':>6s} {'IoU3D':>6s} {'failed':>7s}")
    for name, results in rows.items():
        a = aggregate(results)
        print(f"{name:22s} {a['R_mAA@5']:6.3f} {a['R_mAA@10']:6.3f} {a['T_mAA@5']:6.3f} {a['T_mAA@10']:6.3f} "
              f"{a['rot_err_median']:8.2f} {a['trans_err_median']:8.2f} {a['iou2d_visible']:6.3f} "
              f"{a['iou3d_visible']:6.3f} {a['failed']:4d}/{a['pairs']}")


if __name__ == "__main__":
    main()
