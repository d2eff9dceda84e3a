"""The network's rotation snapped to the two views' wall directions (the ``gprnet`` method's refinement,
:func:`gprcli.estimate.refine_with_images`)."""

from __future__ import annotations

import dataclasses

from gprcli.geometry.pose import Pose
from gprcli.layout import Layout
from gprcli.layout.manhattan import ManhattanFrame
from gprcli.registration.outline import layout_agreement, refine_pose
from gprcli.registration.result import Registration
from gprcli.registration.rigid import RansacConfig
from gprcli.types import Prediction

MAX_AGREEMENT_DROP = 0.1  # see snap_registration


def snap_rotation(rotation_deg: float, frame_a: ManhattanFrame, frame_b: ManhattanFrame) -> tuple[float, float]:
    """The rotation ``psi_A - psi_B + k 90`` nearest ``rotation_deg`` -> (snapped rotation, change), degrees,
    the snapped rotation wrapped like :class:`~gprcli.geometry.pose.Pose` to [-180, 180)."""
    base = frame_a.yaw_deg - frame_b.yaw_deg
    change = (base - rotation_deg + 45.0) % 90.0 - 45.0
    snapped = (rotation_deg + change + 180.0) % 360.0 - 180.0
    return snapped, change


def snap_registration(
    registration: Registration,
    frame_a: ManhattanFrame,
    frame_b: ManhattanFrame,
    layout_a: Layout,
    layout_b: Layout,
    prediction: Prediction,
    config: RansacConfig = RansacConfig(),
    max_agreement_drop: float = MAX_AGREEMENT_DROP,
) -> Registration:
    """A registration with its rotation snapped to the views' wall directions (:func:`snap_rotation`).

    The translation is then refit to the layouts' outlines with the rotation held
    (:func:`~gprcli.registration.refine_pose`). The snapped pose is kept unless it fits the layouts
    clearly worse (its :func:`~gprcli.registration.layout_agreement` more than ``max_agreement_drop``
    below the pose it replaces): in a room that is not Manhattan the two views' dominant directions need
    not be the same walls. ``extra["manhattan"]`` records the yaws, the change and whether it was kept.
    """
    if not registration.ok:
        return registration
    pose = registration.a_from_b
    rotation, change = snap_rotation(pose.rotation_deg, frame_a, frame_b)
    snapped, _ = refine_pose(Pose(rotation, pose.translation), layout_a, layout_b, prediction, config,
                             fix_rotation=True)
    before = layout_agreement(pose, layout_a, layout_b, prediction, config)
    after = layout_agreement(snapped, layout_a, layout_b, prediction, config)
    kept = after >= before - max_agreement_drop
    info = {"yaw_a_deg": frame_a.yaw_deg, "yaw_b_deg": frame_b.yaw_deg, "change_deg": change, "snapped": kept}
    return dataclasses.replace(registration, a_from_b=snapped if kept else pose,
                               extra={**registration.extra, "manhattan": info})
