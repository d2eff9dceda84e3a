"""The pose file of ``gpr register -o pose.json`` (DESIGN section 3, format "gpr-pose/1")."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from gprcli.atomic import write_text
from gprcli.registration import Registration

POSE_FORMAT = "gpr-pose/1"


def pose_document(registration: Registration, a: str, b: str, camera_height_m: float) -> dict:
    """The pose JSON document: where panorama B is in panorama A's frame.

    ``a_from_b`` maps B's points into A's frame (p_A = R_y(rotation) p_B + translation); ``translation`` is
    camera B's centre in A's frame in camera heights, ``translation_m`` the same in metres. When the method
    gives only the translation's direction, ``translation_scale_known`` is false and the translation is a
    unit vector.
    """
    reg = registration
    doc = {
        "format": POSE_FORMAT,
        "status": reg.status,
        "a": a,
        "b": b,
        "a_from_b": reg.a_from_b.to_dict() if reg.ok else None,
        "units": "camera_height",
        "camera_height_m": camera_height_m,
        "translation_m": [t * camera_height_m for t in reg.a_from_b.translation] if reg.ok else None,
        "inliers": reg.inliers,
        "correspondences": reg.correspondences,
        "confidence": reg.confidence,
        "method": reg.method,
        "translation_scale_known": bool(reg.extra.get("translation_scale_known", True)),
    }
    if "rotation_from" in reg.extra:  # the verifier (auto, sift): which cue gave each part of the pose
        doc["rotation_from"] = reg.extra["rotation_from"]
        doc["translation_from"] = reg.extra["translation_from"]
        doc["margin"] = reg.extra["margin"]
        doc["appearance_similarity"] = reg.extra.get("appearance_similarity")  # None: not consulted
        doc["hypotheses"] = len(reg.extra["hypotheses"])
    if "manhattan" in reg.extra:  # the network's pose refined with the images (estimate.refine_with_images)
        doc["rotation_snapped"] = bool(reg.extra["manhattan"]["snapped"])
        doc["direction_from_sift"] = reg.extra.get("sift_direction", {}).get("change_deg") is not None
    if not reg.ok:
        doc["reason"] = reg.reason
    elif not doc["translation_scale_known"]:
        doc["translation_m"] = None
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in doc.items()}


def write_pose_json(
    registration: Registration, path: str | os.PathLike, a: str, b: str, camera_height_m: float
) -> Path:
    """Write the pose document atomically; returns the path."""
    write_text(path, json.dumps(pose_document(registration, a, b, camera_height_m), indent=2) + "\n")
    return Path(path)
