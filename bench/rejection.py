"""Benchmark: does the confidence separate right registrations from pairs that share no evidence?

``python bench/rejection.py [--data ../shared/zind_sample] [--different 60] [--method auto]`` registers, with
the verifier's threshold off (every pair gets its best pose and a confidence):

- every same-room pair of the data (a pose is right when both its rotation and its translation direction
  are within 10 degrees of the ground truth);
- ``--different`` pairs of panoramas of different complete rooms of one tour's floor (spread evenly over all such
  pairs), which should be rejected unless their pose is right: two rooms of one home can share what they
  see (a doorway, the room beyond an opening), and a pose that agrees with the floor plan's (the two panos'
  ``floor_plan_transformation``, both errors under 10 degrees) is a right registration, counted apart;
- contentless pairs, which should be rejected: a black image against a white one, noise against a real
  panorama, a flat grey image against a real one.

A pair whose best pose too few SIFT matches fit (``VerifierConfig.min_bearing_inliers``) fails whatever the
threshold. It prints, per confidence threshold, the share of each group that the threshold rejects or keeps, and the
default threshold's row: different-room pairs rejected (of those whose best pose is wrong), the right
different-room poses kept, contentless pairs rejected, right same-room pairs kept, and wrong same-room
poses kept; and how alike the right same-room pairs and the wrong different-room ones look (the appearance
cue, :mod:`gprcli.registration.appearance`, is consulted for every pair here, so that every row is exact).
Images are decoded, and their wall directions and SIFT features computed, once.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from itertools import combinations
from pathlib import Path

import numpy as np
import torch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", default=str(Path(__file__).resolve().parents[2] / "shared" / "zind_sample"))
    parser.add_argument("--different", type=int, default=60)
    parser.add_argument("--method", default="auto")
    parser.add_argument("--weights", default=None)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from gprcli.data.zind import find_pairs, gt_pose, load_root
    from gprcli.estimate import Estimator
    from gprcli.metrics import rotation_error_deg, translation_error_deg
    from gprcli.pipeline import read_inputs
    from gprcli.registration.sift import extract_features
    from gprcli.registration.verifier import VerifierConfig

    default = VerifierConfig()
    # The threshold off, and the appearance consulted for every pair (not only where it can change the
    # outcome at the default threshold), so that every row of the table is exact.
    estimator = Estimator(args.method, args.weights,
                          verifier_config=dataclasses.replace(default, min_confidence=0.0,
                                                              appearance_below=math.inf))
    panos = load_root(Path(args.data))
    cache = {}
    looks_at = {}  # (key a, key b) -> the pair's appearance similarity

    def view(key, image_path=None, array=None):
        if key not in cache:
            if array is None:
                (image,), (full,) = read_inputs([image_path], estimator)
            else:
                from gprcli.image import resize_panorama
                from gprcli.pipeline import feature_image

                image, full = resize_panorama(array, estimator.input_size), feature_image(array)
            cache[key] = (image, full, estimator.wall_frame(full), extract_features(full))
        return cache[key]

    def is_right(reg, truth):
        return reg.ok and max(rotation_error_deg(reg.a_from_b, truth),
                              translation_error_deg(reg.a_from_b, truth)) < 10.0

    def confidence(key_a, key_b, **kw):
        a, b = view(*key_a), view(*key_b)
        estimate = estimator.estimate(a[0], b[0], a[1], b[1], (a[2], b[2]), (a[3], b[3]))
        reg = estimate.registration
        # A pair the bearings do not support fails at every threshold; otherwise its confidence decides.
        conf = reg.confidence if reg.ok else 0.0
        hyps = reg.extra.get("hypotheses", [])
        best = max(hyps, key=lambda h: h["score"]) if hyps else {}
        looks = reg.extra.get("appearance_similarity")
        print(f"  margin {reg.extra.get('margin', 0):.2f} matches {reg.correspondences} "
              f"inliers {best.get('bearing_inliers', 0)} agreement {best.get('agreement', 0):.3f} "
              f"appearance {'-' if looks is None else f'{looks:.3f}'}", file=sys.stderr)
        looks_at[key_a[0], key_b[0]] = reg.extra.get("appearance_similarity")
        return reg, conf

    same = []
    looks = {"right same-room": [], "wrong different-room": []}
    for pair in find_pairs(panos):
        reg, conf = confidence((pair.a.key, pair.a.image_path), (pair.b.key, pair.b.image_path))
        right = is_right(reg, pair.a_from_b)
        same.append((conf, right))
        if right:
            looks["right same-room"].append(looks_at[pair.a.key, pair.b.key])
        print(f"same      {pair.key:40s} conf {conf:.3f} {'right' if right else 'WRONG'}", file=sys.stderr)
    others = [(a, b) for a, b in combinations(sorted(panos, key=lambda p: p.key), 2)
              if a.tour == b.tour and a.floor == b.floor and a.complete_room != b.complete_room]
    step = max(1, len(others) // max(args.different, 1))
    different = []  # (confidence, whether the pose agrees with the floor plan's)
    for a, b in others[::step][: args.different]:
        reg, conf = confidence((a.key, a.image_path), (b.key, b.image_path))
        right = a.scale == b.scale and is_right(reg, gt_pose(a, b))
        different.append((conf, right))
        if not right:
            looks["wrong different-room"].append(looks_at[a.key, b.key])
        print(f"different {a.key} / {b.pano}: conf {conf:.3f}{' right by the floor plan' if right else ''}",
              file=sys.stderr)
    rng = np.random.default_rng(0)
    real = next(p for p in panos)
    shape = (512, 1024, 3)
    contentless = []
    for name_a, arr_a, name_b, arr_b in (
        ("black", np.zeros(shape, np.float32), "white", np.ones(shape, np.float32)),
        ("noise", rng.random(shape, dtype=np.float32), real.key, None),
        ("grey", np.full(shape, 0.5, np.float32), real.key, None),
    ):
        key_b = (name_b, None, arr_b) if arr_b is not None else (real.key, real.image_path)
        _, conf = confidence((name_a, None, arr_a), key_b)
        contentless.append(conf)
        print(f"contentless {name_a} / {name_b}: conf {conf:.3f}", file=sys.stderr)

    right = [c for c, ok in same if ok]
    wrong_different = [c for c, ok in different if not ok]
    right_different = [c for c, ok in different if ok]
    print(f"{len(same)} same-room pairs ({len(right)} registered right at the best hypothesis), "
          f"{len(different)} different-room pairs ({len(right_different)} registered right by the floor plan), "
          f"{len(contentless)} contentless pairs; method {args.method}")
    for name, values in looks.items():
        values = np.array([v for v in values if v is not None])
        if len(values):
            print(f"appearance similarity, {name} ({len(values)}): min {values.min():.3f}, 10/50/90th percentile "
                  + " / ".join(f"{q:.3f}" for q in np.percentile(values, [10, 50, 90])) + f", max {values.max():.3f}")
    print(f"{'threshold':>9} {'different rejected':>19} {'(all different)':>16} {'right different kept':>21} "
          f"{'contentless rejected':>21} {'right kept':>11} {'wrong kept':>11}")
    thresholds = sorted({0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, default.min_confidence})

    def share(values):
        return float(np.mean(values)) if len(values) else float("nan")

    for t in thresholds:
        mark = "  <- default" if math.isclose(t, default.min_confidence) else ""
        wrong_kept = sum(c >= t and not ok for c, ok in same)
        print(f"{t:9.2f} {share([c < t for c in wrong_different]):19.3f} "
              f"{share([c < t for c, _ in different]):16.3f} {share([c >= t for c in right_different]):21.3f} "
              f"{share([c < t for c in contentless]):21.3f} {share([c >= t for c in right]):11.3f} "
              f"{wrong_kept:11d}{mark}")


if __name__ == "__main__":
    main()
