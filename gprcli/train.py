"""`gpr train`: GPR-Net training on ZInD-format tours (real or `gpr synth`), on one CPU or under torchrun.

One process: ``gpr train --data ROOT --out runs/NAME``. Many (DistributedDataParallel, gloo on CPU, nccl
on GPU): ``torchrun --nproc_per_node K -m gprcli.train --data ROOT --out runs/NAME`` or the same through
``gpr train``; the distributed sampler gives each rank its share and rank 0 validates and writes.

A run folder holds ``last.safetensors`` and ``best.safetensors`` (weights + resolved model config +
format version), ``optimizer.pt`` (for ``--resume``), ``train_config.json``, ``data.json`` (what it was
trained on) and ``log.jsonl`` (one line per logged step and per validation).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.utils.data import DataLoader, Dataset

from gprcli.atomic import atomic_path, write_text
from gprcli.data.augment import augment
from gprcli.data.targets import pair_targets
from gprcli.data.zind import Pair, find_pairs, load_root
from gprcli.errors import InputError
from gprcli.image import read_panorama
from gprcli.model.checkpoint import load_checkpoint, save_checkpoint
from gprcli.model.gprnet import GPRNet, ModelConfig
from gprcli.model.losses import LossConfig, targets_from_predictions, training_losses

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on (written to ``train_config.json``; unknown keys are an error).

    Attributes:
        data: training roots (ZInD layout); val_data: held-out roots (default: ``val_fraction`` of the
            tours of ``data``, chosen by seed).
        out: the run folder.
        model: overrides of :class:`ModelConfig` fields.
        steps: optimiser steps in all; batch_size: pairs per step and process.
        lr, backbone_lr: Adam learning rates of the transformer and heads, and of the backbone.
        val_every: steps between validations (through the real registration and fusion code).
        val_pairs: at most this many held-out pairs per validation.
        log_every: steps between log lines.
        augment: independent yaw per view, joint mirror, A/B swap, colour jitter.
        cycle: train the cycle-consistency losses.
        workers: data-loading processes per training process.
        threads: torch intra-op threads (0: leave torch's default).
        seed: everything random derives from it.
    """

    data: tuple[str, ...] = ()
    out: str = "runs/default"
    val_data: tuple[str, ...] = ()
    val_fraction: float = 0.1
    model: dict = field(default_factory=dict)
    steps: int = 2000
    batch_size: int = 4
    lr: float = 1e-4
    backbone_lr: float = 1e-5
    val_every: int = 500
    val_pairs: int = 64
    log_every: int = 10
    augment: bool = True
    cycle: bool = True
    workers: int = 1
    threads: int = 0
    seed: int = 0

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> TrainConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise InputError(f"train config: unknown key(s) {', '.join(unknown)}")
        values = dict(values)
        for key in ("data", "val_data"):
            if key in values:
                values[key] = tuple(str(v) for v in values[key])
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["data"], d["val_data"] = list(self.data), list(self.val_data)
        return d


# --------------------------------------------------------------------------------------------------
# Data
# --------------------------------------------------------------------------------------------------
class PairDataset(Dataset):
    """ZInD pairs -> (image_a, image_b, GT Prediction, heights), augmented with exact GT.

    Targets are computed once per pair and cached; images are decoded per access at the model's size.
    Each access draws its augmentation from a generator seeded by (seed, epoch, index).
    """

    def __init__(self, pairs: list[Pair], size: tuple[int, int], columns: int, augment: bool, seed: int):
        self.pairs = pairs
        self.size = size
        self.columns = columns
        self.augment = augment
        self.seed = seed
        self.epoch = 0
        self._targets: dict[int, Any] = {}

    def __len__(self) -> int:
        return len(self.pairs)

    def __getitem__(self, index: int):
        pair = self.pairs[index]
        if index not in self._targets:
            self._targets[index] = pair_targets(pair, self.columns)
        target = self._targets[index]
        images = (read_panorama(pair.a.image_path, self.size), read_panorama(pair.b.image_path, self.size))
        heights = np.array([pair.a.ceiling_height, pair.b.ceiling_height])
        if self.augment:
            rng = np.random.default_rng([self.seed, self.epoch, index])
            swapped_before = target
            images, target = augment(images, target, rng)
            if target.ceiling_v is not swapped_before.ceiling_v and _was_swapped(swapped_before, target):
                heights = heights[::-1].copy()
        return (
            torch.from_numpy(np.ascontiguousarray(images[0])).permute(2, 0, 1),
            torch.from_numpy(np.ascontiguousarray(images[1])).permute(2, 0, 1),
            target,
            heights,
        )


