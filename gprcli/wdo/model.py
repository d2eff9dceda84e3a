"""The W/D/O detector: per panorama column, none, door, window or opening.

It reads three maps of the GPR-Net backbone (EfficientNet-Lite0, the shipped network's own trunk, frozen):
after block 4 (40 channels, stride 8), block 10 (112, stride 16) and block 15 (320, stride 32). Each map
is reduced to ``reduce`` channels by a 1x1 conv, its whole column (channels x rows) is projected to
``width`` features, and the columns are resampled to the detector's ``columns`` output columns at their
exact u, cyclically (feature cell j of a stride-s map sits over input pixel s j + s - 1, TF "SAME"
padding). The three are concatenated and go through circular 1-D convolutions (kernel 5, dilations
1, 2, 4, 8) to a class logit per column and the log of the floor-plane distance from the camera to what
the column sees of the door, window or opening (trained on the labelled columns only): a door's own
distance, not the layout's, which stops short of the doors seen through an opening. A door is a door
from any viewpoint: the detector sees one panorama at a time, never the pair.

Checkpoints are one safetensors file: the weights, the :class:`WDOConfig` as JSON, ``extra`` JSON and the
format version, loaded strictly.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from safetensors.torch import save_file
from torch import nn

from gprcli.atomic import atomic_path
from gprcli.errors import InputError
from gprcli.model.backbone import check_state_dict
from gprcli.model.checkpoint import read_tensors
from gprcli.wdo.targets import CLASSES, COLUMNS

FORMAT = "gprcli-wdo/1"
# The shipped detector, trained over the shipped GPR-Net's backbone (gprcli.estimate.DEFAULT_WEIGHTS).
DEFAULT_WDO_WEIGHTS = Path(__file__).resolve().parent.parent / "weights" / "wdo-lite0.safetensors"
# Lite0 blocks the detector reads, with their channels and strides (LITE0_STAGES).
TAPS = (4, 10, 15)
TAP_CHANNELS = (40, 112, 320)
TAP_STRIDES = (8, 16, 32)


@dataclass(frozen=True)
class WDOConfig:
    """The detector's shape.

    Attributes:
        image_height, image_width: the panorama size it reads (the GPR-Net input size).
        columns: output columns per panorama.
        reduce: channels of each map after its 1x1 conv.
        width: features per column and map, and of the 1-D convolutions.
        dilations: one circular 1-D conv (kernel 5) per entry.
        dropout: before the last layer.
    """

    image_height: int = 256
    image_width: int = 512
    columns: int = COLUMNS
    reduce: int = 32
    width: int = 128
    dilations: tuple[int, ...] = (1, 2, 4, 8)
    dropout: float = 0.1

    def __post_init__(self) -> None:
        if self.image_width != 2 * self.image_height or self.image_height % 32:
            raise InputError(f"W/D/O config: image size {self.image_width}x{self.image_height} must be 2:1 "
                             "with sides multiples of 32")
        for name in ("columns", "reduce", "width"):
            if getattr(self, name) < 1:
                raise InputError(f"W/D/O config: {name} must be >= 1, got {getattr(self, name)}")

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> WDOConfig:
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - fields)
        if unknown:
            raise InputError(f"W/D/O config: unknown key(s) {', '.join(unknown)}")
        values = dict(values)
        if "dilations" in values:
            values["dilations"] = tuple(int(d) for d in values["dilations"])
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def resample_columns(x: torch.Tensor, stride: int, image_width: int, columns: int) -> torch.Tensor:
    """(B, C, w) features of a stride-``stride`` map's columns -> (B, C, columns) at the output columns'
    u, linear between the two nearest cells, cyclic. Cell j sits over pixel stride j + stride - 1."""
    w = x.shape[-1]
    pixel = (torch.arange(columns, dtype=torch.float64) + 0.5) * image_width / columns - 0.5
    pos = (pixel - (stride - 1)) / stride
    j0 = torch.floor(pos)
    frac = (pos - j0).to(x.dtype).to(x.device)
    j0 = j0.long() % w
    j1 = (j0 + 1) % w
    return x[..., j0.to(x.device)] * (1 - frac) + x[..., j1.to(x.device)] * frac


class CircularConv1d(nn.Module):
    """Conv1d over panorama columns with wrap-around padding (kernel odd)."""

    def __init__(self, channels_in: int, channels_out: int, kernel: int, dilation: int = 1):
        super().__init__()
        self.pad = dilation * (kernel - 1) // 2
        self.conv = nn.Conv1d(channels_in, channels_out, kernel, dilation=dilation)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(F.pad(x, (self.pad, self.pad), mode="circular"))


class WDONet(nn.Module):
    """Backbone maps (:data:`TAPS`) -> per column the class logits and the log distance."""

    def __init__(self, config: WDOConfig = WDOConfig()):
        super().__init__()
        self.config = config
        c = config
        self.reduce = nn.ModuleList(nn.Sequential(nn.Conv2d(ch, c.reduce, 1), nn.BatchNorm2d(c.reduce), nn.ReLU())
                                    for ch in TAP_CHANNELS)
        self.column = nn.ModuleList(nn.Conv1d(c.reduce * (c.image_height // s), c.width, 1) for s in TAP_STRIDES)
        blocks: list[nn.Module] = []
        channels = c.width * len(TAPS)
        for d in c.dilations:
            blocks += [CircularConv1d(channels, c.width, 5, d), nn.BatchNorm1d(c.width), nn.ReLU()]
            channels = c.width
        self.body = nn.Sequential(*blocks)
        self.dropout = nn.Dropout(c.dropout)
        self.classify = nn.Conv1d(channels, len(CLASSES) + 1, 1)

    def forward(self, maps: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Backbone maps -> ((B, K, N) class logits, (B, N) log floor-plane distance, camera heights)."""
        if len(maps) != len(TAPS):
            raise InputError(f"W/D/O detector: expected {len(TAPS)} maps, got {len(maps)}")
        columns = []
        for x, reduce, column, stride in zip(maps, self.reduce, self.column, TAP_STRIDES, strict=True):
            x = reduce(x.float())
            b, ch, h, w = x.shape
            x = column(x.reshape(b, ch * h, w))
            columns.append(resample_columns(x, stride, self.config.image_width, self.config.columns))
        out = self.classify(self.dropout(self.body(torch.cat(columns, dim=1))))
        return out[:, :-1], out[:, -1]


def save_wdo(path: str | os.PathLike, model: WDONet, extra: dict[str, Any] | None = None) -> None:
    """Write the detector (float16 weights), its config and ``extra`` atomically to ``path``."""
    tensors = {k: (v.detach().cpu().half() if v.is_floating_point() else v.detach().cpu()).contiguous().clone()
               for k, v in model.state_dict().items()}
    metadata = {"format": FORMAT, "config": json.dumps(model.config.to_dict(), sort_keys=True),
                "extra": json.dumps(extra or {}, sort_keys=True)}
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata=metadata)


def load_wdo(path: str | os.PathLike) -> tuple[WDONet, dict[str, Any]]:
    """The detector in eval mode and its ``extra``; strict (every key and shape must match).

    Raises:
        InputError: missing or unreadable file, wrong format, mismatched weights.
    """
    tensors, metadata = read_tensors(path, FORMAT, "W/D/O checkpoint")
    model = WDONet(WDOConfig.from_dict(json.loads(metadata["config"])))
    own = model.state_dict()
    check_state_dict(own, tensors, f"W/D/O checkpoint {path}")
    model.load_state_dict({k: v.to(own[k].dtype) for k, v in tensors.items()})
    return model.eval(), json.loads(metadata.get("extra", "{}"))
