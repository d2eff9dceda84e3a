"""The losses as a module (for DistributedDataParallel), what trains and the optimiser."""

from __future__ import annotations

import logging

import torch
from torch import nn

from gprcli.errors import InputError
from gprcli.model.gprnet import GPRNet
from gprcli.model.losses import LossConfig, cycle_correspondence, gprnet_losses
from gprcli.train.config import TrainConfig

log = logging.getLogger(__name__)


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


def train_last_blocks(model: GPRNet, last: int) -> None:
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
