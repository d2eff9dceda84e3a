"""Training the W/D/O detector on cached backbone maps of ZInD-format tours (the synthetic worlds).

The GPR-Net backbone stays frozen (the shipped network's), so its maps of each panorama and of its mirror
image are computed once (:func:`extract`, in chunks that a later run reuses) and the head trains on them
in minutes. Augmentation: the mirror image, and turns of the panorama by multiples of 32 pixels (the
backbone's stride, where its circular padding makes the maps turn exactly with the image).

The checkpoint kept is the one with the best segment F1 (kind and column IoU >= 0.5,
:func:`gprcli.metrics.wdo_scores`) on the validation tours: synthetic, never the real sample.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from gprcli.atomic import atomic_path
from gprcli.data.zind import Panorama, load_root
from gprcli.image import read_panorama
from gprcli.model.gprnet import GPRNet
from gprcli.wdo.model import TAP_STRIDES, TAPS, WDOConfig, WDONet, save_wdo
from gprcli.wdo.targets import CLASSES, column_labels, column_targets

log = logging.getLogger(__name__)
CHUNK = 200  # panoramas per cache file


@dataclass
class Maps:
    """Cached backbone maps: per tap (P, 2, C, h, w) float16 (index 1: the mirror image), the column labels
    (P, 2, N), the panoramas' keys and the labelled columns' distances (:func:`with_distances`)."""

    taps: list[torch.Tensor]
    labels: torch.Tensor
    keys: list[str]
    distances: torch.Tensor | None = None  # (P, 2, N) float32, NaN off the labelled columns


def views(root: str | Path) -> list[Panorama]:
    """The panoramas of a data root that have an image and an annotation of what they see."""
    return [p for p in load_root(Path(root)) if p.image_path is not None and p.seen]


def jittered(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A training panorama with another look: colour jitter (:func:`gprcli.data.augment.colour_jitter`,
    strength 0.3) and a blur of up to 1 pixel, for the detector to lean less on the synthetic world's
    colours and sharpness."""
    import cv2

    from gprcli.data.augment import colour_jitter

    out = colour_jitter(image, rng, 0.3)
    sigma = rng.uniform(0.0, 1.0)
    return cv2.GaussianBlur(out, (0, 0), sigma) if sigma > 0.3 else out


@torch.no_grad()
def extract(panos: list[Panorama], network: GPRNet, cache_dir: str | Path, columns: int,
            batch_size: int = 8, progress: Callable[[int], None] | None = None, look: int = 0) -> Maps:
    """The backbone maps of ``panos`` and their mirror images, from ``cache_dir`` where a chunk was computed
    before (same panoramas, same backbone, same ``look``), else computed and written there. ``look`` 0 is
    the images as they are; k > 0 the k-th :func:`jittered` copy (seeded by k and the panorama)."""
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    backbone = network.backbone.eval()
    size = (network.config.image_width, network.config.image_height)
    fingerprint = repr(sum(float(p.double().sum()) for p in backbone.parameters()))
    parts = []
    for first in range(0, len(panos), CHUNK):
        chunk = panos[first : first + CHUNK]
        key = json.dumps([[str(p.image_path) for p in chunk], fingerprint, list(size), list(TAPS)]
                         + ([look] if look else []))
        file = cache_dir / f"{hashlib.sha1(key.encode()).hexdigest()}.pt"
        if file.exists():
            parts.append(torch.load(file))
            if progress:
                progress(len(chunk))
            continue
        taps: list[list[torch.Tensor]] = [[] for _ in TAPS]
        for i in range(0, len(chunk), batch_size):
            pixels = [read_panorama(p.image_path, size) for p in chunk[i : i + batch_size]]
            if look:
                pixels = [jittered(im, np.random.default_rng([look, first + i + k])) for k, im in enumerate(pixels)]
            images = torch.stack([torch.from_numpy(im).permute(2, 0, 1) for im in pixels])
            n = images.shape[0]
            maps = backbone.taps(torch.cat([images, torch.flip(images, dims=(-1,))]), TAPS)
            for t, m in zip(taps, maps, strict=True):
                t.append(torch.stack([m[:n], m[n:]], dim=1).half())
            if progress:
                progress(n)
        labels = torch.stack([torch.stack([torch.from_numpy(lab), torch.from_numpy(lab[::-1].copy())])
                              for lab in (column_labels(p.seen, columns) for p in chunk)])
        part = {"taps": [torch.cat(t) for t in taps], "labels": labels, "keys": [p.key for p in chunk]}
        with atomic_path(file) as tmp:
            torch.save(part, tmp)
        parts.append(part)
    return Maps(taps=[torch.cat([p["taps"][i] for p in parts]) for i in range(len(TAPS))],
                labels=torch.cat([p["labels"] for p in parts]), keys=[k for p in parts for k in p["keys"]])