def _was_swapped(before, after) -> bool:
    """Whether ``augment`` exchanged the views: compare the sorted ceiling rows (rolls and mirrors keep
    each view's multiset of values)."""
    a0, a1 = np.sort(after.ceiling_v[0]), np.sort(after.ceiling_v[1])
    b0, b1 = np.sort(before.ceiling_v[0]), np.sort(before.ceiling_v[1])
    if np.allclose(a0, b0) and np.allclose(a1, b1):
        return False
    return bool(np.allclose(a0, b1) and np.allclose(a1, b0))


def collate(batch):
    image_a = torch.stack([b[0] for b in batch])
    image_b = torch.stack([b[1] for b in batch])
    targets = targets_from_predictions([b[2] for b in batch], np.stack([b[3] for b in batch]))
    return image_a, image_b, targets


def split_pairs(config: TrainConfig) -> tuple[list[Pair], list[Pair]]:
    """Training and validation pairs; validation tours never appear in training."""
    train_panos = [p for root in config.data for p in load_root(root)]
    if config.val_data:
        val_panos = [p for root in config.val_data for p in load_root(root)]
    else:
        tours = sorted({p.tour for p in train_panos})
        rng = np.random.default_rng(config.seed)
        n_val = max(1, int(round(config.val_fraction * len(tours)))) if len(tours) > 1 else 0
        val_tours = set(rng.choice(tours, size=n_val, replace=False).tolist()) if n_val else set()
        val_panos = [p for p in train_panos if p.tour in val_tours]
        train_panos = [p for p in train_panos if p.tour not in val_tours]
    train, val = find_pairs(train_panos), find_pairs(val_panos)
    if not train:
        raise InputError(f"no training pairs in {', '.join(config.data) or '(no --data given)'}")
    return train, val


# --------------------------------------------------------------------------------------------------
# Model and optimiser
# --------------------------------------------------------------------------------------------------
class LossModule(nn.Module):
    """The network and its losses as one module, so DistributedDataParallel sees one forward."""

    def __init__(self, model: GPRNet, loss_config: LossConfig, cycle: bool):
        super().__init__()
        self.model = model
        self.loss_config = loss_config
        self.cycle = cycle

    def forward(self, image_a, image_b, targets):
        terms, _ = training_losses(self.model, image_a, image_b, targets, self.loss_config, self.cycle)
        return terms


def make_optimizer(model: GPRNet, config: TrainConfig) -> torch.optim.Optimizer:
    backbone = list(model.backbone.parameters())
    ids = {id(p) for p in backbone}
    rest = [p for p in model.parameters() if id(p) not in ids]
    return torch.optim.Adam(
        [{"params": rest, "lr": config.lr}, {"params": backbone, "lr": config.backbone_lr}],
        betas=(0.9, 0.999),
    )


@dataclass
class Distributed:
    rank: int = 0
    world: int = 1
    device: torch.device = torch.device("cpu")

    @property
    def main(self) -> bool:
        return self.rank == 0


