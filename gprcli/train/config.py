"""What a training run does: :class:`TrainConfig`, the settings of ``gpr train``."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from gprcli.errors import InputError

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
        init: start from this checkpoint's weights (its model config replaces ``model``, but for
            ``open_boundary``, which adds that head to a checkpoint without it: a copy of its boundary
            head), with a fresh optimiser and step count (unlike ``--resume``).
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
