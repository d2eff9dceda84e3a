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
import hashlib
import json
import logging
import math
import os
import sys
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
from gprcli.data.augment import Augmentation, colour_jitter
from gprcli.data.targets import pair_targets
from gprcli.data.zind import Pair, find_pairs, load_root
from gprcli.errors import InputError
from gprcli.image import read_panorama
from gprcli.model.checkpoint import load_checkpoint, save_checkpoint
from gprcli.model.gprnet import GPRNet, ModelConfig
from gprcli.model.losses import LossConfig, cycle_correspondence, gprnet_losses, targets_from_predictions

log = logging.getLogger(__name__)


SCHEDULES = ("constant", "cosine")
MIN_LR_FRACTION = 0.02
# Training panoramas of any size are read: synthetic tours may be smaller than gprcli.image.MIN_WIDTH, the
# minimum for user input, and the model sees every image at its own input size anyway.
TRAIN_MIN_WIDTH = 0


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
        augment: independent yaw per view, joint mirror, A/B swap (and colour jitter when the backbone
            trains).
        cycle: train the cycle-consistency losses.
        freeze_backbone: keep the ImageNet backbone fixed and cache its feature maps (of each image and
            its mirror image): a step then costs only the transformer, about 10x less on a CPU. Yaw
            augmentation is then in whole feature columns (W / 32 pixels), exact thanks to the circular
            padding; there is no colour jitter.
        backbone_blocks: with a frozen backbone, train its last this many blocks after all
            (``backbone_lr``), on cached maps of the blocks before them (0: none). They must be blocks at
            the backbone's final stride (Lite0: at most 4), so that the maps roll with the feature columns.
        clip_grad: gradient norm clipping (a boundary near the horizon means a huge depth).
        warmup: steps of linear learning-rate warm-up from 0.
        schedule: "constant" after the warm-up, or "cosine": decay to ``MIN_LR_FRACTION`` of the rate
            at ``steps`` (a fixed-length run then ends on small steps).
        train_columns: columns per view the losses are taken at in each step, a random subset of the N
            GT columns (0: all N). The decoder answers any columns, so fewer per step make a step cheaper
            while every column is still trained over the steps.
        feature_cache: a folder that keeps the frozen backbone's feature maps across runs ("" : memory
            only); every training panorama's maps are computed once, up front, in batches.
        init: start from this checkpoint's weights (its model config replaces ``model``), with a fresh
            optimiser and step count (unlike ``--resume``).
        train_only: names of the network's parts (its attributes, e.g. ``"boundary_head"``, or dotted paths
            below them, :func:`freeze_all_but`) that train, with the last ``backbone_blocks``; every other
            weight stays as initialised (empty: all but a frozen backbone train). With
            ``("boundary_head",)`` a fine-tune changes the layouts and leaves the correspondences,
            co-visibility and so the registration's proposals exactly as they were.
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
    freeze_backbone: bool = True
    backbone_blocks: int = 0
    clip_grad: float = 1.0
    warmup: int = 100
    schedule: str = "constant"
    train_columns: int = 0
    feature_cache: str = ""
    init: str = ""
    train_only: tuple[str, ...] = ()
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
        for key in ("data", "val_data", "train_only"):
            if key in values:
                values[key] = tuple(str(v) for v in values[key])
        return cls(**values)

    def __post_init__(self) -> None:
        if self.schedule not in SCHEDULES:
            raise InputError(f"train config: schedule must be one of {', '.join(SCHEDULES)}, got {self.schedule!r}")
        if self.backbone_blocks < 0:
            raise InputError(f"train config: backbone_blocks must be 0 or more, got {self.backbone_blocks}")
        if self.backbone_blocks and not self.freeze_backbone:
            raise InputError("--backbone-blocks trains the last blocks of a frozen backbone on cached maps; "
                             "--train-backbone trains all of it")

    def lr_factor(self, step: int) -> float:
        """The learning-rate multiplier for optimiser step ``step`` (0-based)."""
        warm = min(1.0, (step + 1) / self.warmup) if self.warmup > 0 else 1.0
        if self.schedule == "cosine":
            progress = min(1.0, step / max(1, self.steps))
            warm *= MIN_LR_FRACTION + (1.0 - MIN_LR_FRACTION) * 0.5 * (1.0 + math.cos(math.pi * progress))
        return warm

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["data"], d["val_data"] = list(self.data), list(self.val_data)
        return d