def init_distributed() -> Distributed:
    """Join the torchrun process group when launched by torchrun (WORLD_SIZE > 1), else one process."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Distributed(device=torch.device("cuda" if torch.cuda.is_available() else "cpu"))
    rank = int(os.environ["RANK"])
    local = int(os.environ.get("LOCAL_RANK", "0"))
    if torch.cuda.is_available():
        torch.cuda.set_device(local)
        torch.distributed.init_process_group("nccl")
        device = torch.device("cuda", local)
    else:
        torch.distributed.init_process_group("gloo")
        device = torch.device("cpu")
    return Distributed(rank, world, device)


# --------------------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------------------
def validate(model: GPRNet, pairs: list[Pair]) -> dict:
    """R-mAA@10, T-mAA@10 and 2D IoU on held-out pairs through the real registration and fusion code."""
    from gprcli.evaluate import evaluate
    from gprcli.metrics import aggregate
    from gprcli.pipeline import Estimator

    estimator = Estimator("gprnet", model=model)
    was_training = model.training
    try:
        summary = aggregate(evaluate(pairs, "gprnet", estimator=estimator))
    finally:
        model.train(was_training)
    return {
        k: summary[k]
        for k in ("R_mAA@10", "T_mAA@10", "R_mAA@5", "T_mAA@5", "iou2d_visible", "failed", "pairs")
    }


def train(
    config: TrainConfig, progress: Callable[[int, dict], None] | None = None, resume: bool = False
) -> Path:
    """Run (or resume) a training run; returns the path of the best checkpoint.

    Args:
        config: the run's settings.
        progress: optional callable(step, terms) after every step (rank 0 only).
        resume: continue from ``out/last.safetensors`` and ``out/optimizer.pt``.
    """
    dist = init_distributed()
    if config.threads:
        torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed + dist.rank)
    out = Path(config.out)
    train_pairs, val_pairs = split_pairs(config)
    val_pairs = val_pairs[: config.val_pairs]

    step = 0
    best = -math.inf
    if resume:
        last = out / "last.safetensors"
        if not last.exists():
            raise InputError(f"--resume: {last} does not exist")
        model, model_config, extra = load_checkpoint(last)
        step = int(extra.get("step", 0))
        best = float(extra.get("best", -math.inf))
    else:
        model_config = ModelConfig.from_dict(config.model)
        model = GPRNet(model_config)
    model = model.to(dist.device).train()
    optimizer = make_optimizer(model, config)
    if resume and (out / "optimizer.pt").exists():
        optimizer.load_state_dict(torch.load(out / "optimizer.pt", map_location=dist.device))

    size = (model_config.image_width, model_config.image_height)
    dataset = PairDataset(train_pairs, size, model_config.num_queries, config.augment, config.seed)
    sampler = None
    if dist.world > 1:
        sampler = torch.utils.data.distributed.DistributedSampler(
            dataset, dist.world, dist.rank, seed=config.seed
        )
    loader_kwargs = dict(
        batch_size=config.batch_size,
        collate_fn=collate,
        num_workers=config.workers,
        drop_last=len(dataset) >= config.batch_size * dist.world,
        persistent_workers=config.workers > 0,
    )
    module = LossModule(model, LossConfig(), config.cycle)
    if dist.world > 1:
        module = nn.parallel.DistributedDataParallel(
            module, device_ids=[dist.device] if dist.device.type == "cuda" else None
        )

    if dist.main:
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / "train_config.json", json.dumps(config.to_dict(), indent=2) + "\n")
        write_text(
            out / "data.json", json.dumps(_data_summary(config, train_pairs, val_pairs), indent=2) + "\n"
        )
    log_file = out / "log.jsonl"

    def save(extra_metrics: dict | None = None, name: str = "last") -> None:
        extra = {
            "step": step,
            "best": best,
            "train_config": config.to_dict(),
            "data": _data_summary(config, train_pairs, val_pairs),
        }
        if extra_metrics:
            extra["val"] = extra_metrics
        save_checkpoint(out / f"{name}.safetensors", model, extra=extra)
        if name == "last":
            with atomic_path(out / "optimizer.pt") as tmp:
                torch.save(optimizer.state_dict(), tmp)

    epoch = step * config.batch_size * dist.world // max(1, len(dataset))
    started = time.perf_counter()
    try:
        while step < config.steps:
            dataset.epoch = epoch
            if sampler is not None:
                sampler.set_epoch(epoch)
            loader = DataLoader(
                dataset,
                sampler=sampler,
                shuffle=sampler is None,
                generator=torch.Generator().manual_seed(config.seed + epoch),
                **loader_kwargs,
            )
            for image_a, image_b, targets in loader:
                if step >= config.steps:
                    break
                image_a, image_b = image_a.to(dist.device), image_b.to(dist.device)
                targets = targets.to(dist.device)
                terms = module(image_a, image_b, targets)
                optimizer.zero_grad(set_to_none=True)
                terms["total"].backward()
                optimizer.step()
                step += 1
                values = {k: float(v.detach()) for k, v in terms.items()}
                if dist.main:
                    if progress is not None:
                        progress(step, values)
                    if step % config.log_every == 0 or step == 1:
                        rate = step * config.batch_size * dist.world / (time.perf_counter() - started)
                        _append(log_file, {"step": step, "pairs_per_s": rate, **values})
                    if step % config.val_every == 0 or step == config.steps:
                        metrics = validate(model, val_pairs) if val_pairs else {}
                        _append(log_file, {"step": step, "val": metrics})
                        log.info("step %d validation: %s", step, metrics)
                        score = metrics.get("R_mAA@10", -math.inf) if metrics else -math.inf
                        save(metrics)
                        if score >= best or not (out / "best.safetensors").exists():
                            best = max(best, score)
                            save(metrics, "best")
            epoch += 1
    except KeyboardInterrupt:
        if dist.main:
            log.warning("interrupted at step %d: saving %s", step, out / "last.safetensors")
            save()
        raise
    if dist.main:
        save()
    if dist.world > 1:
        torch.distributed.destroy_process_group()
    return out / "best.safetensors"


def _append(path: Path, record: dict) -> None:
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(record) + "\n")


def _data_summary(config: TrainConfig, train_pairs: list[Pair], val_pairs: list[Pair]) -> dict:
    return {
        "roots": list(config.data),
        "val_roots": list(config.val_data),
        "train_pairs": len(train_pairs),
        "train_tours": len({p.a.tour for p in train_pairs}),
        "val_pairs": len(val_pairs),
        "val_tours": len({p.a.tour for p in val_pairs}),
    }


def main(argv: list[str] | None = None) -> None:
    """Entry point for ``torchrun -m gprcli.train`` (same options as ``gpr train``)."""
    from gprcli.cli import app

    app(["train", *(argv if argv is not None else __import__("sys").argv[1:])])


if __name__ == "__main__":
    main()
