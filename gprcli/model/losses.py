"""GPR-Net training losses (paper weights: lambda = 1, alpha = 0.1).

Terms (each a mean over pairs, views and columns; the dict also holds ``total``):

- ``depth_floor``, ``depth_ceiling``: L1 between predicted and GT horizon depth (LED2-Net), for the floor
  and the ceiling boundary of both views (the four horizon-depth maps). GT depth comes from the GT
  boundaries: floor at plane distance 1, ceiling at the GT ceiling height - 1. The *predicted* ceiling
  boundary is also converted at the GT ceiling height (as LED2-Net trains), so the term measures the
  boundary alone and does not couple all columns through the predicted height.
- ``covisibility``: binary cross-entropy of the covisibility logit vs the GT covisibility; weight alpha.
- ``correspondence``: cyclic L1 |wrap(o - o_gt)| (u units, at most 0.5) over the columns whose GT
  covisibility is >= 0.5 (elsewhere there is no correspondence); weight lambda.
- ``cycle_a``, ``cycle_b``: cycle consistency with the order reversed and the GT correspondence as
  queries. For view A's column u_i with GT correspondence u'_i in B, the decoder is asked about column
  u'_i *of view B*; its predicted correspondence back into A must be u_i (cyclic L1, on A's covisible
  columns). ``cycle_b`` is the same from B's side. This needs the decoder to accept arbitrary columns,
  which it does (no query self-attention); weight lambda.
- ``match`` (ours, with the matching correspondence head): cross-entropy of the head's scores over the
  other view's w token columns against the GT correspondence as a soft label (linear interpolation
  between the two nearest columns), on GT-covisible columns; weight ``match_weight``. Added because with
  the cyclic L1 alone the correspondence was still off by 66 deg (median, 32 validation pairs) after
  800 steps. The reason we expect: the L1 acts through the soft-argmax, whose gradient is small while
  the score distribution is flat (its mean direction is then near zero); the cross-entropy does not.

Total = depth_floor + depth_ceiling + lambda (correspondence + cycle_a + cycle_b) + alpha covisibility
+ match_weight match.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from gprcli.errors import InputError
from gprcli.geometry import equirect
from gprcli.model.gprnet import GPRNet, Memory, PredictionTensors
from gprcli.types import Prediction

COVISIBLE = 0.5  # GT covisibility at or above this has a correspondence


@dataclass(frozen=True)
class LossConfig:
    """Loss weights: ``correspondence_weight`` is the paper's lambda, ``covisibility_weight`` its alpha."""

    depth_weight: float = 1.0
    correspondence_weight: float = 1.0
    cycle_weight: float = 1.0
    covisibility_weight: float = 0.1
    match_weight: float = 1.0


@dataclass(frozen=True)
class Targets:
    """Ground truth for a batch of pairs, fields of :class:`~gprcli.types.Prediction` as tensors.

    Attributes:
        u: (N,) the columns the GT is given at (must equal the prediction's query columns).
        ceiling_v, floor_v: (B, 2, N) GT boundaries.
        correspondence: (B, 2, N) GT u in the other view (meaningful where covisible).
        covisibility: (B, 2, N) GT covisibility in [0, 1].
        ceiling_height: (B, 2) GT floor-to-ceiling height per view (camera-height units).
    """

    u: torch.Tensor
    ceiling_v: torch.Tensor
    floor_v: torch.Tensor
    correspondence: torch.Tensor
    covisibility: torch.Tensor
    ceiling_height: torch.Tensor

    def to(self, device: torch.device | str, dtype: torch.dtype = torch.float32) -> Targets:
        return Targets(**{k: getattr(self, k).to(device, dtype) for k in self.__dataclass_fields__})

    def columns(self, index: torch.Tensor) -> Targets:
        """The targets at a subset of the columns: ``u[index]`` and every (B, 2, N) field's ``[..., index]``."""
        return Targets(u=self.u[index], ceiling_v=self.ceiling_v[..., index], floor_v=self.floor_v[..., index],
                       correspondence=self.correspondence[..., index],
                       covisibility=self.covisibility[..., index], ceiling_height=self.ceiling_height)

    @property
    def floor_depth(self) -> torch.Tensor:
        """(B, 2, N) GT horizon depth from the floor boundary."""
        return equirect.boundary_v_to_depth(self.floor_v, 1.0)

    @property
    def ceiling_depth(self) -> torch.Tensor:
        """(B, 2, N) GT horizon depth from the ceiling boundary at the GT ceiling height."""
        return equirect.boundary_v_to_depth(self.ceiling_v, (self.ceiling_height - 1.0)[..., None])


