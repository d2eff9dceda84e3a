"""Where the ONNX files of a checkpoint live and what their metadata records (:mod:`gprcli.runtime.export`
writes them, :mod:`gprcli.runtime.onnx_network` reads them)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PART_KEY = "gprcli.part"
SOURCE_KEY = "gprcli.source"
SHA_KEY = "gprcli.sha256"
CONFIG_KEY = "gprcli.config"
PARTS = ("backbone", "pair")
PAIR_OUTPUTS = ("ceiling_v", "floor_v", "correspondence", "covisibility_logit")
OPEN_OUTPUTS = ("open_ceiling_v", "open_floor_v")  # a network with an open boundary head has these too
APPEARANCE_NAME = "appearance-lite0.onnx"
WEIGHTS_DIR = Path(__file__).resolve().parents[1] / "weights"


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def part_paths(weights: str | os.PathLike, folder: str | os.PathLike | None = None) -> dict[str, Path]:
    """The ONNX parts of a checkpoint, ``<stem>.backbone.onnx`` and ``<stem>.pair.onnx`` in ``folder``
    (default: the checkpoint's own)."""
    weights = Path(weights)
    folder = Path(folder) if folder is not None else weights.parent
    return {part: folder / f"{weights.stem}.{part}.onnx" for part in PARTS}


def appearance_path(folder: str | os.PathLike | None = None) -> Path:
    """The appearance cue's ONNX network (default: the one shipped with the package)."""
    return (Path(folder) if folder is not None else WEIGHTS_DIR) / APPEARANCE_NAME
