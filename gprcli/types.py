"""Typed values passed between pipeline stages: image -> Prediction -> Layout -> Pose -> FloorPlan.

``Layout`` lives in :mod:`gprcli.layout`, ``Pose`` in :mod:`gprcli.geometry.pose` and ``FloorPlan`` in
:mod:`gprcli.fusion`; this module holds the network-side value that both the model and the geometry read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Prediction:
    """Per-column output for a pair of panoramas (view 0 = A, view 1 = B), plain numpy.

    Attributes:
        u: (N,) the query columns, u of N equally spaced column centres (same for both views).
        ceiling_v: (2, N) ceiling boundary v of view k at column u[i] (v < 0: above the horizon).
        floor_v: (2, N) floor boundary v of view k at column u[i] (v > 0).
        correspondence: (2, N) for view k's column u[i], the u in the other view (k=0: in B, k=1: in A)
            that sees the same boundary point; cyclic, in [0, 1).
        covisibility: (2, N) probability in [0, 1] that view k's boundary point at u[i] is seen by the
            other view.
        open_ceiling_v, open_floor_v: (2, N) the boundary of what each view sees through openings (a
            network with ``ModelConfig.open_boundary``), else None.
    """

    u: np.ndarray
    ceiling_v: np.ndarray
    floor_v: np.ndarray
    correspondence: np.ndarray
    covisibility: np.ndarray
    open_ceiling_v: np.ndarray | None = None
    open_floor_v: np.ndarray | None = None

    @property
    def columns(self) -> int:
        return int(self.u.shape[0])

    def swapped(self) -> Prediction:
        """The same prediction with A and B exchanged."""
        return Prediction(
            u=self.u,
            ceiling_v=self.ceiling_v[::-1].copy(),
            floor_v=self.floor_v[::-1].copy(),
            correspondence=self.correspondence[::-1].copy(),
            covisibility=self.covisibility[::-1].copy(),
            open_ceiling_v=None if self.open_ceiling_v is None else self.open_ceiling_v[::-1].copy(),
            open_floor_v=None if self.open_floor_v is None else self.open_floor_v[::-1].copy(),
        )