def targets_from_predictions(predictions: Sequence[Prediction], heights: Sequence | np.ndarray) -> Targets:
    """Collate per-pair GT (numpy :class:`Prediction` values) and GT ceiling heights into float32 Targets.

    Args:
        predictions: B GT values, all with the same u (N,) and (2, N) fields.
        heights: (B, 2) floor-to-ceiling height of view A and B per pair (camera-height units, > 1).
    Raises:
        InputError: empty batch, inconsistent columns or shapes, or bad heights.
    """
    if len(predictions) == 0:
        raise InputError("targets_from_predictions: empty batch")
    u = np.asarray(predictions[0].u, dtype=np.float64)
    n = u.shape[0]
    for i, p in enumerate(predictions):
        if p.u.shape != u.shape or not np.allclose(p.u, u):
            raise InputError(f"targets_from_predictions: pair {i} has other columns u than pair 0")
        for name in ("ceiling_v", "floor_v", "correspondence", "covisibility"):
            if np.shape(getattr(p, name)) != (2, n):
                raise InputError(f"targets_from_predictions: pair {i} {name} has shape "
                                 f"{np.shape(getattr(p, name))}, expected (2, {n})")
    h = np.asarray(heights, dtype=np.float64)
    if h.shape != (len(predictions), 2) or not np.all(np.isfinite(h)) or np.any(h <= 1.0):
        raise InputError(f"targets_from_predictions: heights must be ({len(predictions)}, 2) finite values > 1 "
                         f"(floor to ceiling, camera heights), got {h.tolist()}")

    def stack(name: str) -> torch.Tensor:
        return torch.from_numpy(np.stack([np.asarray(getattr(p, name), dtype=np.float32) for p in predictions]))

    return Targets(u=torch.from_numpy(u.astype(np.float32)), ceiling_v=stack("ceiling_v"),
                   floor_v=stack("floor_v"), correspondence=stack("correspondence"),
                   covisibility=stack("covisibility"), ceiling_height=torch.from_numpy(h.astype(np.float32)))


