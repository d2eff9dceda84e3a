"""Benchmark: when `gpr reconstruct` stops registering pairs (:class:`gprcli.multiview.StopRule`).

``python bench/stopping.py --data ROOT [--min-views 5] [--values 3,2,3f2s]`` registers, for each complete room
of ROOT with at least ``--min-views`` views (images and visible layouts), its pairs in the ranked order of
:func:`gprcli.multiview.reconstruct`, each pair once (every value reuses the estimates it shares with the
others: the same poses), and prints per room and in all, for each rule: the pairs registered, the views
placed and the plan's 2D IoU with the complete room (view 0's frame). Fewer pairs is a faster
reconstruction; choose on the homes world's validation rooms (``homes_val2``), then confirm on the shared
sample (``python bench/multiview.py --data ../shared/zind_sample``).

A rule is written ``R[fF][s][tT]``: ``R`` registered pairs per view (``min_registered``), ``fF`` a view
settled after ``F`` failed pairs (``max_failed``), ``s`` the pairs of settled, joined views skipped
(``skip_settled``), ``tT`` a view given up when ``T`` of its pairs did not join it (``max_tries``): ``3``
is 3 registered pairs and nothing else, ``3f2st5`` adds the three others.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True)
    parser.add_argument("--min-views", type=int, default=5)
    parser.add_argument("--values", default="3,2,1", help="rules to compare, R[fF][s][tT] each (see above)")
    args = parser.parse_args()
    values = args.values.split(",")
    from gprcli.data.zind import load_root
    from gprcli.estimate import Estimator
    from gprcli.metrics import iou2d
    from gprcli.multiview import StopRule, reconstruct

    def rule(text: str) -> StopRule:
        found = re.fullmatch(r"(\d+)(?:f(\d+))?(s?)(?:t(\d+))?", text)
        if found is None:
            sys.exit(f"--values: {text!r} is not R[fF][s][tT]")
        failed, tries = (None if x is None else int(x) for x in (found[2], found[4]))
        return StopRule(int(found[1]), failed, found[3] == "s", tries)

    rules = {v: rule(v) for v in values}
    from gprcli.pipeline import read_inputs

    rooms: dict[str, list] = {}
    for p in load_root(Path(args.data)):
        if p.is_inside and p.layout_visible is not None:
            rooms.setdefault(p.room_key, []).append(p)
    rooms = {k: v for k, v in rooms.items() if len(v) >= args.min_views}
    if not rooms:
        sys.exit(f"{args.data}: no complete room with {args.min_views} or more views")
    estimator = Estimator("auto")
    register = estimator.estimate
    print(f"python bench/stopping.py {' '.join(sys.argv[1:])}   ({len(rooms)} rooms)")
    print(f"{'room':40s} {'views':>5s} " + " ".join(f"{f'{v}: pairs placed IoU':>22s}" for v in values))
    totals = {v: [0, 0, 0, 0.0] for v in values}  # pairs, placed, views, IoU sum
    for key, views in rooms.items():
        images, full = read_inputs([p.image_path for p in views], estimator)
        kept = {}

        def once(a, b, full_a=None, full_b=None, frames=None, features=None, matches=None, *, kept=kept):
            k = (id(a), id(b))
            if k not in kept:
                kept[k] = register(a, b, full_a, full_b, frames, features, matches)
            return kept[k]

        estimator.estimate = once
        cells = []
        for v in values:
            rec = reconstruct(images, estimator, full_images=full, partial=True, stop=rules[v])
            placed = sum(p is not None for p in rec.poses)
            iou = iou2d(rec.plan.polygon, views[0].layout_complete) if rec.plan is not None else 0.0
            for i, x in enumerate((len(rec.estimates), placed, len(views), iou)):
                totals[v][i] += x
            cells.append(f"{len(rec.estimates):>8d} {placed:>6d} {iou:>6.3f}")
        estimator.estimate = register
        print(f"{key:40s} {len(views):>5d} " + " ".join(f"{c:>22s}" for c in cells), flush=True)
    n = len(rooms)
    print(f"{'all':40s} {'':>5s} " + " ".join(
        f"{f'{t[0]:>8d} {t[1]:>3d}/{t[2]:<3d}{t[3] / n:>6.3f}':>22s}" for t in totals.values()))


if __name__ == "__main__":
    main()
