"""Benchmark: registration methods side by side on the same pairs, through the same metrics.

``python bench/registration.py --data ROOT [--data ROOT ...] [--methods oracle,gprnet,sift,auto] [--limit N]``
prints, per data set, R-mAA@5/10, T-mAA@5/10, median rotation and translation-direction errors, the
failure rate and seconds per pair. The network is loaded once and shared (sift uses its layouts for
the translation's length and the fused plan).
"""

from __future__ import annotations

import argparse
import logging
import math

from gprcli.data.zind import find_pairs, load_root
from gprcli.estimate import Estimator
from gprcli.evaluate import evaluate
from gprcli.metrics import aggregate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", action="append", required=True)
    parser.add_argument("--methods", default="oracle,gprnet,sift")
    parser.add_argument("--weights", default=None)
    parser.add_argument("--limit", type=int, default=None)
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    methods = args.methods.split(",")
    shared = Estimator("gprnet", args.weights) if {"gprnet", "sift", "auto"} & set(methods) else None
    estimators = {"gprnet": shared}
    for method in {"sift", "auto"} & set(methods):
        estimators[method] = Estimator(method, args.weights, model=shared.model)
    header = f"{'data':28s} {'method':7s} {'R@5':>6s} {'R@10':>6s} {'T@5':>6s} {'T@10':>6s} " \
             f"{'rot med':>8s} {'dir med':>8s} {'IoU2D':>6s} {'failed':>8s} {'s/pair':>7s}"
    print("python bench/registration.py " + " ".join(f"--data {d}" for d in args.data) + f" --methods {args.methods}"
          + (f" --limit {args.limit}" if args.limit else ""))
    print(header)
    for root in args.data:
        pairs = find_pairs(load_root(root))[: args.limit]
        for method in methods:
            results = evaluate(pairs, method, estimator=estimators.get(method))
            s = aggregate(results)

            def f(x):
                return "   nan" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:6.3f}"

            print(f"{str(root)[-28:]:28s} {method:7s} {f(s['R_mAA@5'])} {f(s['R_mAA@10'])} {f(s['T_mAA@5'])} "
                  f"{f(s['T_mAA@10'])} {s['rot_err_median']:8.2f} {s['trans_err_median']:8.2f} "
                  f"{f(s['iou2d_visible'])} {s['failed']:3d}/{s['pairs']:<4d} {s['seconds_per_pair']:7.2f}")


if __name__ == "__main__":
    main()
