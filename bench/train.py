"""Benchmark: training pairs per second on this CPU for several model configurations.

``python bench/train.py [--steps 5] [--batch 4] [--threads 2]`` times full optimiser steps (forward with
the cycle queries, backward, Adam) on random images and self-consistent random targets, after one warm-up
step, and prints one line per configuration.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from gprcli.model.gprnet import GPRNet, ModelConfig
from gprcli.model.losses import LossConfig, targets_from_predictions
from gprcli.train import TrainConfig
from gprcli.train.optimizer import LossModule, make_optimizer
from gprcli.types import Prediction

CONFIGS = {
    "paper: resnet50, 6+6 layers, 512x256": dict(backbone="resnet50", pretrained=False,
                                                 num_encoder_layers=6, num_decoder_layers=6),
    "default: lite0, 3+3 layers, 512x256": dict(),
    "lite0, 3+3, 512x256, frozen backbone": dict(),
    "lite0, 3+3, 512x256, cached backbone features (CPU default)": dict(),
    "lite0, 3+3, 256x128": dict(image_height=128, image_width=256),
}


def random_targets(batch: int, n: int, rng: np.random.Generator):
    u = (np.arange(n) + 0.5) / n
    preds = [
        Prediction(u, -rng.uniform(0.1, 0.5, (2, n)), rng.uniform(0.2, 0.6, (2, n)), rng.random((2, n)),
                   (rng.random((2, n)) > 0.3).astype(float))
        for _ in range(batch)
    ]
    return targets_from_predictions(preds, np.full((batch, 2), 2.6))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--batch", type=int, default=4)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--only", default=None, help="substring of the configurations to run")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"python bench/train.py --steps {args.steps} --batch {args.batch} --threads {args.threads}")
    rng = np.random.default_rng(0)
    for name, overrides in CONFIGS.items():
        if args.only and args.only not in name:
            continue
        torch.manual_seed(0)
        config = ModelConfig.from_dict(overrides)
        model = GPRNet(config).train()
        if "frozen" in name or "cached" in name:
            for p in model.backbone.parameters():
                p.requires_grad_(False)
        module = LossModule(model, LossConfig(), cycle=True)
        optimizer = make_optimizer(model, TrainConfig())
        targets = random_targets(args.batch, config.num_queries, rng)
        images = [torch.rand(args.batch, 3, config.image_height, config.image_width) for _ in range(2)]
        cached = "cached" in name
        if cached:
            with torch.no_grad():
                images = [model.backbone(x) for x in images]
        times = []
        for step in range(args.steps + 1):
            start = time.perf_counter()
            terms = module(images[0], images[1], targets, cached)
            optimizer.zero_grad(set_to_none=True)
            terms["total"].backward()
            optimizer.step()
            if step > 0:
                times.append(time.perf_counter() - start)
        per_step = float(np.median(times))
        print(f"{name:60s} {args.batch / per_step:6.2f} pairs/s ({per_step:.2f} s per step of {args.batch})")


if __name__ == "__main__":
    main()