# --------------------------------------------------------------------------------------------------
# Individual terms (plain tensors in, scalar out)
# --------------------------------------------------------------------------------------------------
def cyclic_l1(pred_u: torch.Tensor, target_u: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """Mean |wrap(pred - target)| (u units, in [0, 0.5]) over ``mask`` (bool, same shape); 0 if empty."""
    err = torch.abs(equirect.cyclic_u_difference(pred_u, target_u))
    if mask is None:
        return err.mean()
    mask = mask.to(err.dtype)
    return (err * mask).sum() / mask.sum().clamp(min=1.0)


def depth_losses(ceiling_v: torch.Tensor, floor_v: torch.Tensor, targets: Targets) -> dict[str, torch.Tensor]:
    """L1 horizon-depth terms ``depth_floor`` and ``depth_ceiling`` of predicted boundaries (B, 2, N)."""
    plane = (targets.ceiling_height - 1.0)[..., None]
    floor = equirect.boundary_v_to_depth(floor_v, 1.0)
    ceiling = equirect.boundary_v_to_depth(ceiling_v, plane)
    return {"depth_floor": F.l1_loss(floor, targets.floor_depth),
            "depth_ceiling": F.l1_loss(ceiling, targets.ceiling_depth)}


def covisibility_loss(logit: torch.Tensor, targets: Targets) -> torch.Tensor:
    """Mean binary cross-entropy of covisibility logits (B, 2, N) vs GT covisibility."""
    return F.binary_cross_entropy_with_logits(logit, targets.covisibility)


def correspondence_loss(correspondence: torch.Tensor, targets: Targets) -> torch.Tensor:
    """Cyclic L1 of predicted correspondence (B, 2, N) vs GT on GT-covisible columns."""
    return cyclic_l1(correspondence, targets.correspondence, targets.covisibility >= COVISIBLE)


def match_loss(logits: torch.Tensor, match_u: torch.Tensor, targets: Targets) -> torch.Tensor:
    """Cross-entropy of matching scores (B, 2, N, w) over the other view's token columns at ``match_u`` (w,)
    (equally spaced) against the GT correspondence as a soft label, on GT-covisible columns."""
    w = match_u.shape[0]
    dist = torch.abs(equirect.cyclic_u_difference(targets.correspondence[..., None], match_u.to(logits)))
    label = torch.clamp(1.0 - dist * w, min=0.0)  # (B, 2, N, w), sums to 1 over the columns
    ce = -(label * torch.log_softmax(logits, dim=-1)).sum(-1)
    mask = (targets.covisibility >= COVISIBLE).to(ce.dtype)
    return (ce * mask).sum() / mask.sum().clamp(min=1.0)


def cycle_losses(cycle_back: torch.Tensor, targets: Targets) -> dict[str, torch.Tensor]:
    """Cycle terms from ``cycle_back`` (B, 2, N): for view k's column i, the correspondence predicted back
    into view k when the other view is queried at the GT correspondence (see :func:`cycle_correspondence`).
    Its target is u_i, on view k's GT-covisible columns."""
    mask = targets.covisibility >= COVISIBLE
    u = targets.u.expand_as(cycle_back)
    return {"cycle_a": cyclic_l1(cycle_back[:, 0], u[:, 0], mask[:, 0]),
            "cycle_b": cyclic_l1(cycle_back[:, 1], u[:, 1], mask[:, 1])}


def cycle_correspondence(model: GPRNet, memory: Memory, gt_correspondence: torch.Tensor) -> torch.Tensor:
    """Query each view at the other view's GT correspondence: (B, 2, N) -> (B, 2, N).

    Entry [b, k, i] is the decoder's correspondence for column ``gt_correspondence[b, k, i]`` of view
    1 - k, i.e. a u in view k that should equal view k's i-th column.
    """
    batch, _, n = gt_correspondence.shape
    query_u = torch.cat([gt_correspondence[:, 0], gt_correspondence[:, 1]], dim=1)  # (B, 2N)
    views = torch.cat([torch.ones(n, dtype=torch.long), torch.zeros(n, dtype=torch.long)]).to(query_u.device)
    return model.decode(memory, query_u, views).correspondence.reshape(batch, 2, n)


# --------------------------------------------------------------------------------------------------
# All terms
# --------------------------------------------------------------------------------------------------
def _check_columns(pred: PredictionTensors, targets: Targets) -> None:
    if pred.ceiling_v.shape != targets.ceiling_v.shape:
        raise InputError(f"prediction shape {tuple(pred.ceiling_v.shape)} does not match targets "
                         f"{tuple(targets.ceiling_v.shape)}")
    if not torch.allclose(pred.u.to(targets.u), targets.u, atol=1e-6):
        raise InputError("the prediction's query columns differ from the targets' columns u")


def gprnet_losses(pred: PredictionTensors, targets: Targets, cycle_back: torch.Tensor | None = None,
                  config: LossConfig = LossConfig()) -> dict[str, torch.Tensor]:
    """Every loss term and their weighted ``total`` (see the module docstring).

    Args:
        pred: network output at the targets' columns.
        targets: GT.
        cycle_back: (B, 2, N) from :func:`cycle_correspondence`, or None to leave out the cycle terms.
        config: weights.
    Raises:
        InputError: the prediction and the targets have different shapes or columns.
    """
    _check_columns(pred, targets)
    terms = depth_losses(pred.ceiling_v, pred.floor_v, targets)
    terms["covisibility"] = covisibility_loss(pred.covisibility_logit, targets)
    terms["correspondence"] = correspondence_loss(pred.correspondence, targets)
    use_match = pred.match_logits is not None and config.match_weight > 0
    if use_match:
        terms["match"] = match_loss(pred.match_logits, pred.match_u, targets)
    if cycle_back is not None:
        terms.update(cycle_losses(cycle_back, targets))
    total = config.depth_weight * (terms["depth_floor"] + terms["depth_ceiling"])
    total = total + config.covisibility_weight * terms["covisibility"]
    total = total + config.correspondence_weight * terms["correspondence"]
    if cycle_back is not None:
        total = total + config.cycle_weight * (terms["cycle_a"] + terms["cycle_b"])
    if use_match:
        total = total + config.match_weight * terms["match"]
    if pred.open_floor_v is not None:  # the open boundary head learns the same targets: the visible layout
        opened = depth_losses(pred.open_ceiling_v, pred.open_floor_v, targets)
        terms["open_depth_floor"], terms["open_depth_ceiling"] = opened["depth_floor"], opened["depth_ceiling"]
        total = total + config.depth_weight * (opened["depth_floor"] + opened["depth_ceiling"])
    terms["total"] = total
    return terms


def training_losses(model: GPRNet, image_a: torch.Tensor, image_b: torch.Tensor, targets: Targets,
                    config: LossConfig = LossConfig(), cycle: bool = True
                    ) -> tuple[dict[str, torch.Tensor], PredictionTensors]:
    """One forward pass for training: encode once, decode the targets' columns and (``cycle``) the cycle
    queries, return (loss terms with ``total``, predictions). Call ``terms["total"].backward()``."""
    memory = model.encode(image_a, image_b)
    pred = model.decode_columns(memory, targets.u)
    cycle_back = cycle_correspondence(model, memory, targets.correspondence) if cycle else None
    return gprnet_losses(pred, targets, cycle_back, config), pred
