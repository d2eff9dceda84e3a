"""Benchmark: calibrate the verifier's combination of cues (``gprcli.registration.verifier``).

``python bench/verifier.py --data ROOT [--data ROOT2] [--limit 100] [--agreement 0,2,5] [--network 0,0.02]``
predicts each pair once, measures its wall directions, SIFT matches and the proposals once, then runs the
verifier with every combination of ``agreement_weight`` and ``network_weight`` (its threshold off) and
prints R-mAA@10, T-mAA@10 and the count of pairs with the rotation (and translation direction) within 10
degrees, per root.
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
    parser.add_argument("--agreement", default="0,2,5")
    parser.add_argument("--network", default="0,0.02")
    parser.add_argument("--weights", default=None)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from gprcli.data.zind import find_pairs, load_root
    from gprcli.metrics import PairResult, aggregate, rotation_error_deg, translation_error_deg
    from gprcli.pipeline import Estimator, estimate_refined, read_inputs
    from gprcli.registration.verifier import VerifierConfig, verify
    from gprcli.sift import match_panoramas, register_sift

    estimator = Estimator("auto", args.weights)
    grid = list(itertools.product((float(x) for x in args.agreement.split(",")),
                                  (float(x) for x in args.network.split(","))))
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
            proposals = {"sift": sift.a_from_b.rotation_deg} if sift.ok else {}
            if network.registration.ok:
                pose = network.registration.extra.get("ransac_pose", network.registration.a_from_b)
                proposals["gprnet"] = pose.rotation_deg
            cached.append((pair, network, frames, matches, proposals))
            print(f"\r{root}: {k + 1}/{len(pairs)} pairs prepared", end="", file=sys.stderr)
        print(file=sys.stderr)
        print(f"{root} ({len(pairs)} pairs)")
        print(f"{'agreement':>9} {'network':>8} {'R@10':>6} {'T@10':>6} {'R<10':>5} {'R,T<10':>7}")
        for wa, wn in grid:
            config = dataclasses.replace(VerifierConfig(), agreement_weight=wa, network_weight=wn,
                                         min_confidence=0.0)
            results, right, both = [], 0, 0
            for pair, network, frames, matches, proposals in cached:
                reg = verify(network.layout_a, network.layout_b, network.prediction, frames, matches, proposals,
                             config)
                r_err = rotation_error_deg(reg.a_from_b, pair.a_from_b)
                t_err = translation_error_deg(reg.a_from_b, pair.a_from_b)
                right += r_err < 10
                both += r_err < 10 and t_err < 10
                results.append(PairResult(key=pair.key, rot_err_deg=r_err, trans_err_deg=t_err))
            summary = aggregate(results)
            print(f"{wa:9.2f} {wn:8.3f} {summary['R_mAA@10']:6.3f} {summary['T_mAA@10']:6.3f} {right:5d} {both:7d}")


if __name__ == "__main__":
    main()
