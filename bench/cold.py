"""Benchmark: a cold `gpr register` against a plain SIFT script, same pair, same run.

Each round starts, as fresh processes and in turn: ``bench/plain_sift.py`` (OpenCV SIFT + upright RANSAC,
the baseline) on the images as decoded and at 1024 wide, ``gpr register`` (ONNX Runtime: the default
where it is installed) and ``gpr register --runtime torch``. Wall time and peak memory (max RSS) of each process; medians over
``--rounds`` after one warm-up round that fills the disk cache. The ratio is the plain script's time over
`gpr`'s: at least 1.0 means `gpr register` is as fast as the plain script. The package's modules are
compiled to bytecode first, as ``pip install`` does and as the first run of an editable install does
(where ``PYTHONDONTWRITEBYTECODE`` is set, every run would compile them again: about 0.1 s of a cold
``gpr register``).

``python bench/cold.py [--rounds 5] [A B]`` (default pair: the shared sample's pano_2 and pano_4, else
examples/pair1).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT.parent / "shared/zind_sample/000/panos"
REAL_PAIR = [SAMPLE / "floor_01_partial_room_09_pano_2.jpg", SAMPLE / "floor_01_partial_room_09_pano_4.jpg"]
EXAMPLE_PAIR = [ROOT / "examples/pair1/a.jpg", ROOT / "examples/pair1/b.jpg"]


def run(command: list[str]) -> tuple[float, float]:
    """Wall seconds and peak memory (MB) of one fresh process; raises if it fails (``bench/multiview.py``
    times its processes with it too)."""
    start = time.perf_counter()
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(process.pid, 0)
    seconds = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status) not in (0, 3):  # 3: a pair the verifier refuses, still a full run
        raise SystemExit(f"{' '.join(command)} failed: {process.stderr.read().decode()[-2000:]}")
    return seconds, usage.ru_maxrss / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("images", nargs="*", type=Path)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    pair = args.images or (REAL_PAIR if all(p.exists() for p in REAL_PAIR) else EXAMPLE_PAIR)
    pair = [str(p) for p in pair]
    gpr = [sys.executable, "-m", "gprcli.cli", "register", *pair]
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(ROOT / "gprcli")], check=True)
    with tempfile.TemporaryDirectory() as tmp:
        commands = {
            "plain SIFT script": [sys.executable, str(ROOT / "bench/plain_sift.py"), *pair],
            "plain SIFT, 1024 wide": [sys.executable, str(ROOT / "bench/plain_sift.py"), *pair, "--width", "1024"],
            "gpr register (onnx)": [*gpr, "-o", f"{tmp}/onnx.json", "--runtime", "onnx"],
            "gpr register (torch)": [*gpr, "-o", f"{tmp}/torch.json", "--runtime", "torch"],
        }
        times = {name: [] for name in commands}
        memory = {name: [] for name in commands}
        for round_ in range(args.rounds + 1):
            for name, command in commands.items():
                seconds, mb = run(command)
                if round_:  # the first round warms the disk cache
                    times[name].append(seconds)
                    memory[name].append(mb)
    print(f"pair: {pair[0]} {pair[1]}; {args.rounds} rounds, {os.cpu_count()} cores")
    plain = statistics.median(times["plain SIFT script"])
    print(f"{'':24s} {'median s':>9s} {'min s':>7s} {'peak MB':>8s} {'ratio':>6s}")
    for name in commands:
        median = statistics.median(times[name])
        print(f"{name:24s} {median:9.2f} {min(times[name]):7.2f} {max(memory[name]):8.0f} {plain / median:6.2f}")


if __name__ == "__main__":
    main()
