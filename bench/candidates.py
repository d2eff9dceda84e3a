"""Benchmark: where the default method loses a pair, by kind of pair: its hypotheses, its candidates, or its choice.

``python bench/candidates.py --data ROOT [--per-kind N]`` registers the pairs of ROOT with ``auto`` (the
first N of each kind, same and across partial rooms, with ``--per-kind``) and sorts each pair by the first
step of the verifier (:mod:`gprcli.registration.verifier`) that loses it:

- *no rotation*: no rotation hypothesis is within 10 deg of the truth;
- *no candidate*: some hypothesis has the right rotation, but none of the candidate poses that the cues
  give it (bearings, network, structure) has the right rotation and translation direction (within 10 deg);
- *outscored*: a right candidate exists, but a wrong one scores higher;
- *refused*: the best-scored candidate is right, and the verifier refuses the pair (the reason's kind);
- *answered*: the answer is right.

A cue that adds candidates moves pairs out of *no candidate*; a better score moves them out of
*outscored*; the refusal rules decide *refused*. Choose on synthetic validation pairs (``homes_val2``),
then look at the real ones.
"""

from __future__ import annotations

import argparse
import collections
import sys

from pairs import add_pair_arguments, load_pairs  # bench/pairs.py

STEPS = ("no rotation", "no candidate", "outscored", "refused", "answered wrong", "answered")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_pair_arguments(parser)
    parser.add_argument("--list", action="store_true", help="print every pair's step")
    args = parser.parse_args()
    from gprcli.estimate import Estimator
    from gprcli.geometry.pose import Pose
    from gprcli.metrics import rotation_error_deg, translation_error_deg
    from gprcli.pipeline import DecodedViews

    pairs = load_pairs(args)
    estimator = Estimator("auto")
    views = DecodedViews(estimator)
    print(f"python bench/candidates.py {' '.join(sys.argv[1:])}   ({len(pairs)} pairs)")
    counts: collections.Counter = collections.Counter()
    reasons: collections.Counter = collections.Counter()
    for n, pair in enumerate(pairs):
        (image_a, full_a), (image_b, full_b) = views.get(pair.a.image_path), views.get(pair.b.image_path)
        reg = estimator.estimate(image_a, image_b, full_a, full_b).registration
        truth = pair.a_from_b

        def right(pose: Pose, truth=truth) -> tuple[bool, bool]:
            rotation = rotation_error_deg(pose, truth) <= 10
            return rotation, rotation and translation_error_deg(pose, truth) <= 10

        candidates = sorted(reg.extra.get("hypotheses", []), key=lambda h: -h["score"])
        checks = [right(Pose(h["rotation_deg"], tuple(h["translation"]))) for h in candidates]
        if reg.ok:
            step = "answered" if right(reg.a_from_b)[1] else "answered wrong"
        elif not any(r for r, _ in checks):
            step = "no rotation"
        elif not any(full for _, full in checks):
            step = "no candidate"
        elif not checks[0][1]:
            step = "outscored"
        else:
            step = "refused"
            reasons[reg.reason.split(":")[0].split(" (")[0]] += 1
        kind = "same" if pair.same_partial_room else "across"
        counts[kind, step] += 1
        if args.list:
            print(f"{pair.key:44s} {kind:6s} {step}", flush=True)
        else:
            print(f"\r{n + 1}/{len(pairs)}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    print(f"{'kind of pair':22s} {'pairs':>5s} " + " ".join(f"{s:>14s}" for s in STEPS))
    for kind, label in (("same", "same partial room"), ("across", "across partial rooms")):
        total = sum(counts[kind, s] for s in STEPS)
        if total:
            print(f"{label:22s} {total:5d} " + " ".join(f"{counts[kind, s]:14d}" for s in STEPS))
    if reasons:
        print("refused with the best candidate right: " + "; ".join(f"{r} ({c})" for r, c in reasons.most_common()))


if __name__ == "__main__":
    main()