def with_distances(maps: Maps, panos: list[Panorama]) -> Maps:
    """``maps`` with the distances of :func:`gprcli.wdo.targets.column_targets` (computed from the
    annotation, not cached) of the same panoramas, mirrored at index 1."""
    if [p.key for p in panos] != maps.keys:
        raise ValueError("with_distances: the panoramas are not the maps' own")
    columns = maps.labels.shape[-1]
    rows = []
    for p in panos:
        d = column_targets(p.seen, columns)[1]
        rows.append(np.stack([d, d[::-1]]))
    return dataclasses.replace(maps, distances=torch.from_numpy(np.stack(rows)).float())


def batch(maps: Maps, index: np.ndarray, rng: np.random.Generator, augment: bool
          ) -> tuple[list[torch.Tensor], torch.Tensor, torch.Tensor | None]:
    """Maps and labels of panoramas ``index``; with ``augment`` a random mirror and turn of each."""
    n = len(index)
    mirror = rng.integers(0, 2, n) if augment else np.zeros(n, dtype=np.int64)
    turns = maps.taps[-1].shape[-1]  # the stride-32 map's columns: one turn step each
    shift = rng.integers(0, turns, n) if augment else np.zeros(n, dtype=np.int64)
    idx, mir = torch.from_numpy(index), torch.from_numpy(mirror)
    out = []
    for tap, stride in zip(maps.taps, TAP_STRIDES, strict=True):
        x = tap[idx, mir].float()
        step = 32 // stride
        out.append(torch.stack([torch.roll(x[i], int(shift[i]) * step, dims=-1) for i in range(n)]))
    step = maps.labels.shape[-1] // turns

    def turned(t: torch.Tensor) -> torch.Tensor:
        return torch.stack([torch.roll(t[i], int(shift[i]) * step) for i in range(n)])

    distances = None if maps.distances is None else turned(maps.distances[idx, mir])
    return out, turned(maps.labels[idx, mir]), distances


@torch.no_grad()
def predict_maps(model: WDONet, maps: Maps, batch_size: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """(P, K, N) class probabilities and (P, N) distances of every panorama of ``maps`` (not mirrored)."""
    model.eval()
    probs, dists = [], []
    for i in range(0, len(maps.keys), batch_size):
        idx = np.arange(i, min(i + batch_size, len(maps.keys)))
        x, _, _ = batch(maps, idx, np.random.default_rng(0), augment=False)
        logits, log_distance = model(x)
        probs.append(torch.softmax(logits, dim=1).numpy())
        dists.append(torch.exp(log_distance).numpy())
    return np.concatenate(probs), np.concatenate(dists)


def train_wdo(train_maps: Maps, val_maps: Maps, val_panos: list[Panorama], out: str | Path, *,
              steps: int = 3000, batch_size: int = 32, lr: float = 2e-3, seed: int = 0,
              val_every: int = 250, config: WDOConfig = WDOConfig(), extra: dict | None = None,
              progress: Callable[[int, dict], None] | None = None) -> dict:
    """Train the head; write the best (validation segment F1) to ``out/best.safetensors`` and a log.

    Returns:
        The best validation scores, with the step.
    """
    from gprcli.metrics import end_point_error, wdo_scores
    from gprcli.wdo.detect import segments_from_probabilities

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = WDONet(config)
    counts = torch.bincount(train_maps.labels.flatten(), minlength=len(CLASSES)).double()
    weight = (counts.sum() / counts.clamp(min=1)).sqrt()
    weight = (weight / weight[0]).float()
    optimiser = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimiser, lambda s: min(1.0, (s + 1) / 100) * 0.5 * (1 + math.cos(math.pi * min(s, steps) / steps)))
    best: dict = {"f1": -1.0}
    start = time.time()
    for step in range(1, steps + 1):
        model.train()
        idx = rng.choice(len(train_maps.keys), batch_size, replace=False)
        x, y, distance = batch(train_maps, idx, rng, augment=True)
        logits, log_distance = model(x)
        loss = F.cross_entropy(logits, y, weight=weight)
        if distance is not None:
            known = torch.isfinite(distance)
            if known.any():
                loss = loss + (log_distance[known] - torch.log(distance[known])).abs().mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        schedule.step()
        if step % val_every == 0 or step == steps:
            probs, dists = predict_maps(model, val_maps)
            found = [segments_from_probabilities(p, d) for p, d in zip(probs, dists, strict=True)]
            scores = wdo_scores(found, [p.seen for p in val_panos])
            scores["end_error"] = end_point_error(found, val_panos)
            record = {"step": step, "loss": float(loss.detach()), "seconds": round(time.time() - start, 1), **scores}
            with open(out / "log.jsonl", "a") as f:
                f.write(json.dumps(record) + "\n")
            if progress:
                progress(step, record)
            if scores["f1"] > best["f1"]:
                best = record
                save_wdo(out / "best.safetensors", model, {**(extra or {}), "val": record})
    return best


