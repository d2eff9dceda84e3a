"""Benchmark: calibrate the verifier's combination of cues (``gprcli.registration.verifier``).

``python bench/verifier.py --data ROOT [--data ROOT2] [--limit 100] [--consistent 0,50] [--vote 0,40]``
predicts each pair once, measures its wall directions, SIFT matches and the proposals once, then runs the
verifier with every combination of ``consistent_agreement_weight`` and ``network_vote`` (the rest at their
defaults) and prints R-mAA@10, T-mAA@10, the failures and the count of pairs with the rotation (and
translation direction) within 10 degrees, per root.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import sys
from pathlib import Path

import torch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", action="append", required=True)
    parser.add_argument("--limit", type=int, default=100)
    parser.add_argument("--consistent", default="0,50")
    parser.add_argument("--vote", default="0,40")
    parser.add_argument("--weights", default=None)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from gprcli.data.zind import find_pairs, load_root
    from gprcli.estimate import Estimator, estimate_refined
    from gprcli.metrics import PairResult, aggregate, rotation_error_deg, translation_error_deg
    from gprcli.pipeline import read_inputs
    from gprcli.registration.hypotheses import verifier_proposals
    from gprcli.registration.sift import match_panoramas, register_sift
    from gprcli.registration.verifier import VerifierConfig, verify

    estimator = Estimator("auto", args.weights)
    grid = list(itertools.product((float(x) for x in args.consistent.split(",")),
                                  (float(x) for x in args.vote.split(","))))
    for root in args.data:
        pairs = find_pairs(load_root(Path(root)))[: args.limit]
        cached = []
        for k, pair in enumerate(pairs):
            images, full = read_inputs([pair.a.image_path, pair.b.image_path], estimator)
            raw = estimator.predict(*images)
            network = estimate_refined(raw, estimator.refined(raw, *full), estimator.layout_config,
                                       estimator.ransac_config)
            frames = (estimator.wall_frame(full[0]), estimator.wall_frame(full[1]))
            matches = match_panoramas(*full)
            sift = register_sift(*full, matches=matches)
            proposals, vote = verifier_proposals(network.registration, sift)
            cached.append((pair, network, frames, matches, proposals, vote))
            print(f"\r{root}: {k + 1}/{len(pairs)} pairs prepared", end="", file=sys.stderr)
        print(file=sys.stderr)
        print(f"{root} ({len(pairs)} pairs)")
        print(f"{'consistent':>10} {'vote':>6} {'R@10':>6} {'T@10':>6} {'failed':>6} {'R<10':>5} {'R,T<10':>7}")
        for consistent, vote_weight in grid:
            config = dataclasses.replace(VerifierConfig(), consistent_agreement_weight=consistent,
                                         network_vote=vote_weight)
            results, right, both = [], 0, 0
            for pair, network, frames, matches, proposals, vote in cached:
                reg = verify(network.layout_a, network.layout_b, network.prediction, frames, matches, proposals,
                             config, network=vote)
                if not reg.ok:
                    results.append(PairResult(key=pair.key, failed=True))
                    continue
                r_err = rotation_error_deg(reg.a_from_b, pair.a_from_b)
                t_err = translation_error_deg(reg.a_from_b, pair.a_from_b)
                right += r_err < 10
                both += r_err < 10 and t_err < 10
                results.append(PairResult(key=pair.key, rot_err_deg=r_err, trans_err_deg=t_err))
            summary = aggregate(results)
            print(f"{consistent:10.1f} {vote_weight:6.1f} {summary['R_mAA@10']:6.3f} {summary['T_mAA@10']:6.3f} "
                  f"{summary['failed']:6d} {right:5d} {both:7d}")


if __name__ == "__main__":
    main()
