"""Benchmark: what each answer of the default method rests on, right answers beside wrong ones.

``python bench/answers.py --data ROOT [--per-kind N] [--all]`` registers the pairs
of ROOT with ``auto`` (the first N of each kind, same and across partial rooms, with ``--per-kind``) and
prints, for every pair it answers, whether the answer is right (rotation and translation direction within
10 deg) and what the verifier chose it on: the SIFT matches that fit the pose, which cue gave its
rotation and its translation, the margin over the best other rotation, the layouts' weight and best
agreement, the confidence and the appearance similarity (where consulted). ``--all`` also lists the
pairs the verifier refuses, with the reason. The summary counts the right and wrong answers per kind and
per translation source.

Look here before changing how the verifier answers: a rule chosen on these columns is chosen on
synthetic validation pairs (``homes_val2``), then checked on other pairs and on the real ones.
"""

from __future__ import annotations

import argparse
import collections
import sys

import torch
from pairs import add_pair_arguments, load_pairs  # bench/pairs.py


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_pair_arguments(parser)
    parser.add_argument("--all", action="store_true", help="list the refused pairs too")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from gprcli.estimate import Estimator
    from gprcli.metrics import rotation_error_deg, translation_error_deg
    from gprcli.pipeline import DecodedViews

    pairs = load_pairs(args)
    estimator = Estimator("auto")
    views = DecodedViews(estimator)
    print(f"python bench/answers.py {' '.join(sys.argv[1:])}   ({len(pairs)} pairs)")
    print(f"{'pair':44s} {'kind':6s} {'answer':6s} {'rot':>6s} {'dir':>6s} {'SIFT':>8s} {'rotation':10s} "
          f"{'translation':20s} {'margin':>6s} {'layout w':>8s} {'agree':>5s} {'conf':>5s} {'looks':>5s}")
    counts: collections.Counter = collections.Counter()
    for pair in pairs:
        (image_a, full_a), (image_b, full_b) = views.get(pair.a.image_path), views.get(pair.b.image_path)
        reg = estimator.estimate(image_a, image_b, full_a, full_b).registration
        kind = "same" if pair.same_partial_room else "across"
        extra = reg.extra
        if not reg.ok:
            counts[kind, "refused"] += 1
            if args.all:
                print(f"{pair.key:44s} {kind:6s} {'-':6s} {reg.reason}")
            continue
        rot = rotation_error_deg(reg.a_from_b, pair.a_from_b)
        direction = translation_error_deg(reg.a_from_b, pair.a_from_b)
        right = rot <= 10 and direction <= 10
        source = extra.get("translation_from", "")
        counts[kind, "right" if right else "wrong"] += 1
        counts[source, "right" if right else "wrong"] += 1
        best = max(extra.get("hypotheses", [{}]), key=lambda h: h.get("score", 0.0))
        looks = extra.get("appearance_similarity")
        print(f"{pair.key:44s} {kind:6s} {'right' if right else 'WRONG':6s} {rot:6.1f} {direction:6.1f} "
              f"{reg.inliers:3d}/{reg.correspondences:<4d} {extra.get('rotation_from', ''):10s} {source:20s} "
              f"{extra.get('margin', float('nan')):6.1f} {extra.get('layout_weight', float('nan')):8.2f} "
              f"{best.get('agreement', float('nan')):5.2f} {reg.confidence:5.2f} "
              f"{'-' if looks is None else f'{looks:.2f}':>5s}", flush=True)
    print()
    for key in ("same", "across"):
        print(f"{key:6s} pairs: {counts[key, 'right']} right, {counts[key, 'wrong']} wrong, "
              f"{counts[key, 'refused']} refused")
    sources = sorted({k[0] for k in counts if k[0] not in ("same", "across")})
    for source in sources:
        print(f"translation from {source}: {counts[source, 'right']} right, {counts[source, 'wrong']} wrong")


if __name__ == "__main__":
    main()