def main(argv: list[str] | None = None) -> None:
    """``python -m gprcli.wdo.train --data ROOT [ROOT ...] --val-data ROOT --out DIR``."""
    import argparse

    from gprcli.estimate import DEFAULT_WEIGHTS
    from gprcli.model.checkpoint import load_checkpoint

    parser = argparse.ArgumentParser(prog="python -m gprcli.wdo.train", description=__doc__)
    parser.add_argument("--data", nargs="+", required=True, help="training tours (ZInD format)")
    parser.add_argument("--val-data", required=True, help="validation tours (ZInD format, never trained on)")
    parser.add_argument("--out", required=True)
    parser.add_argument("--cache", required=True, help="folder for the backbone maps")
    parser.add_argument("--weights", default=str(DEFAULT_WEIGHTS), help="the GPR-Net whose backbone it reads")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--val-every", type=int, default=250)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--looks", type=int, default=0, help="jittered copies of the training panoramas")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    torch.set_num_threads(args.threads)
    network, _, _ = load_checkpoint(args.weights)
    config = WDOConfig()
    train_panos = [p for root in args.data for p in views(root)]
    val_panos = views(args.val_data)
    log.info("%d training and %d validation panoramas", len(train_panos), len(val_panos))

    def counter(total: int, name: str) -> Callable[[int], None]:
        done = [0]

        def tick(n: int) -> None:
            done[0] += n
            if done[0] % 200 < n or done[0] == total:
                log.info("%s maps: %d / %d", name, done[0], total)
        return tick

    val_maps = extract(val_panos, network, args.cache, config.columns, progress=counter(len(val_panos), "val"))
    looks = [with_distances(extract(train_panos, network, args.cache, config.columns,
                                    progress=counter(len(train_panos), f"train (look {k})"), look=k), train_panos)
             for k in range(args.looks + 1)]
    train_maps = Maps(taps=[torch.cat([m.taps[i] for m in looks]) for i in range(len(TAPS))],
                      labels=torch.cat([m.labels for m in looks]), keys=[key for m in looks for key in m.keys],
                      distances=torch.cat([m.distances for m in looks]))
    val_maps = with_distances(val_maps, val_panos)
    extra = {"data": [str(Path(d).name) for d in args.data], "val_data": Path(args.val_data).name,
             "weights": Path(args.weights).name, "steps": args.steps, "seed": args.seed, "looks": args.looks}
    best = train_wdo(train_maps, val_maps, val_panos, args.out, steps=args.steps, batch_size=args.batch_size,
                     lr=args.lr, seed=args.seed, val_every=args.val_every, config=config, extra=extra,
                     progress=lambda step, r: log.info("step %d loss %.3f val P %.3f R %.3f F1 %.3f end %.3f", step,
                                                       r["loss"], r["precision"], r["recall"], r["f1"],
                                                       r["end_error"]))
    log.info("best: %s", json.dumps(best))


if __name__ == "__main__":
    main()