# --------------------------------------------------------------------------------------------------
# Data
# --------------------------------------------------------------------------------------------------
def _image_tensor(path: str | os.PathLike, size: tuple[int, int]) -> torch.Tensor:
    """A training panorama as float RGB (3, H, W) in [0, 1], resized to ``size`` (W, H)."""
    return torch.from_numpy(read_panorama(path, size, min_width=TRAIN_MIN_WIDTH)).permute(2, 0, 1)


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

    def target(self, index: int):
        if index not in self._targets:
            self._targets[index] = pair_targets(self.pairs[index], self.columns)
        return self._targets[index]

    def heights(self, index: int) -> np.ndarray:
        pair = self.pairs[index]
        return np.array([pair.a.ceiling_height, pair.b.ceiling_height])

    def __getitem__(self, index: int):
        pair = self.pairs[index]
        target, heights = self.target(index), self.heights(index)
        image_a = _image_tensor(pair.a.image_path, self.size)
        image_b = _image_tensor(pair.b.image_path, self.size)
        if self.augment:
            rng = np.random.default_rng([self.seed, self.epoch, index])
            aug = Augmentation.draw(rng, self.columns)
            target, heights = aug.targets(target, heights)
            image_a, image_b = aug.maps(image_a, image_b, self.columns)
            image_a = torch.from_numpy(colour_jitter(image_a.permute(1, 2, 0).numpy(), rng)).permute(2, 0, 1)
            image_b = torch.from_numpy(colour_jitter(image_b.permute(1, 2, 0).numpy(), rng)).permute(2, 0, 1)
        return image_a.contiguous(), image_b.contiguous(), target, heights


class FeatureBank:
    """Frozen-backbone feature maps of each panorama and of its mirror image, computed once (fp16).

    With ``cache_dir`` the maps are also kept on disk, one ``.pt`` file per panorama named by a hash of
    the image file (path, size, mtime) and of everything that shapes the map (backbone, input size,
    padding, a checksum of its weights), so a later run or another process reuses them and a changed image
    or backbone gets new ones.
    """

    def __init__(self, model: GPRNet, size: tuple[int, int], device: torch.device,
                 cache_dir: str | os.PathLike | None = None, last: int = 0):
        self.model = model
        self.size = size
        self.device = device
        self.cache_dir = Path(cache_dir) if cache_dir else None
        self.last = last  # the maps before the backbone's last this many blocks (0: its feature maps)
        self.store: dict[str, torch.Tensor] = {}
        # Tells apart backbones of one architecture with other weights: those the maps come from (not the
        # last blocks that train, so a resumed run finds its maps).
        trained = set() if not last else {id(p) for p in model.backbone.blocks()[-last:].parameters()}
        with torch.no_grad():
            self.fingerprint = repr(sum(float(p.double().sum()) for p in model.backbone.parameters()
                                        if id(p) not in trained))

    def _cache_file(self, path: Path) -> Path | None:
        if self.cache_dir is None:
            return None
        stat = Path(path).stat()
        c = self.model.config
        key = json.dumps([str(Path(path).resolve()), stat.st_size, stat.st_mtime_ns, c.backbone, c.head_conv,
                          c.circular_padding, self.fingerprint, list(self.size)]
                         + ([self.last] if self.last else []))  # (the key of a whole backbone's maps is kept)
        return self.cache_dir / f"{hashlib.sha1(key.encode()).hexdigest()}.pt"

    @torch.no_grad()
    def _compute(self, paths: list[Path]) -> list[torch.Tensor]:
        images = [torch.from_numpy(read_panorama(p, self.size)).permute(2, 0, 1) for p in paths]
        batch = torch.stack(images).to(self.device)
        was = self.model.training
        self.model.eval()
        try:
            both = torch.cat([batch, torch.flip(batch, dims=(-1,))])
            backbone = self.model.backbone
            feats = backbone.features_before(both, self.last) if self.last else backbone(both)
        finally:
            self.model.train(was)  # GPRNet.train keeps the backbone's BatchNorm in eval mode
        feats = feats.to(torch.float16).cpu()
        n = len(paths)
        return [torch.stack([feats[i], feats[n + i]]) for i in range(n)]

    def _load(self, path: Path) -> bool:
        file = self._cache_file(path)
        if file is None or not file.exists():
            return False
        try:
            self.store[str(path)] = torch.load(file, map_location="cpu")
        except (OSError, RuntimeError, EOFError):  # a damaged file: compute it again
            return False
        return True

    def _put(self, path: Path, maps: torch.Tensor) -> None:
        self.store[str(path)] = maps
        file = self._cache_file(path)
        if file is not None:
            file.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(file) as tmp:
                torch.save(maps.clone(), tmp)

    def fill(self, paths: list[Path], batch_size: int = 8, progress: Callable[[int], None] | None = None
             ) -> None:
        """Make sure the maps of ``paths`` are in memory: load cached ones, compute the rest in batches."""
        todo = []
        for path in dict.fromkeys(paths):
            if str(path) not in self.store and not self._load(path):
                todo.append(path)
            elif progress is not None:
                progress(1)
        for i in range(0, len(todo), batch_size):
            chunk = todo[i : i + batch_size]
            for path, maps in zip(chunk, self._compute(chunk), strict=True):
                self._put(path, maps)
            if progress is not None:
                progress(len(chunk))

    def get(self, path: Path, mirrored: bool) -> torch.Tensor:
        key = str(path)
        if key not in self.store and not self._load(path):
            self._put(path, self._compute([path])[0])
        return self.store[key][int(mirrored)].to(self.device, torch.float32)


