"""The structure cue: doors, windows and openings that both views see give the translation.

Each view's detected doors and windows (:mod:`gprcli.wdo`), with the floor-plane end points the detector
gives them from its own distances, are :class:`Landmark` values: not placed on the view's layout, which
stops short of the doors a camera sees through an opening into the next partial room. Under a rotation
hypothesis, a landmark of B and one of A of the same kind and width propose the translation that lays
the first onto the second; the
translation that the most landmark pairs agree on (:func:`best_translation`), each landmark used once, is
a pose hypothesis of its own, and for any pose, the number of landmarks of B that land on a landmark of A
of their kind (:func:`landmark_matches`) is evidence for it in the verifier. A door is a door from any
viewpoint, so the cue reaches pairs whose views share few local features: two partial rooms of an open
plan, a hallway and the room it opens onto (SALVe, Lambert et al. 2022, builds its pose hypotheses the
same way).

Two views on the same side of a door see its ends in the same order of u (:func:`gprcli.wdo.targets.ordered_ends`),
so end is matched with end.

Corners are landmarks too (:func:`corner_landmarks`): where two walls of a view's plan meet, the corner
and its two walls' directions are the same from any viewpoint that sees both walls. A corner landmark's
"ends" are two points ``CORNER_ARM`` along its two walls from the corner, in the plan's counter-clockwise
order, so two corners coincide only where their positions and their walls' directions agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gprcli.geometry.pose import Pose
from gprcli.wdo.detect import Segment


@dataclass(frozen=True)
class Landmark:
    """A door, window or opening of one view: ``ends`` (2, 2) floor-plane end points (X, Z) in the view's
    frame, in the order of u; ``score`` the detector's mean probability."""

    kind: str
    ends: np.ndarray
    score: float

    @property
    def width(self) -> float:
        return float(np.linalg.norm(self.ends[1] - self.ends[0]))


@dataclass(frozen=True)
class StructureConfig:
    """Settings of the structure cue.

    Attributes:
        min_score: detections with a lower mean probability are not landmarks.
        radius: two end points within this distance (camera heights) coincide; the aim for the detector's
            end-point error is 0.15, and two views' errors add.
        width_tolerance: two landmarks may pair when their widths differ by at most this share of the
            larger plus ``radius``.
        min_support: landmark pairs that must agree for a pose hypothesis of its own.
        max_length: farther translations (camera heights) are not proposed.
        kinds: the kinds of detection that are landmarks. Openings are not: ZInD draws many of them across
            open floor, where nothing in the image marks their ends, and the detector finds 1 of the 23
            in the 21 shared real views and a third of the synthetic validation views' (``python
            bench/wdo.py --data ../shared/zind_sample``; ``runs/wdo_v1``'s log). Empty: no detector runs.
        corners: each view's real corners are landmarks too (:func:`corner_landmarks`). Off: on 50 + 50
            ``homes_val2`` pairs, corners alone at weight 3 answer 18 pairs across partial rooms, 8 of them
            right, against 13 and 8 with the cue off, and at 6, 21 and 7 (``python bench/structure.py
            --data homes_val2 --per-kind 50 --weights-list 0 3 6 --landmarks corners``, before
            ``VerifierConfig.layouts_only_margin``): rooms of rectangles share corners under wrong poses
            as well.
    """

    min_score: float = 0.5
    radius: float = 0.3
    width_tolerance: float = 0.25
    min_support: int = 2
    max_length: float = 12.0
    kinds: tuple[str, ...] = ("door", "window")
    corners: bool = False


CORNER_ARM = 0.3  # camera heights along each wall from a corner: the corner landmark's two "ends"


