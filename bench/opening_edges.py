"""Benchmark (a probe, nothing shipped uses it): can the image tell a closed layout's edge across an opening
from a wall, by the floor it sees beyond the edge?

``python bench/opening_edges.py --data ROOT [--limit N] [--beyond 1.2] [--thresholds 0.6 0.7 0.76]``

The shipped network closes each view's layout across the openings into the next partial room, and the
wall fit marks that edge a wall (``gprcli.layout.edges``). Through an opening the camera sees the floor run
on to the next space's wall, whose foot and ceiling line are another floor-and-ceiling edge pair farther
off; a wall has none behind it. Per column, the evidence for a wall at a depth is the boundary
refinement's (:func:`gprcli.layout.boundary.refine_depth`): the floor's edge strength plus the geometric
mean of the floor's and the ceiling's at that depth's rows, each over its 95th percentile near the refined
depth and capped at 1. An edge's *beyond* score is the median over its columns of the best evidence at
``--beyond`` to 8 times the edge's depth.

Each edge marked wall is sorted by the annotation: an *opening* where at least half of 16 points along it
lie within 0.2 camera heights of an annotated opening the view sees (``Panorama.seen``), a *wall* where
half lie within 0.15 of an annotated wall of ``layout_visible``, else *other*. Per threshold: how many of
each would be marked opening (beyond score above it), and the length of annotated wall that would lose its
mark.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True)
    parser.add_argument("--limit", type=int, default=None, help="at most this many views")
    parser.add_argument("--beyond", type=float, default=1.2, help="look from this many times the edge's depth")
    parser.add_argument("--thresholds", type=float, nargs="+", default=[0.5, 0.6, 0.7, 0.76])
    args = parser.parse_args()
    from gprcli.data.zind import load_root
    from gprcli.estimate import Estimator
    from gprcli.geometry.equirect import depth_to_boundary_v, u_to_lon, v_to_row
    from gprcli.layout import LayoutConfig, layout_from_boundaries
    from gprcli.layout.boundary import _strength_at_rows, edge_gradients
    from gprcli.layout.depth import horizon_depth_from_boundaries
    from gprcli.layout.edges import WALL, distance_to_segments
    from gprcli.metrics import annotated_edge_kinds
    from gprcli.pipeline import read_inputs

    views = [p for p in load_root(Path(args.data)) if p.is_inside and p.layout_visible is not None][: args.limit]
    estimator = Estimator("gprnet", None, LayoutConfig())
    offsets = np.arange(-0.3, math.log(8.0), 0.015)  # log depth about the refined depth
    near = np.abs(offsets) <= 0.3
    edges = []  # (truth, length, beyond score)
    for k, pano in enumerate(views):
        (image,), (full,) = read_inputs([pano.image_path], estimator)
        prediction = estimator.refined(estimator.predict(image, image), full, full)
        frame = estimator.wall_frame(full)
        layout = layout_from_boundaries(prediction.ceiling_v[0], prediction.floor_v[0], prediction.u, LayoutConfig(),
                                        None if frame is None else frame.plan_direction)
        depth, height = horizon_depth_from_boundaries(prediction.ceiling_v[0], prediction.floor_v[0])
        gradients = edge_gradients(full)
        h = gradients[1].shape[0]
        candidates = depth[:, None] * np.exp(offsets)[None]
        on_floor = _strength_at_rows(v_to_row(depth_to_boundary_v(candidates, 1.0), h),
                                     v_to_row(prediction.floor_v[0], h), gradients)
        on_ceiling = _strength_at_rows(v_to_row(depth_to_boundary_v(candidates, height - 1.0, floor=False), h),
                                       v_to_row(prediction.ceiling_v[0], h), gradients)
        on_floor = np.minimum(on_floor / (np.percentile(on_floor[:, near], 95) + 1e-6), 1.0)
        on_ceiling = np.minimum(on_ceiling / (np.percentile(on_ceiling[:, near], 95) + 1e-6), 1.0)
        beyond = (0.5 * (on_floor + np.sqrt(on_floor * on_ceiling)))[:, offsets > math.log(args.beyond)].max(1)
        lon = u_to_lon(np.asarray(prediction.u))
        openings = pano.seen.get("opening", np.zeros((0, 2, 2)))
        gt = np.asarray(pano.layout_visible, dtype=np.float64)
        gt_walls = np.array([kind == WALL for kind in annotated_edge_kinds(gt)])
        polygon = layout.polygon
        for e, kind in enumerate(layout.edge_kinds):
            if kind != WALL:
                continue
            a, b = polygon[e], polygon[(e + 1) % len(polygon)]
            samples = a + ((np.arange(16) + 0.5) / 16)[:, None] * (b - a)
            if len(openings) and np.mean(distance_to_segments(samples, openings[:, 0], openings[:, 1]).min(1) < 0.2) >= 0.5:
                truth = "opening"
            elif gt_walls.any() and np.mean(distance_to_segments(
                    samples, gt[gt_walls], np.roll(gt, -1, axis=0)[gt_walls]).min(1) < 0.15) >= 0.5:
                truth = "wall"
            else:
                truth = "other"
            start, span = math.atan2(a[0], a[1]), math.atan2(b[0], b[1]) - math.atan2(a[0], a[1])
            span = (span + math.pi) % (2 * math.pi) - math.pi
            turn = np.sign(span) * ((lon - start + math.pi) % (2 * math.pi) - math.pi)
            columns = (turn >= 0) & (turn <= abs(span))
            if columns.sum() >= 2:
                edges.append((truth, float(np.linalg.norm(b - a)), float(np.median(beyond[columns]))))
        print(f"\r{k + 1}/{len(views)}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)

    print(f"python bench/opening_edges.py {' '.join(sys.argv[1:])}   ({len(views)} views)")
    count = {t: sum(1 for e in edges if e[0] == t) for t in ("opening", "wall", "other")}
    wall_length = sum(e[1] for e in edges if e[0] == "wall")
    print(f"edges marked wall: {count['opening']} on an annotated opening, {count['wall']} on an annotated wall "
          f"({wall_length:.1f} camera heights), {count['other']} other")
    for truth in ("opening", "wall", "other"):
        scores = [e[2] for e in edges if e[0] == truth]
        if scores:
            print(f"  beyond score of the {truth} edges: 10th / 50th / 90th percentile "
                  + " / ".join(f"{q:.2f}" for q in np.percentile(scores, [10, 50, 90])))
    print(f"{'threshold':>9s} {'marked opening':>14s} {'on an opening':>13s} {'on a wall':>9s} {'wall length lost':>16s}")
    for threshold in args.thresholds:
        marked = [e for e in edges if e[2] > threshold]
        lost = sum(e[1] for e in marked if e[0] == "wall")
        print(f"{threshold:9.2f} {len(marked):14d} {sum(e[0] == 'opening' for e in marked):13d} "
              f"{sum(e[0] == 'wall' for e in marked):9d} {lost:16.1f}")


if __name__ == "__main__":
    main()