def feature_batch(dataset: PairDataset, bank: FeatureBank, indices: list[int], epoch: int):
    """Augmented cached features and targets of a batch of pairs: (feats_a, feats_b, Targets)."""
    feats_a, feats_b, targets, heights = [], [], [], []
    for index in indices:
        pair = dataset.pairs[index]
        target, h = dataset.target(index), dataset.heights(index)
        aug = Augmentation()
        if dataset.augment:
            rng = np.random.default_rng([dataset.seed, epoch, index])
            width = bank.get(pair.a.image_path, False).shape[-1]
            aug = Augmentation.draw(rng, dataset.columns, step=dataset.columns // width)
        target, h = aug.targets(target, h)
        fa, fb = bank.get(pair.a.image_path, aug.mirror), bank.get(pair.b.image_path, aug.mirror)
        width = fa.shape[-1]
        shift_a, shift_b = aug.roll_a * width // dataset.columns, aug.roll_b * width // dataset.columns
        if aug.mirror:  # flip(roll(image, s)) = roll(flip(image), -s), and the bank holds flip(image)'s map
            shift_a, shift_b = -shift_a, -shift_b
        fa, fb = torch.roll(fa, shift_a, dims=-1), torch.roll(fb, shift_b, dims=-1)
        if aug.swap:
            fa, fb = fb, fa
        feats_a.append(fa)
        feats_b.append(fb)
        targets.append(target)
        heights.append(h)
    return torch.stack(feats_a), torch.stack(feats_b), targets_from_predictions(targets, np.stack(heights))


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
    """The network and its losses as one module, so DistributedDataParallel sees one forward.

    ``forward(a, b, targets, features=False)``: a and b are image batches, or with ``features=True``
    backbone feature maps (the frozen-backbone path), or with ``last`` the maps before the backbone's last
    this many blocks, which then run here.
    """

    def __init__(self, model: GPRNet, loss_config: LossConfig, cycle: bool, last: int = 0):
        super().__init__()
        self.model = model
        self.loss_config = loss_config
        self.cycle = cycle
        self.last = last

    def forward(self, a, b, targets, features: bool = False):
        if features and self.last:
            maps = self.model.backbone.features_after(torch.cat([a, b]), self.last)
            a, b = maps[: len(a)], maps[len(a):]
        memory = self.model.encode_features(a, b) if features else self.model.encode(a, b)
        pred = self.model.decode_columns(memory, targets.u)
        cycle_back = cycle_correspondence(self.model, memory, targets.correspondence) if self.cycle else None
        return gprnet_losses(pred, targets, cycle_back, self.loss_config)


def freeze_all_but(model: GPRNet, parts: tuple[str, ...]) -> None:
    """Leave only the parameters of the named parts of ``model`` to train: its child modules or parameters
    (``boundary_head``), or any module or parameter below them by its dotted path
    (``backbone.trunk._blocks.15``: the backbone's last block)."""
    children = dict(model.named_children()) | dict(model.named_parameters(recurse=False))
    modules, params = dict(model.named_modules()), dict(model.named_parameters())
    unknown = sorted(name for name in parts if name not in modules and name not in params)
    if unknown:
        raise InputError(f"--train-only: the network has no part {', '.join(unknown)} (it has "
                         f"{', '.join(sorted(children))}, and the modules below them by dotted path)")
    for p in model.parameters():
        p.requires_grad_(False)
    for name in parts:
        for p in modules[name].parameters() if name in modules else [params[name]]:
            p.requires_grad_(True)


def _train_last_blocks(model: GPRNet, last: int) -> None:
    """Let the backbone's last ``last`` blocks train, if none of them changes the stride (so the maps before
    them are at the final stride and roll with the feature columns)."""
    blocks = model.backbone.blocks()
    if last > len(blocks):
        raise InputError(f"--backbone-blocks {last}: the backbone has {len(blocks)} blocks")
    first = len(blocks) - last
    strided = [first + i for i, block in enumerate(blocks[first:]) if block._depthwise_conv.stride[0] != 1]
    if strided:
        raise InputError(f"--backbone-blocks {last}: block {strided[-1]} of those halves the maps, so the maps "
                         f"before them are not at the backbone's final stride; take fewer blocks")
    for block in blocks[first:]:
        for p in block.parameters():
            p.requires_grad_(True)


def make_optimizer(model: GPRNet, config: TrainConfig) -> torch.optim.Optimizer:
    """Adam (0.9, 0.999): ``lr`` for the transformer and heads, ``backbone_lr`` for the backbone; only the
    parameters that train."""
    backbone = [p for p in model.backbone.parameters() if p.requires_grad]
    ids = {id(p) for p in model.backbone.parameters()}
    rest = [p for p in model.parameters() if id(p) not in ids and p.requires_grad]
    groups = [{"params": rest, "lr": config.lr}]
    if backbone:
        groups.append({"params": backbone, "lr": config.backbone_lr})
    return torch.optim.Adam(groups, betas=(0.9, 0.999))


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
        _train_last_blocks(model, config.backbone_blocks)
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


def main(argv: list[str] | None = None) -> None:
    """Entry point for ``torchrun -m gprcli.train`` (same options as ``gpr train``)."""
    from gprcli.cli import app

    app(["train", *(argv if argv is not None else sys.argv[1:])])


if __name__ == "__main__":
    main()
