"""The GPR-Net network (:mod:`gprnet`), its CNN backbones (:mod:`backbone`), training losses (:mod:`losses`)
and checkpoint files (:mod:`checkpoint`)."""

from gprcli.model.checkpoint import load_checkpoint, save_checkpoint
from gprcli.model.gprnet import GPRNet, Memory, ModelConfig, PredictionTensors, build_model, predict
from gprcli.model.losses import LossConfig, Targets, gprnet_losses, targets_from_predictions, training_losses

__all__ = [
    "GPRNet", "LossConfig", "Memory", "ModelConfig", "PredictionTensors", "Targets", "build_model",
    "gprnet_losses", "load_checkpoint", "predict", "save_checkpoint", "targets_from_predictions",
    "training_losses",
]
