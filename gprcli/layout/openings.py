"""The boundary through openings: where a view sees on through an opening, and where a door stops it.

ZInD draws each view's visible layout on through openings (a hallway's runs into the living area it opens
onto, a kitchen's into its dining area) and stops it at doors. The network's boundary head closes every
gap in the walls; a network with ``ModelConfig.open_boundary`` has a second head, trained on the visible
layouts of the homes world, that runs on through them, and through some open doors too: the homes world's
open doors do not look enough like real ones.

:func:`through_openings` keeps the closed boundary but for the runs of columns where the open boundary
lies farther and the gap it runs through, measured on the closed boundary across the run, is wider than a
door (``OpeningConfig.min_width``): a door's width is the same from any viewpoint, and the openings
that join spaces into one room are mostly wider. Where the view's doors are known (the W/D/O detector's,
:mod:`gprcli.wdo`), a gap that a door covers stays closed whatever its width: ZInD stops a view's layout at
a door, and a door is a door from any viewpoint.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from gprcli.geometry import equirect
from gprcli.types import Prediction


@dataclass(frozen=True)
class OpeningConfig:
    """Settings of :func:`through_openings`.

    Attributes:
        farther: a column looks through a gap where the open boundary's floor depth exceeds the closed
            one's by this factor (not tuned).
        min_width: a gap at most this wide (camera heights) is taken for a door and stays closed. The
            homes world places doors 0.7 to 0.95 m wide and openings 0.9 to 3.2 m
            (``gprcli/data/synth/homes.py``). On its 150 validation views with ``runs/openbranch_v1``,
            gaps opened from 0, 0.65, 0.8 and 1 camera heights up gave 2D IoU 0.742, 0.741, 0.739 and
            0.718 (``python bench/openings.py --data homes_val2 --weights W``): 0.65 keeps the doors closed
            at no cost there.
        min_columns: runs of fewer columns (of 256) are noise (not tuned).
        door_cover: a gap at least this share of whose columns a detected door covers stays closed (half:
            not tuned).
    """

    farther: float = 1.25
    min_width: float = 0.65
    min_columns: int = 3
    door_cover: float = 0.5


def _runs(mask: np.ndarray) -> list[np.ndarray]:
    """Column indices of each cyclic run of True in ``mask``."""
    n = mask.size
    if mask.all():
        return [np.arange(n)]
    if not mask.any():
        return []
    start = int(np.argmin(mask))  # a False column: runs do not wrap past it
    order = (np.arange(n) + start) % n
    runs, current = [], []
    for i in order:
        if mask[i]:
            current.append(i)
        elif current:
            runs.append(np.array(current))
            current = []
    if current:
        runs.append(np.array(current))
    return runs


def gaps(u: np.ndarray, closed_floor_v: np.ndarray, open_floor_v: np.ndarray,
         config: OpeningConfig = OpeningConfig()) -> list[tuple[np.ndarray, float]]:
    """The runs of columns where the open boundary lies farther than the closed one, each with the gap's
    width: the distance between its jambs, the closed boundary's floor points at the run's two ends."""
    closed = equirect.boundary_v_to_depth(closed_floor_v, 1.0)
    opened = equirect.boundary_v_to_depth(open_floor_v, 1.0)
    n = u.size
    scale = max(1, round(config.min_columns * n / 256))
    out = []
    for run in _runs(opened > closed * config.farther):
        if run.size < scale:
            continue
        # The jambs: on the closed boundary, halfway between the run's end columns and their neighbours.
        columns = np.array([(run[0] - 1) % n, run[0], run[-1], (run[-1] + 1) % n])
        points = equirect.depth_to_points(closed[columns], u[columns])
        out.append((run, float(np.linalg.norm(points[2:].mean(axis=0) - points[:2].mean(axis=0)))))
    return out


def door_columns(u: np.ndarray, doors) -> np.ndarray:
    """(N,) which columns ``u`` lie within one of ``doors``, segments with ``start`` and ``width`` in u
    (:class:`gprcli.wdo.detect.Segment`), cyclic."""
    covered = np.zeros(u.shape, bool)
    for door in doors:
        covered |= equirect.wrap_u(u - door.start) < door.width
    return covered


def through_openings(prediction: Prediction, config: OpeningConfig = OpeningConfig(),
                     doors: tuple | None = None) -> Prediction:
    """``prediction`` with each view's boundary the open one over the gaps wider than a door and not
    covered by one of ``doors`` (per view, the detected doors: :func:`door_columns`; None: not known), the
    closed one elsewhere; a prediction without an open boundary is returned as it is."""
    if prediction.open_floor_v is None:
        return prediction
    floor, ceiling = prediction.floor_v.copy(), prediction.ceiling_v.copy()
    for k in range(floor.shape[0]):
        covered = None if doors is None else door_columns(prediction.u, doors[k])
        for run, width in gaps(prediction.u, prediction.floor_v[k], prediction.open_floor_v[k], config):
            if covered is not None and covered[run].mean() >= config.door_cover:
                continue
            if width > config.min_width:
                floor[k, run] = prediction.open_floor_v[k, run]
                ceiling[k, run] = prediction.open_ceiling_v[k, run]
    return dataclasses.replace(prediction, floor_v=floor, ceiling_v=ceiling)
