"""Training pairs: panoramas read and augmented (:class:`PairDataset`), or the frozen backbone's maps read
from a cache (:class:`FeatureBank`), with their per-column targets."""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from gprcli.atomic import atomic_path
from gprcli.data.augment import Augmentation, colour_jitter
from gprcli.data.targets import pair_targets
from gprcli.data.zind import Pair, find_pairs, load_root
from gprcli.errors import InputError
from gprcli.image import read_panorama
from gprcli.model.gprnet import GPRNet
from gprcli.model.losses import targets_from_predictions
from gprcli.train.config import TRAIN_MIN_WIDTH, TrainConfig

log = logging.getLogger(__name__)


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
