"""Benchmark: the structure cue's weight, by kind of pair (same or across partial rooms).

``python bench/structure.py --data ROOT --weights-list 0 4 8 [--landmarks doors|corners|both] [--per-kind N]
[--csv-prefix P]``
runs ``gpr eval``'s chain (:func:`gprcli.evaluate.evaluate`, method ``auto``) on the pairs of ROOT once
per structure weight (:attr:`gprcli.registration.verifier.VerifierConfig.structure_weight`: what one door,
window or opening of B laid on one of A is worth, in SIFT inliers; 0 is the cue off) and prints, per
weight and kind of pair, how many pairs there are, how many it answers at the default confidence and how
many answers are right (rotation and translation direction within 10 deg), with R-mAA@10 and T-mAA@10.
``--landmarks`` chooses them: the detected doors and windows (``doors``, the default), each view's real
corners (``corners``: :func:`gprcli.registration.structure.corner_landmarks`, no detector), or both.

Choose the weight here on synthetic validation pairs, then confirm on the real ones.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import torch
from pairs import add_pair_arguments, load_pairs  # bench/pairs.py


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_pair_arguments(parser)
    parser.add_argument("--weights-list", type=float, nargs="+", default=[0.0, 4.0, 8.0])
    parser.add_argument("--landmarks", choices=("doors", "corners", "both"), default="doors")
    parser.add_argument("--csv-prefix", default=None, help="write each weight's per-pair CSV as PREFIX<w>.csv")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from gprcli.estimate import Estimator
    from gprcli.evaluate import evaluate, write_csv
    from gprcli.layout import LayoutConfig
    from gprcli.metrics import PAIR_KINDS, aggregate, answering_by_kind
    from gprcli.registration.structure import StructureConfig
    from gprcli.registration.verifier import VerifierConfig

    pairs = load_pairs(args)
    print(f"python bench/structure.py {' '.join(sys.argv[1:])}   ({len(pairs)} pairs)")
    print(f"{'weight':>6s} {'kind':22s} {'pairs':>5s} {'answered':>8s} {'right':>5s} {'R-mAA@10':>8s} "
          f"{'T-mAA@10':>8s}")
    for weight in args.weights_list:
        structure = StructureConfig(kinds=() if args.landmarks == "corners" else StructureConfig().kinds,
                                    corners=args.landmarks != "doors")
        config = dataclasses.replace(VerifierConfig(), structure_weight=weight, structure=structure)
        estimator = Estimator("auto", None, LayoutConfig(), verifier_config=config)
        results = evaluate(pairs, "auto", estimator=estimator)
        if args.csv_prefix:
            write_csv(results, f"{args.csv_prefix}{weight:g}.csv")
        table = answering_by_kind(results, [config.min_confidence])[f"{config.min_confidence:.2f}"]
        for kind in ("all", *PAIR_KINDS):
            if kind not in table:
                continue
            rows = [r for r in results if kind == "all" or r.same_partial_room == (kind == PAIR_KINDS[0])]
            summary = aggregate(rows)
            row = table[kind]
            print(f"{weight:6g} {kind:22s} {row['pairs']:5d} {row['answered']:8d} {row['right']:5d} "
                  f"{summary['R_mAA@10']:8.3f} {summary['T_mAA@10']:8.3f}", flush=True)


if __name__ == "__main__":
    main()
