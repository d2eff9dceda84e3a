"""Regenerate the bundled examples: `python examples/make_examples.py` (synthetic tours of seed 4242).

Each examples/pairN/ holds two panoramas of one synthetic room (a.jpg, b.jpg, 1024x512) and the ground
truth pose of b in a's frame (gt_pose.json, the gpr-pose/1 layout), taken from the first pair of tour N.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

from gprcli.data.synth import synthesize
from gprcli.data.zind import find_pairs, load_tour

HERE = Path(__file__).resolve().parent


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for n, tour in enumerate(synthesize(Path(tmp), 3, seed=4242, size=(1024, 512)), start=1):
            pair = find_pairs(load_tour(tour))[0]
            out = HERE / f"pair{n}"
            out.mkdir(exist_ok=True)
            shutil.copyfile(pair.a.image_path, out / "a.jpg")
            shutil.copyfile(pair.b.image_path, out / "b.jpg")
            gt = {
                "format": "gpr-pose/1",
                "status": "ok",
                "a": "a.jpg",
                "b": "b.jpg",
                "a_from_b": pair.a_from_b.to_dict(),
                "units": "camera_height",
                "camera_height_m": pair.a.meters_per_unit,
                "ceiling_height": pair.a.ceiling_height,
                "method": "ground truth",
                "source": f"gpr synth --seed 4242, tour {tour.name}, {pair.key}",
            }
            (out / "gt_pose.json").write_text(json.dumps(gt, indent=2) + "\n")
            print(out, pair.key)


if __name__ == "__main__":
    main()
