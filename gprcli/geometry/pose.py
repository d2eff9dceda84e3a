"""3-DoF poses between upright panoramas (``shared/DESIGN.md`` section 3).

A :class:`Pose` named ``a_from_b`` maps points of frame B into frame A:
``p_A = R_y(rotation) p_B + translation`` on floor-plane coordinates (X, Z); ``translation`` is camera B's
centre in A's frame, in camera-height units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gprcli.geometry.equirect import rotate_xz


def wrap_degrees(angle: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle in degrees into [-180, 180)."""
    return (
        (np.asarray(angle) + 180.0) % 360.0 - 180.0
        if isinstance(angle, np.ndarray)
        else ((angle + 180.0) % 360.0 - 180.0)
    )


@dataclass(frozen=True)
class Pose:
    """Rigid 3-DoF transform on the floor plane: p_target = R_y(rotation) p_source + translation.

    Attributes:
        rotation_deg: yaw in degrees, wrapped into [-180, 180).
        translation: (X, Z) of the source camera's centre in the target frame, camera-height units.
    """

    rotation_deg: float
    translation: tuple[float, float]

    def __post_init__(self):
        object.__setattr__(self, "rotation_deg", float(wrap_degrees(float(self.rotation_deg))))
        tx, tz = (float(x) for x in self.translation)
        object.__setattr__(self, "translation", (tx, tz))

    @classmethod
    def identity(cls) -> Pose:
        return cls(0.0, (0.0, 0.0))

    @property
    def rotation_rad(self) -> float:
        return math.radians(self.rotation_deg)

    @property
    def t(self) -> np.ndarray:
        return np.array(self.translation, dtype=np.float64)

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Map points (..., 2) as (X, Z) from the source frame into the target frame."""
        return rotate_xz(np.asarray(points, dtype=np.float64), self.rotation_rad) + self.t

    def inverse(self) -> Pose:
        """b_from_a from a_from_b."""
        t_inv = -rotate_xz(self.t, -self.rotation_rad)
        return Pose(-self.rotation_deg, tuple(t_inv))

    def compose(self, other: Pose) -> Pose:
        """``a_from_b.compose(b_from_c)`` = a_from_c."""
        t = self.apply(other.t)
        return Pose(self.rotation_deg + other.rotation_deg, tuple(t))

    def to_dict(self) -> dict:
        return {"rotation_deg": self.rotation_deg, "translation": list(self.translation)}

    @classmethod
    def from_dict(cls, d: dict) -> Pose:
        return cls(float(d["rotation_deg"]), tuple(float(x) for x in d["translation"]))
