"""Benchmark: doors, windows and openings found in each view, against the annotation.

``python bench/wdo.py --data ROOT [--wdo W] [--limit N] [--threads 2]`` runs the W/D/O detector
(:mod:`gprcli.wdo`) on every panorama of ROOT with an annotation of what it sees
(:attr:`gprcli.data.zind.Panorama.seen`: ``layout_visible``'s doors, windows and openings and
``layout_raw``'s openings; ``layout_raw``'s where a pano has no visible layout). A detected segment is
right where an annotated one of its kind overlaps its columns by an IoU of at least 0.5
(:func:`gprcli.metrics.wdo_matches`).

Per view it prints the annotated and detected counts and the matches; the summary gives precision and
recall, all kinds and per kind, and the median end-point error in camera heights of the matched doors
and windows: the end points from the detector's own distances (``detector``, what the structure cue
uses, :mod:`gprcli.registration.structure`), and for comparison the detected columns' rays cut by the
view's own plan as ``gpr layout`` draws it (``plan``) and by the annotated layout (``annotation``).

Aims (issue 26): recall 0.7, end-point error 0.15 camera heights.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", required=True)
    parser.add_argument("--wdo", default=None, help="W/D/O checkpoint (default: the shipped one)")
    parser.add_argument("--limit", type=int, default=None)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from gprcli.data.zind import load_root
    from gprcli.estimate import Estimator
    from gprcli.fusion import fuse
    from gprcli.geometry.pose import Pose
    from gprcli.layout import LayoutConfig, layout_from_boundaries
    from gprcli.metrics import wdo_matches, wdo_scores
    from gprcli.pipeline import read_inputs
    from gprcli.wdo.detect import detect, place_on_layout
    from gprcli.wdo.model import DEFAULT_WDO_WEIGHTS, load_wdo
    from gprcli.wdo.targets import CLASSES, ordered_ends

    views = [p for p in load_root(Path(args.data)) if p.image_path is not None and p.seen][: args.limit]
    if not views:
        sys.exit(f"{args.data}: no panorama with an image and an annotation of what it sees")
    estimator = Estimator("gprnet", None, LayoutConfig())
    detector, _ = load_wdo(args.wdo or DEFAULT_WDO_WEIGHTS)
    kinds = CLASSES[1:]
    found_all, seen_all, rows = [], [], []
    errors: dict[str, list[float]] = {"detector": [], "plan": [], "annotation": []}
    for k, pano in enumerate(views):
        (image,), (full,) = read_inputs([pano.image_path], estimator)
        prediction = estimator.refined(estimator.predict(image, image), full, full)
        frame = estimator.wall_frame(full)
        layout = layout_from_boundaries(prediction.ceiling_v[0], prediction.floor_v[0], prediction.u,
                                        estimator.layout_config, None if frame is None else frame.plan_direction)
        plan = fuse([layout], [Pose.identity()]).polygon
        annotated = pano.layout_visible if pano.layout_visible is not None else pano.layout_raw
        (found,) = detect(detector, estimator.model.backbone, [image])
        matches = wdo_matches(found, pano.seen)
        for i, kind, j in matches:
            if kind == "opening":
                continue
            truth = ordered_ends(pano.seen[kind][j])
            if found[i].points is not None:
                errors["detector"] += list(np.linalg.norm(found[i].points - truth, axis=1))
            for name, polygon in (("plan", plan), ("annotation", annotated)):
                ends = place_on_layout(found[i], polygon)
                errors[name] += [float(e) for e in np.linalg.norm(ends - truth, axis=1) if np.isfinite(e)]
        found_all.append(found)
        seen_all.append(pano.seen)
        rows.append((pano.key, pano.label or "", {kd: len(pano.seen.get(kd, ())) for kd in kinds},
                     {kd: sum(s.kind == kd for s in found) for kd in kinds}, len(matches)))
        print(f"\r{k + 1}/{len(views)}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)

    print(f"python bench/wdo.py {' '.join(sys.argv[1:])}   ({len(rows)} views)")
    head = " ".join(f"{kd[:4] + ' a/d':>9s}" for kd in kinds)
    print(f"{'view':30s} {'label':14s} {head} {'matched':>7s}")
    for key, label, seen, found, matched in rows:
        cells = " ".join(f"{seen[kd]:4d}/{found[kd]:<4d}" for kd in kinds)
        print(f"{key:30s} {label[:14]:14s} {cells} {matched:7d}")
    scores = wdo_scores(found_all, seen_all)
    print(f"\n{'kind':8s} {'annotated':>9s} {'detected':>8s} {'precision':>9s} {'recall':>6s}")
    for kd in kinds:
        print(f"{kd:8s} {scores[kd + '_seen']:9d} {scores[kd + '_found']:8d} {scores[kd + '_precision']:9.3f} "
              f"{scores[kd + '_recall']:6.3f}")
    print(f"{'all':8s} {scores['seen']:9d} {scores['found']:8d} {scores['precision']:9.3f} {scores['recall']:6.3f}"
          f"   (aim: recall 0.7)")
    for name, values in errors.items():
        median = f"{np.median(values):.3f}" if values else "-"
        print(f"door and window end-point error, {name}: median {median} camera heights over {len(values)} "
              "end points (aim 0.15)")


if __name__ == "__main__":
    main()
