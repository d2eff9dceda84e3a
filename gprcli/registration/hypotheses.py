"""Rotation hypotheses of a pair: the wall directions' four multiples of 90 degrees, and what else proposes one.

In a Manhattan room the two views' wall directions (:func:`gprcli.layout.manhattan.manhattan_frame`) fix the
relative rotation up to a multiple of 90 degrees, to under a degree on the real ZInD pairs; which multiple
is the hard part, and it is left to the image evidence (:mod:`gprcli.registration.verifier`). Rotations
proposed by other methods (the network's RANSAC, SIFT's free upright RANSAC) join the list: near a
multiple they only vote for it (it is kept, measured more precisely); away from every multiple (a room that
is not Manhattan, or a view with no dominant direction) they are hypotheses of their own. Where a view has
no dominant direction a coarse sweep fills the circle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from gprcli.geometry.pose import wrap_degrees
from gprcli.registration.result import Registration

if TYPE_CHECKING:
    from gprcli.layout.manhattan import ManhattanFrame


@dataclass(frozen=True)
class Hypothesis:
    """A rotation of ``a_from_b`` to test, degrees in [-180, 180), and where it came from ("walls+90",
    "gprnet", "sift", "sweep")."""

    rotation_deg: float
    source: str


@dataclass(frozen=True)
class HypothesisConfig:
    """Attributes:
        min_strength: both views' wall-direction strength (:class:`~gprcli.layout.manhattan.ManhattanFrame`) must
            reach this for the four multiples; Manhattan rooms measured 1.6 to 6, a blank image 1.
        merge_deg: a proposed rotation this close to a kept one is the same hypothesis.
        sweep_deg: step of the sweep used without wall directions.
    """

    min_strength: float = 1.3
    merge_deg: float = 10.0
    sweep_deg: float = 30.0


def rotation_hypotheses(
    frame_a: ManhattanFrame | None,
    frame_b: ManhattanFrame | None,
    proposals: dict[str, float] | None = None,
    config: HypothesisConfig = HypothesisConfig(),
) -> list[Hypothesis]:
    """The rotations to test (see the module docstring), wall multiples first.

    Args:
        frame_a, frame_b: the views' wall directions, or None where not measured.
        proposals: other methods' rotations by name (degrees).
    """
    out: list[Hypothesis] = []
    manhattan = (frame_a is not None and frame_b is not None
                 and min(frame_a.strength, frame_b.strength) >= config.min_strength)
    if manhattan:
        base = frame_a.yaw_deg - frame_b.yaw_deg
        out = [Hypothesis(float(wrap_degrees(base + 90.0 * k)), f"walls+{90 * k}") for k in range(4)]
    for name, rotation in (proposals or {}).items():
        if all(abs(wrap_degrees(rotation - h.rotation_deg)) >= config.merge_deg for h in out):
            out.append(Hypothesis(float(wrap_degrees(rotation)), name))
    if not manhattan:
        steps = int(round(360.0 / config.sweep_deg))
        for k in range(steps):
            rotation = float(wrap_degrees(k * config.sweep_deg))
            if all(abs(wrap_degrees(rotation - h.rotation_deg)) >= config.merge_deg for h in out):
                out.append(Hypothesis(rotation, "sweep"))
    return out


__all__ = ["Hypothesis", "HypothesisConfig", "rotation_hypotheses"]


def verifier_proposals(
    network: Registration, sift: Registration, method: str = "auto"
) -> tuple[dict[str, float], tuple[float, float] | None]:
    """The rotations other methods propose to the verifier, and the network's vote (rotation, confidence):
    SIFT's free upright RANSAC, and for ``auto`` the network's RANSAC pose (before its refinement)."""
    proposals = {"sift": sift.a_from_b.rotation_deg} if sift.ok else {}
    if method != "auto" or not network.ok:
        return proposals, None
    pose = network.extra.get("ransac_pose", network.a_from_b)
    proposals["gprnet"] = pose.rotation_deg
    return proposals, (pose.rotation_deg, network.confidence)
