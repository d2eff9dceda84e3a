"""`gpr train`: GPR-Net training on ZInD-format tours (real or `gpr synth`), on one CPU or under torchrun.

One process: ``gpr train --data ROOT --out runs/NAME``. Many (DistributedDataParallel, gloo on CPU, nccl
on GPU): ``torchrun --nproc_per_node K -m gprcli.train --data ROOT --out runs/NAME`` or the same through
``gpr train``; the distributed sampler gives each rank its share and rank 0 validates and writes.

A run folder holds ``last.safetensors`` and ``best.safetensors`` (weights + resolved model config +
format version), ``optimizer.pt`` (for ``--resume``), ``train_config.json``, ``data.json`` (what it was
trained on) and ``log.jsonl`` (one line per logged step and per validation).
"""

from gprcli.train.config import TrainConfig
from gprcli.train.loop import train

__all__ = ["TrainConfig", "train"]
