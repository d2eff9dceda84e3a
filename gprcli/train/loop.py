"""The training loop: steps, validation through the real registration code, checkpoints."""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.utils.data import DataLoader

from gprcli.atomic import atomic_path, write_text
from gprcli.data.zind import Pair
from gprcli.errors import InputError
from gprcli.model.checkpoint import load_checkpoint, save_checkpoint
from gprcli.model.gprnet import GPRNet, ModelConfig, with_open_boundary
from gprcli.model.losses import LossConfig
from gprcli.train.config import TrainConfig
from gprcli.train.data import FeatureBank, PairDataset, collate, feature_batch, split_pairs
from gprcli.train.distributed import Distributed, init_distributed
from gprcli.train.optimizer import LossModule, freeze_all_but, make_optimizer, train_last_blocks

log = logging.getLogger(__name__)


def validate(model: GPRNet, pairs: list[Pair]) -> dict:
    """R-mAA@10, T-mAA@10 and 2D IoU on held-out pairs through the real registration and fusion code."""
    from gprcli.estimate import Estimator
    from gprcli.evaluate import evaluate
    from gprcli.metrics import aggregate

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
    if resume and config.init:
        raise InputError("--init starts a new run and --resume continues one: give only one of them")
    if resume:
        last = out / "last.safetensors"
        if not last.exists():
            raise InputError(f"--resume: {last} does not exist")
        model, model_config, extra = load_checkpoint(last)
        step = int(extra.get("step", 0))
        best = float(extra.get("best", -math.inf))
    elif config.init:
        if not Path(config.init).exists():
            raise InputError(f"--init: {config.init} does not exist")
        model, model_config, _ = load_checkpoint(config.init)
        if config.model.get("open_boundary") and not model_config.open_boundary:
            model = with_open_boundary(model, int(config.model.get("open_layers", 0)))
            model_config = model.config
    else:
        model_config = ModelConfig.from_dict(config.model)
        model = GPRNet(model_config)
    model = model.to(dist.device).train()
    if config.freeze_backbone:
        for p in model.backbone.parameters():
            p.requires_grad_(False)
    if config.train_only:
        if config.freeze_backbone and any(name.split(".")[0] == "backbone" for name in config.train_only):
            raise InputError("--train-only backbone needs --train-backbone (a frozen backbone's maps are cached)")
        freeze_all_but(model, config.train_only)
    if config.backbone_blocks:
        train_last_blocks(model, config.backbone_blocks)
    optimizer = make_optimizer(model, config)
    if resume and (out / "optimizer.pt").exists():
        optimizer.load_state_dict(torch.load(out / "optimizer.pt", map_location=dist.device))
    base_lrs = [config.lr, config.backbone_lr][: len(optimizer.param_groups)]  # (a resumed state holds scaled ones)

    size = (model_config.image_width, model_config.image_height)
    dataset = PairDataset(train_pairs, size, model_config.num_queries, config.augment, config.seed)
    bank = (FeatureBank(model, size, dist.device, config.feature_cache, config.backbone_blocks)
            if config.freeze_backbone else None)
    if bank is not None:
        _fill_bank(bank, train_pairs, dist)
    module = LossModule(model, LossConfig(), config.cycle, config.backbone_blocks)
    if dist.world > 1:
        module = nn.parallel.DistributedDataParallel(
            module, device_ids=[dist.device] if dist.device.type == "cuda" else None
        )
    summary = _data_summary(config, train_pairs, val_pairs)
    if dist.main:
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / "train_config.json", json.dumps(config.to_dict(), indent=2) + "\n")
        write_text(out / "data.json", json.dumps(summary, indent=2) + "\n")
    log_file = out / "log.jsonl"

    def save(metrics: dict | None = None, name: str = "last") -> None:
        extra = {"step": step, "best": best, "train_config": config.to_dict(), "data": summary}
        if metrics:
            extra["val"] = metrics
        save_checkpoint(out / f"{name}.safetensors", model, extra=extra)
        if name == "last":
            with atomic_path(out / "optimizer.pt") as tmp:
                torch.save(optimizer.state_dict(), tmp)

    if len(dataset) < dist.world * (config.batch_size if bank is None else 1):
        raise InputError(
            f"{len(dataset)} training pairs are too few for {dist.world} processes of batch {config.batch_size}"
        )
    per_epoch = max(1, len(dataset) // (config.batch_size * dist.world))
    epoch = step // per_epoch
    column_rng = torch.Generator().manual_seed(config.seed * 1000 + step)  # the same on every rank
    started = time.perf_counter()
    start_step = step
    try:
        while step < config.steps:
            dataset.epoch = epoch
            for a, b, targets in _batches(dataset, bank, config, dist, epoch):
                if step >= config.steps:
                    break
                targets = targets.to(dist.device)
                if 0 < config.train_columns < targets.u.shape[0]:
                    pick = torch.randperm(targets.u.shape[0], generator=column_rng)[: config.train_columns]
                    targets = targets.columns(torch.sort(pick).values.to(dist.device))
                terms = module(a.to(dist.device), b.to(dist.device), targets, bank is not None)
                optimizer.zero_grad(set_to_none=True)
                terms["total"].backward()
                if config.clip_grad > 0:
                    nn.utils.clip_grad_norm_(model.parameters(), config.clip_grad)
                factor = config.lr_factor(step)
                for group, lr in zip(optimizer.param_groups, base_lrs, strict=True):
                    group["lr"] = lr * factor
                optimizer.step()
                step += 1
                if not dist.main:
                    continue
                values = {k: float(v.detach()) for k, v in terms.items()}
                if progress is not None:
                    progress(step, values)
                if step % config.log_every == 0 or step == start_step + 1:
                    rate = (
                        (step - start_step) * config.batch_size * dist.world / (time.perf_counter() - started)
                    )
                    _append(log_file, {"step": step, "pairs_per_s": rate, **values})
                if step % config.val_every == 0 or step == config.steps:
                    if dist.main:
                        save()  # a validation that fails loses no steps
                    metrics = validate(model, val_pairs) if val_pairs else {}
                    _append(log_file, {"step": step, "val": metrics})
                    log.info("step %d validation: %s", step, metrics)
                    score = metrics.get("R_mAA@10", -math.inf) if metrics else -math.inf
                    improved = score >= best or not (out / "best.safetensors").exists()
                    best = max(best, score)
                    save(metrics)
                    if improved:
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
        # Every rank must hold the same weights; record each rank's checksum so that is checkable.
        checksum = torch.stack([p.detach().double().sum() for p in model.parameters()]).sum().reshape(1)
        gathered = [torch.zeros_like(checksum) for _ in range(dist.world)]
        torch.distributed.all_gather(gathered, checksum)
        if dist.main:
            _append(log_file, {"step": step, "weight_checksums": [float(g) for g in gathered]})
        # Every rank leaves together, none tearing its connections down while another still uses them:
        # without this, the second rank of tests/test_train.py's torchrun run aborted at exit ("terminate
        # called without an active exception") in 2 of 8 runs; with it, 0 of 6.
        torch.distributed.barrier()
        torch.distributed.destroy_process_group()
    return out / "best.safetensors"


def _fill_bank(bank: FeatureBank, pairs: list[Pair], dist: Distributed) -> None:
    """Compute (or load) every training panorama's feature maps before the first step, with log lines.

    Under torchrun with a disk cache, rank 0 computes and the others then load its files."""
    paths = list(dict.fromkeys(p for pair in pairs for p in (pair.a.image_path, pair.b.image_path)))
    if dist.world > 1 and bank.cache_dir is not None:
        if dist.main:
            _fill_logged(bank, paths)
        torch.distributed.barrier()
        if not dist.main:
            _fill_logged(bank, paths)  # loads rank 0's files
    else:
        _fill_logged(bank, paths)


def _fill_logged(bank: FeatureBank, paths: list[Path]) -> None:
    done = {"n": 0, "logged": 0}
    started = time.perf_counter()

    def progress(n: int) -> None:
        done["n"] += n
        if done["n"] - done["logged"] >= 500 or done["n"] == len(paths):
            done["logged"] = done["n"]
            log.info("backbone features: %d/%d panoramas (%.0f s)", done["n"], len(paths),
                     time.perf_counter() - started)

    bank.fill(paths, progress=progress)


def _batches(
    dataset: PairDataset, bank: FeatureBank | None, config: TrainConfig, dist: Distributed, epoch: int
):
    """One epoch of (a, b, Targets): this rank's share of a seeded shuffle (every rank sees the same
    order and takes every world-th batch)."""
    if bank is None:
        sampler = None
        if dist.world > 1:
            sampler = torch.utils.data.distributed.DistributedSampler(
                dataset, dist.world, dist.rank, seed=config.seed
            )
            sampler.set_epoch(epoch)
        yield from DataLoader(
            dataset,
            batch_size=config.batch_size,
            sampler=sampler,
            shuffle=sampler is None,
            generator=torch.Generator().manual_seed(config.seed + epoch),
            collate_fn=collate,
            num_workers=config.workers,
            drop_last=len(dataset) >= config.batch_size * dist.world,
        )
        return
    order = np.random.default_rng([config.seed, epoch]).permutation(len(dataset))
    batches = [order[i : i + config.batch_size] for i in range(0, len(order), config.batch_size)]
    # Every rank must take the same number of steps, or the others wait for it forever.
    batches = batches[: len(batches) - len(batches) % dist.world]
    for k in range(dist.rank, len(batches), dist.world):
        yield feature_batch(dataset, bank, [int(i) for i in batches[k]], epoch)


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
