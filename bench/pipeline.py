"""Benchmark: seconds per stage of one pair, warm, and a whole cold `gpr register` process.

Stages marked (gprnet) run only for ``--method gprnet``, (auto) only for the default ``auto``; the two
warm totals add the stages each method runs. The appearance cue runs only for pairs whose geometric
evidence is weak (:func:`gprcli.registration.verifier.confidence`): a third total adds it to ``auto``'s.

``python bench/pipeline.py [--weights W] [--runtime auto] [--repeat 5] [--threads 2] [A B]`` (default pair:
examples/pair1). Each stage is timed over --repeat runs after one warm-up and the median is printed;
the cold figure is the wall time of ``gpr register A B`` as a fresh process (interpreter start, imports,
model load, everything), median of 3.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(fn, repeat: int):
    fn()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("images", nargs="*", default=[ROOT / "examples/pair1/a.jpg", ROOT / "examples/pair1/b.jpg"])
    parser.add_argument("--weights", default=None)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--threads", type=int, default=2, help="torch's threads (with --runtime torch)")
    parser.add_argument("--runtime", default="auto", help="auto, onnx or torch (gprcli.runtime)")
    args = parser.parse_args()
    if args.runtime == "torch":
        import torch

        torch.set_num_threads(args.threads)
    from gprcli.estimate import Estimator, PairEstimate, layouts_from_prediction, refine_with_images
    from gprcli.export import write_all
    from gprcli.fusion import fuse
    from gprcli.geometry.pose import Pose
    from gprcli.layout.boundary import refine_boundaries
    from gprcli.pipeline import read_inputs
    from gprcli.registration import register_prediction
    from gprcli.registration.appearance import AppearanceConfig, describe, similarity
    from gprcli.registration.hypotheses import verifier_proposals
    from gprcli.registration.sift import match_panoramas, register_sift
    from gprcli.registration.verifier import verify

    a, b = (Path(p) for p in args.images[:2])
    start = time.perf_counter()
    estimator = Estimator("gprnet", args.weights, runtime=args.runtime)
    estimator.network  # noqa: B018
    load = time.perf_counter() - start
    rows = [("model load (in process)", load)]
    only = {}  # stage -> the one method that runs it
    t, ((ia, ib), (fa, fb)) = timed(lambda: read_inputs([a, b], estimator), args.repeat)
    rows.append(("decode + resize both images", t))
    t, frames = timed(lambda: (estimator.forget_views(), (estimator.wall_frame(fa), estimator.wall_frame(fb)))[1],
                      args.repeat)
    rows.append(("wall directions (both images)", t))
    t, pred = timed(lambda: (estimator.forget_views(), estimator.predict(ia, ib))[1], args.repeat)
    rows.append(("network forward, new views", t))
    t, pred = timed(lambda: estimator.predict(ia, ib), args.repeat)
    rows.append(("network forward, views seen before", t))
    only["network forward, views seen before"] = "a view's later pairs"
    t, pred = timed(lambda: refine_boundaries(pred, fa, fb), args.repeat)
    rows.append(("boundaries on image edges", t))
    def fitted(layouts):  # a layout's walls are fitted when first asked for: time the fits with the layouts
        return tuple(layout for layout in layouts if layout.polygon is not None)

    t, (la, lb) = timed(lambda: fitted(layouts_from_prediction(pred, estimator.layout_config, frames)),
                        args.repeat)
    rows.append(("layouts from boundaries (with the wall fits)", t))
    t, reg = timed(lambda: register_prediction(la, lb, pred, estimator.ransac_config), args.repeat)
    rows.append(("registration (RANSAC + refit)", t))
    if reg.ok:
        network = PairEstimate(la, lb, pred, reg)
        t, _ = timed(lambda: refine_with_images(network, frames, fa, fb, estimator.ransac_config), args.repeat)
        rows.append(("image refinement (snap + SIFT)", t))
        only["image refinement (snap + SIFT)"] = "gprnet"
    t, matches = timed(lambda: match_panoramas(fa, fb), args.repeat)
    rows.append(("SIFT features + matches", t))
    t, sift = timed(lambda: register_sift(fa, fb, depth_a=la.depth, depth_b=lb.depth, u_grid=pred.u,
                                          matches=matches), args.repeat)
    rows.append(("SIFT upright RANSAC (a proposal)", t))
    network = PairEstimate(la, lb, pred, reg)
    proposals, vote = verifier_proposals(reg, sift)
    t, reg = timed(lambda: verify(la, lb, pred, frames, matches, proposals, network=vote), args.repeat)
    rows.append(("verifier (hypotheses, cues)", t))
    for name in ("SIFT features + matches", "SIFT upright RANSAC (a proposal)", "verifier (hypotheses, cues)"):
        only[name] = "auto"
    start = time.perf_counter()
    from gprcli.runtime import load_describer

    width = AppearanceConfig().width
    describing = load_describer(args.runtime, (width, width // 2))
    rows.append(("appearance network load", time.perf_counter() - start))
    t, _ = timed(lambda: similarity(describe(describing, fa), describe(describing, fb)), args.repeat)
    rows.append(("appearance cue (both images)", t))
    only["appearance network load"] = only["appearance cue (both images)"] = "weak pairs"
    pose = reg.a_from_b if reg.ok else Pose.identity()
    t, plan = timed(lambda: fuse([la, lb], [Pose.identity(), pose]), args.repeat)
    rows.append(("fusion", t))
    with tempfile.TemporaryDirectory() as tmp:
        t, _ = timed(lambda: write_all(plan, Path(tmp) / "room.obj"), args.repeat)
    rows.append(("exports (obj, svg, dxf, json)", t))
    warm = {m: sum(v for k, v in rows[1:] if only.get(k, m) == m) for m in ("gprnet", "auto")}
    warm["auto, weak evidence"] = warm["auto"] + dict(rows)["appearance cue (both images)"]
    cold = []
    cmd = [sys.executable, "-m", "gprcli.cli", "register", str(a), str(b), "--runtime", args.runtime]
    if args.weights:
        cmd += ["--weights", str(args.weights)]
    for _ in range(3):
        start = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=False)
        cold.append(time.perf_counter() - start)
    print(f"python bench/pipeline.py {' '.join(sys.argv[1:])}   ({estimator.network.runtime}, {reg.status})")
    for name, value in rows:
        tag = f" ({only[name]})" if name in only else ""
        print(f"  {name + tag:43s} {value * 1000:8.1f} ms")
    for method, value in warm.items():
        print(f"  {'warm pair, end to end, ' + method:43s} {value * 1000:8.1f} ms")
    print(f"  {'cold `gpr register` process (auto)':43s} {statistics.median(cold) * 1000:8.1f} ms")


if __name__ == "__main__":
    main()
