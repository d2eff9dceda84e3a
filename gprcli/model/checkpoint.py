"""GPR-Net checkpoints: one safetensors file with the weights, the resolved config and a format version.

Metadata (all strings): ``format`` = "gprcli-ckpt/1", ``config`` = the :class:`ModelConfig` as JSON,
``extra`` = caller's JSON (epoch, metrics, ...), ``dtype`` = "float32" or "float16". Loading is strict:
the config must parse (unknown keys are an error) and the tensors must match the model built from it
key for key and shape for shape, otherwise :class:`~gprcli.errors.InputError` lists what differs.
``fp16=True`` stores floating-point tensors as float16 (half the size, for shipping); they are cast back
to the model's float32 on load.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save_file

from gprcli.atomic import atomic_path
from gprcli.errors import InputError
from gprcli.model.backbone import check_state_dict
from gprcli.model.gprnet import GPRNet, ModelConfig

FORMAT = "gprcli-ckpt/1"


def save_checkpoint(path: str | os.PathLike, model: GPRNet, config: ModelConfig | None = None,
                    extra: dict[str, Any] | None = None, *, fp16: bool = False) -> None:
    """Write ``model``'s state dict, ``config`` (default: the model's) and ``extra`` atomically to ``path``.

    Raises:
        InputError: ``config`` differs from the model's or ``extra`` is not JSON-serialisable.
    """
    config = config or model.config
    if config != model.config:
        raise InputError("save_checkpoint: the config given differs from the model's config")
    try:
        extra_json = json.dumps(extra or {}, sort_keys=True)
    except (TypeError, ValueError) as err:
        raise InputError(f"save_checkpoint: extra is not JSON-serialisable ({err})") from err
    tensors = {}
    for key, value in model.state_dict().items():
        value = value.detach().to("cpu")
        if fp16 and value.is_floating_point():
            value = value.to(torch.float16)
        tensors[key] = value.contiguous().clone()
    metadata = {"format": FORMAT, "config": json.dumps(config.to_dict(), sort_keys=True), "extra": extra_json,
                "dtype": "float16" if fp16 else "float32"}
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata=metadata)


def read_tensors(path: str | os.PathLike, file_format: str, what: str = "checkpoint"
                 ) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    """The tensors and metadata of a safetensors file whose metadata ``format`` is ``file_format``.

    Raises:
        InputError: missing file, not safetensors, another format (the message names ``what``).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such {what}")
    try:
        with safe_open(str(path), framework="pt") as f:
            metadata = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}
    except (SafetensorError, OSError, ValueError) as err:
        raise InputError(f"{path}: not a safetensors {what} ({err})") from err
    if metadata.get("format") != file_format:
        raise InputError(f"{path}: {what} format {metadata.get('format')!r}, expected {file_format!r}")
    return tensors, metadata


def read_checkpoint(path: str | os.PathLike) -> tuple[dict[str, torch.Tensor], ModelConfig, dict[str, Any]]:
    """(tensors, config, extra) of a checkpoint file, without building a model.

    Raises:
        InputError: missing file, not safetensors, wrong format version, bad config or extra.
    """
    path = Path(path)
    tensors, metadata = read_tensors(path, FORMAT)
    try:
        config_dict = json.loads(metadata["config"])
        extra = json.loads(metadata.get("extra", "{}"))
    except (KeyError, json.JSONDecodeError) as err:
        raise InputError(f"{path}: checkpoint metadata lacks a valid config/extra ({err})") from err
    try:
        config = ModelConfig.from_dict(config_dict)
    except InputError as err:
        raise InputError(f"{path}: {err}") from err
    return tensors, config, extra


def load_checkpoint(path: str | os.PathLike, map_location: str | torch.device = "cpu"
                    ) -> tuple[GPRNet, ModelConfig, dict[str, Any]]:
    """Build the model the checkpoint describes and load its weights strictly.

    Returns:
        (model in eval mode on ``map_location``, config, extra).
    Raises:
        InputError: see :func:`read_checkpoint`; also missing/unexpected keys or shape mismatches (listed).
    """
    tensors, config, extra = read_checkpoint(path)
    model = GPRNet(config, load_pretrained=False)
    own = model.state_dict()
    check_state_dict(own, tensors, f"checkpoint {path}")
    state = {k: v.to(own[k].dtype) for k, v in tensors.items()}
    model.load_state_dict(state, strict=True)
    return model.to(map_location).eval(), config, extra
