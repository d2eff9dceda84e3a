"""Benchmark: the per-view plan polygon of each ``--layout`` mode, on the annotated views of a data set.

``python bench/walls.py --data ROOT [--limit N] [--weights W] [--min-width W] [--threads 2]`` runs the
shipped network on
every panorama of ROOT that is inside a room and has a ``layout_visible`` (ZInD, or the ZInD-format
synthetic tours), as ``gpr layout`` does (:func:`gprcli.pipeline.layout_file`: the panorama as both views
of a pair, view A's boundaries refined on the image's edges, the wall direction measured from the
image). From that one prediction it builds the single-view plan with each polygon of
:class:`~gprcli.layout.LayoutConfig` (``walls``, the default; ``manhattan``; ``raw``) and prints per view
the annotated corner count and, per mode, the plan's vertex count and its 2D IoU against
``layout_visible`` (:func:`gprcli.metrics.iou2d`). The summary gives per mode the median over views of
vertices / annotated corners, the ratio of the median counts, the mean IoU, and the milliseconds of
:func:`~gprcli.layout.layout_from_boundaries` per view.

For the default polygon it also scores what each edge is (:mod:`gprcli.layout.edges`) against the
annotation's walls (``layout_visible`` less its occlusions, :func:`gprcli.metrics.annotated_edge_kinds`):
per view the share of the length marked wall that lies within 0.15 camera heights of an annotated wall
(``wall prec``), the share of the annotated walls' length found as wall (``wall rec``), and the median
distance of the plan's real corners (two walls meeting) to the nearest annotated real corner (``corner``,
camera heights); the summary sums the lengths over views and takes the median over all corners, for all
views and per kind of view (:func:`view_kind`: closet, hallway, open plan, single room).

``--min-width`` sets the widest gap taken for a door (:class:`gprcli.layout.openings.OpeningConfig`): ``inf``
closes every opening, as a network without an open boundary head does.

Targets for the default: median vertices at most 2 x the annotated corners, and mean IoU at most 0.01
below raw's; walls marked 0.9 right, corners 0.10 camera heights off (median).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
import torch

MODES = ("raw", "manhattan", "walls")
KINDS = ("single room", "open plan", "hallway", "closet")


def view_kind(pano, partial_rooms: dict[str, set[str]]) -> str:
    """A view's kind: a closet or a hallway by its ZInD label, else an open plan where its complete room has
    two or more partial rooms, else a single room."""
    label = (pano.label or "").lower()
    if "closet" in label:
        return "closet"
    if "hall" in label:
        return "hallway"
    return "open plan" if len(partial_rooms[pano.room_key]) > 1 else "single room"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", required=True)
    parser.add_argument("--limit", type=int, default=None, help="at most this many views")
    parser.add_argument("--weights", default=None)
    parser.add_argument("--min-width", type=float, default=None,
                        help="widest gap taken for a door, camera heights (inf: every opening closed)")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from gprcli.data.zind import load_root
    from gprcli.estimate import Estimator
    from gprcli.export.room_json import plan_edge_kinds, plan_outline
    from gprcli.fusion import fuse
    from gprcli.geometry.pose import Pose
    from gprcli.layout import LayoutConfig, layout_from_boundaries
    from gprcli.layout.openings import OpeningConfig
    from gprcli.metrics import annotated_edge_kinds, corner_errors, iou2d, wall_agreement
    from gprcli.pipeline import read_inputs

    default = LayoutConfig()
    if args.min_width is not None:
        default = dataclasses.replace(default, openings=OpeningConfig(min_width=args.min_width))
    configs = {mode: dataclasses.replace(default, polygon=mode) for mode in MODES}
    views = [p for p in load_root(Path(args.data)) if p.is_inside and p.layout_visible is not None]
    views = views[: args.limit]
    partial_rooms: dict[str, set[str]] = {}
    for pano in load_root(Path(args.data)):
        partial_rooms.setdefault(pano.room_key, set()).add(pano.partial_room)
    estimator = Estimator("gprnet", args.weights, default)
    rows = []
    seconds = {mode: 0.0 for mode in MODES}
    for k, pano in enumerate(views):
        # As pipeline.layout_file, with the one prediction shared by the three polygons.
        (image,), (full,) = read_inputs([pano.image_path], estimator)
        prediction = estimator.refined(estimator.predict(image, image), full, full)
        frame = estimator.wall_frame(full)
        direction = None if frame is None else frame.plan_direction
        row = {"view": pano.key, "corners": len(pano.layout_visible), "kind": view_kind(pano, partial_rooms)}
        for mode, config in configs.items():
            start = time.perf_counter()
            layout = layout_from_boundaries(prediction.ceiling_v[0], prediction.floor_v[0], prediction.u, config,
                                            direction)
            layout.polygon  # noqa: B018 - the polygon is fitted when first asked for: time the fit too
            seconds[mode] += time.perf_counter() - start
            plan = fuse([layout], [Pose.identity()])  # the plan `gpr layout` writes
            row[mode] = (len(plan.polygon), iou2d(plan.polygon, pano.layout_visible))
            if mode == default.polygon:
                ring = plan_outline(plan)
                kinds, gt_kinds = plan_edge_kinds(plan), annotated_edge_kinds(pano.layout_visible)
                row["wall_lengths"] = wall_agreement(ring, kinds, pano.layout_visible, gt_kinds)
                row["corners_off"] = corner_errors(ring, kinds, pano.layout_visible, gt_kinds)
        rows.append(row)
        print(f"\r{k + 1}/{len(views)}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    if not rows:
        sys.exit(f"{args.data}: no panorama with an image and a layout_visible")

    print(f"python bench/walls.py {' '.join(sys.argv[1:])}   ({len(rows)} views; default polygon: {default.polygon})")
    header = "".join(f" {mode + ' verts':>15s} {'IoU':>6s}" for mode in MODES)
    print(f"{'view':34s} {'corners':>7s}{header} {'wall prec':>9s} {'wall rec':>8s} {'corner':>7s}")

    def share(num: float, den: float) -> str:
        return f"{num / den:.3f}" if den > 0 else "-"

    for row in rows:
        cells = "".join(f" {row[m][0]:15d} {row[m][1]:6.3f}" for m in MODES)
        on, marked, found, annotated = row["wall_lengths"]
        off = row["corners_off"]
        corner = f"{np.median(off):7.3f}" if len(off) else f"{'-':>7s}"
        print(f"{row['view']:34s} {row['corners']:7d}{cells} {share(on, marked):>9s} {share(found, annotated):>8s} "
              f"{corner}")
    corners = np.array([r["corners"] for r in rows], dtype=float)
    print(f"\n{'mode':10s} {'median verts/corners':>20s} {'median verts / median corners':>30s} "
          f"{'mean IoU':>9s} {'ms/view':>8s}")
    summary = {}
    for mode in MODES:
        verts = np.array([r[mode][0] for r in rows], dtype=float)
        ious = np.array([r[mode][1] for r in rows])
        summary[mode] = (float(np.median(verts / corners)), float(np.median(verts) / np.median(corners)),
                         float(ious.mean()))
        print(f"{mode:10s} {summary[mode][0]:20.2f} {summary[mode][1]:30.2f} {summary[mode][2]:9.4f} "
              f"{1000 * seconds[mode] / len(rows):8.1f}")
    on, marked, found, annotated = np.sum([r["wall_lengths"] for r in rows], axis=0)
    off = np.concatenate([r["corners_off"] for r in rows])
    print(f"\ndefault ({default.polygon}) edges: {share(on, marked)} of the length marked wall lies within 0.15 "
          f"of an annotated wall (aim 0.9), {share(found, annotated)} of the annotated walls' length is found as "
          f"wall; real corners {np.median(off) if len(off) else float('nan'):.3f} camera heights from the "
          f"annotated ones (median of {len(off)}; aim 0.10)")
    print(f"\n{'kind of view':12s} {'views':>5s} {'mean IoU':>8s} {'wall prec':>9s} {'wall rec':>8s} {'corner':>7s}")
    for kind in KINDS:
        of_kind = [r for r in rows if r["kind"] == kind]
        if not of_kind:
            continue
        on, marked, found, annotated = np.sum([r["wall_lengths"] for r in of_kind], axis=0)
        off = np.concatenate([r["corners_off"] for r in of_kind])
        corner = f"{np.median(off):7.3f}" if len(off) else f"{'-':>7s}"
        iou = np.mean([r[default.polygon][1] for r in of_kind])
        print(f"{kind:12s} {len(of_kind):5d} {iou:8.3f} {share(on, marked):>9s} {share(found, annotated):>8s} {corner}")
    ratio, ratio_of_medians, mean_iou = summary[default.polygon]
    change = mean_iou - summary["raw"][2]
    print(f"\ndefault ({default.polygon}): median verts/corners {ratio:.2f} (target <= 2: "
          f"{'met' if ratio <= 2 else 'NOT met'}; ratio of medians {ratio_of_medians:.2f}); mean IoU minus raw's "
          f"{change:+.4f} (target >= -0.01: {'met' if change >= -0.01 else 'NOT met'})")


if __name__ == "__main__":
    main()