def corner_landmarks(polygon: np.ndarray, kinds: tuple[str, ...]) -> list[Landmark]:
    """A view's real corners as landmarks: the vertices of its plan ``polygon`` (K, 2) where two walls
    meet (``kinds``: each edge's, :attr:`gprcli.layout.view.Layout.edge_kinds`; edge i runs from vertex i
    to i + 1), each with points ``CORNER_ARM`` along the wall before and the wall after it, the polygon
    taken counter-clockwise."""
    polygon = np.asarray(polygon, dtype=np.float64)
    k = len(polygon)
    if k < 3 or len(kinds) != k:
        return []
    x, z = polygon[:, 0], polygon[:, 1]
    order = 1 if float(np.dot(x, np.roll(z, -1)) - np.dot(z, np.roll(x, -1))) > 0 else -1
    out = []
    for i in range(k):
        before, after = (i - 1) % k, i  # the edges into and out of vertex i
        if kinds[before] != "wall" or kinds[after] != "wall":
            continue
        p = polygon[i]
        neighbours = (polygon[(i - order) % k], polygon[(i + order) % k])
        arms = [p + CORNER_ARM * (q - p) / max(float(np.linalg.norm(q - p)), 1e-9) for q in neighbours]
        out.append(Landmark("corner", np.stack(arms), 1.0))
    return out


def landmarks(segments: list[Segment], config: StructureConfig = StructureConfig()) -> list[Landmark]:
    """A view's detected segments of ``config.kinds`` with end points (:attr:`Segment.points`) and at
    least ``min_score``, as landmarks."""
    return [Landmark(seg.kind, seg.points, seg.score) for seg in segments
            if seg.points is not None and seg.score >= config.min_score and seg.kind in config.kinds]


def _compatible(a: Landmark, b: Landmark, config: StructureConfig) -> bool:
    wa, wb = a.width, b.width
    return a.kind == b.kind and abs(wa - wb) <= config.width_tolerance * max(wa, wb) + config.radius


def landmark_matches(pose: Pose, landmarks_a: list[Landmark], landmarks_b: list[Landmark],
                     config: StructureConfig = StructureConfig()) -> list[tuple[int, int]]:
    """The landmarks of B that ``pose`` (a_from_b) lays on a landmark of A of their kind, both ends within
    ``radius``, each landmark used once (closest first): (index in A, index in B) pairs."""
    candidates = []
    for j, b in enumerate(landmarks_b):
        ends = pose.apply(b.ends)
        for i, a in enumerate(landmarks_a):
            if a.kind != b.kind:
                continue
            error = float(np.linalg.norm(a.ends - ends, axis=1).max())
            if error <= config.radius:
                candidates.append((error, i, j))
    used_a, used_b, out = set(), set(), []
    for _, i, j in sorted(candidates):
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            out.append((i, j))
    return out


def best_translation(rotation_deg: float, landmarks_a: list[Landmark], landmarks_b: list[Landmark],
                     config: StructureConfig = StructureConfig()) -> tuple[Pose, int] | None:
    """The pose with ``rotation_deg`` whose translation the most landmark pairs agree on, refined as the
    mean over its matches, and how many match; None where fewer than ``min_support`` do."""
    rotation = Pose(rotation_deg, (0.0, 0.0))
    best: tuple[Pose, int] | None = None
    for a in landmarks_a:
        for b in landmarks_b:
            if not _compatible(a, b, config):
                continue
            offsets = a.ends - rotation.apply(b.ends)
            if np.linalg.norm(offsets[0] - offsets[1]) > 2 * config.radius:
                continue
            t = offsets.mean(axis=0)
            if np.linalg.norm(t) > config.max_length:
                continue
            pose = Pose(rotation_deg, tuple(t))
            matches = landmark_matches(pose, landmarks_a, landmarks_b, config)
            if best is None or len(matches) > best[1]:
                best = (pose, len(matches))
    if best is None or best[1] < config.min_support:
        return None
    pose = best[0]
    matches = landmark_matches(pose, landmarks_a, landmarks_b, config)
    t = np.mean([landmarks_a[i].ends - rotation.apply(landmarks_b[j].ends) for i, j in matches], axis=(0, 1))
    refined = Pose(rotation_deg, tuple(t))
    n = len(landmark_matches(refined, landmarks_a, landmarks_b, config))
    return (refined, n) if n >= best[1] else best
