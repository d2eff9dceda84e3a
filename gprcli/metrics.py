"""Evaluation metrics (``shared/DESIGN.md`` section 4): pose errors, mAA, 2D/3D IoU, delta_1 and the summary.

Poses are :class:`~gprcli.geometry.pose.Pose` values ``a_from_b`` (degrees, camera-height units);
polygons are (K, 2) floor-plane (X, Z) arrays or shapely polygons in one common frame (camera A's).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon

from gprcli.geometry.polygon import to_shapely
from gprcli.geometry.pose import Pose, wrap_degrees
from gprcli.layout.edges import WALL, distance_to_segments, layout_edge_kinds

# delta_1 threshold: a pixel is right when max(d_pred / d_gt, d_gt / d_pred) < DELTA1_THRESHOLD.
DELTA1_THRESHOLD = 1.25


def rotation_error_deg(pred: Pose, gt: Pose) -> float:
    """|wrap(rot_pred - rot_gt)| in degrees, in [0, 180]."""
    return float(abs(wrap_degrees(pred.rotation_deg - gt.rotation_deg)))


def translation_error_deg(pred: Pose, gt: Pose) -> float:
    """Angle in degrees, in [0, 180], between the predicted and GT translation directions.

    No sign folding (GPR-Net's translation has a known sign). NaN when either translation is zero (no
    direction); :func:`mAA` counts NaN as wrong.
    """
    a, b = pred.t, gt.t
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0.0 or nb == 0.0:
        return math.nan
    # atan2 of |cross| and dot is accurate for small angles, where acos of the cosine is not.
    return math.degrees(math.atan2(abs(a[0] * b[1] - a[1] * b[0]), float(a @ b)))


def translation_error(pred: Pose, gt: Pose) -> float:
    """|t_pred - t_gt| in camera heights (multiply by the camera height in metres for metres)."""
    return float(np.linalg.norm(pred.t - gt.t))


def mAA(errors: Iterable[float | None], max_threshold: int) -> float:
    """Mean average accuracy: the mean over thresholds 1, 2, ..., max_threshold (degrees) of the
    fraction of errors strictly below the threshold.

    None, NaN and inf (failed pairs) count as wrong at every threshold. NaN for an empty list.
    """
    if max_threshold < 1:
        raise ValueError(f"max_threshold must be at least 1, got {max_threshold}")
    e = _errors(errors)
    if len(e) == 0:
        return math.nan
    thresholds = np.arange(1, int(max_threshold) + 1, dtype=np.float64)
    return float((e[None, :] < thresholds[:, None]).mean())


def _errors(errors: Iterable[float | None]) -> np.ndarray:
    """Errors -> float array with failed entries (None, NaN) as inf."""
    e = np.array([math.inf if x is None else float(x) for x in errors], dtype=np.float64)
    e[np.isnan(e)] = math.inf
    return e


def _poly(p: np.ndarray | Polygon) -> Polygon:
    return p if isinstance(p, Polygon) else to_shapely(p)


def iou2d(pred: np.ndarray | Polygon, gt: np.ndarray | Polygon) -> float:
    """2D intersection over union of two floor polygons in one frame; 0 when the union is empty."""
    pp, pg = _poly(pred), _poly(gt)
    union = pp.union(pg).area
    return float(pp.intersection(pg).area / union) if union > 0 else 0.0


def iou3d(pred: np.ndarray | Polygon, h_pred: float, gt: np.ndarray | Polygon, h_gt: float) -> float:
    """3D IoU of two prisms standing on one floor: polygon extruded to its floor-to-ceiling height.

    IoU = A_int min(h_p, h_g) / (A_p h_p + A_g h_g - A_int min(h_p, h_g)); heights in camera heights
    (any common unit). 0 when the union is empty.
    """
    pp, pg = _poly(pred), _poly(gt)
    inter = pp.intersection(pg).area * min(h_pred, h_gt)
    union = pp.area * h_pred + pg.area * h_gt - inter
    return float(inter / union) if union > 0 else 0.0


def delta1(pred_depth: np.ndarray, gt_depth: np.ndarray, threshold: float = DELTA1_THRESHOLD) -> float:
    """Fraction of pixels with max(d_pred / d_gt, d_gt / d_pred) < threshold.

    Args:
        pred_depth, gt_depth: dense layout-depth maps of the same shape (H, W), e.g. from
            :func:`gprcli.data.targets.layout_depth_map`.
    Returns:
        The fraction over pixels whose GT depth is finite and positive; a prediction that is not finite
        or not positive there counts as wrong. NaN when no pixel has a valid GT.
    """
    p, g = np.asarray(pred_depth, dtype=np.float64), np.asarray(gt_depth, dtype=np.float64)
    if p.shape != g.shape:
        raise ValueError(f"depth maps differ in shape: {p.shape} vs {g.shape}")
    valid = np.isfinite(g) & (g > 0)
    if not valid.any():
        return math.nan
    p, g = p[valid], g[valid]
    ok = np.isfinite(p) & (p > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(ok, np.maximum(p / g, g / p), np.inf)
    return float((ratio < threshold).mean())


@dataclass(frozen=True)
class PairResult:
    """The per-pair numbers of an evaluation.

    Attributes:
        key: the pair's name.
        failed: registration gave no pose; the pose errors are then None.
        rot_err_deg, trans_err_deg: pose errors in degrees (:func:`rotation_error_deg`,
            :func:`translation_error_deg`).
        trans_err: |t_pred - t_gt| in camera heights; trans_err_m the same in metres (None if unknown).
        iou2d_visible, iou3d_visible: layout vs the union of both panos' ``layout_visible`` (frame A).
        delta1: delta_1 of the layout-depth map from camera A.
        iou2d_complete, iou3d_complete: layout vs ``layout_complete``.
        seconds: wall time spent on the pair.
        reason: why the pair failed, if it did.
        confidence: the registration's confidence where it gave a pose (what ``--min-confidence`` compares).
        same_partial_room: the two views stand in one partial room (else across partial rooms of one
            complete room: an open plan's kitchen and living area, a hallway and the room it opens onto).
    """

    key: str
    failed: bool = False
    rot_err_deg: float | None = None
    trans_err_deg: float | None = None
    trans_err: float | None = None
    trans_err_m: float | None = None
    iou2d_visible: float | None = None
    iou3d_visible: float | None = None
    delta1: float | None = None
    iou2d_complete: float | None = None
    iou3d_complete: float | None = None
    seconds: float = 0.0
    reason: str | None = None
    confidence: float | None = None
    same_partial_room: bool | None = None


AGGREGATE_KEYS = (
    "R_mAA@5", "R_mAA@10", "T_mAA@5", "T_mAA@10", "rot_err_median", "trans_err_median",
    "trans_err_median_m", "iou2d_visible", "iou3d_visible", "delta1", "iou2d_complete", "iou3d_complete",
    "pairs", "failed", "seconds_per_pair",
)
_LAYOUT_FIELDS = ("iou2d_visible", "iou3d_visible", "delta1", "iou2d_complete", "iou3d_complete")


def _median(values: Sequence[float | None]) -> float:
    v = np.array([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
    return float(np.median(v)) if len(v) else math.nan


# An answer is right when its rotation and its translation's direction are both within this (degrees).
RIGHT_DEG = 10.0


def answering(records: Sequence[PairResult], min_confidence: float = 0.0) -> tuple[int, int]:
    """(pairs answered, answers right) with the answers under ``min_confidence`` taken as refusals: an
    answer is right when its rotation and translation direction are within :data:`RIGHT_DEG`."""
    answered = [r for r in records if not r.failed and (r.confidence or 0.0) >= min_confidence]
    right = [r for r in answered if r.rot_err_deg is not None and r.trans_err_deg is not None
             and r.rot_err_deg < RIGHT_DEG and r.trans_err_deg < RIGHT_DEG]
    return len(answered), len(right)


# The kinds of pair that :func:`answering_by_kind` counts apart.
PAIR_KINDS = ("same partial room", "across partial rooms")


def answering_by_kind(records: Sequence[PairResult], thresholds: Sequence[float]) -> dict:
    """{threshold as "0.50": {kind: {"pairs", "answered", "right"}}} for "all" and each of :data:`PAIR_KINDS`
    (:func:`answering`)."""
    groups = {"all": list(records),
              PAIR_KINDS[0]: [r for r in records if r.same_partial_room is True],
              PAIR_KINDS[1]: [r for r in records if r.same_partial_room is False]}
    return {f"{t:.2f}": {kind: dict(zip(("pairs", "answered", "right"), (len(rs), *answering(rs, t)), strict=True))
                         for kind, rs in groups.items() if rs}
            for t in thresholds}


def aggregate(records: Sequence[PairResult]) -> dict:
    """Summarise per-pair results into the fixed keys of :data:`AGGREGATE_KEYS`.

    - ``R_mAA@X`` / ``T_mAA@X``: :func:`mAA` of rotation / translation-direction errors over all pairs;
      a failed pair is wrong at every threshold.
    - ``rot_err_median``, ``trans_err_median`` (degrees) and ``trans_err_median_m`` (metres, pairs with
      a known scale only): medians over the pairs that were registered (failed pairs are excluded here
      and counted in ``failed``); NaN when there are none.
    - Layout means (``iou2d_*``, ``iou3d_*``, ``delta1``): over all pairs, a failed pair (or a pair with
      no layout value) counts as 0.
    - ``pairs``, ``failed``: counts; ``seconds_per_pair``: mean wall time per pair.
    Every value is NaN (counts 0) for an empty list.
    """
    n = len(records)
    ok = [r for r in records if not r.failed]
    rot = [None if r.failed else r.rot_err_deg for r in records]
    trans = [None if r.failed else r.trans_err_deg for r in records]
    out: dict = {
        "R_mAA@5": mAA(rot, 5) if n else math.nan,
        "R_mAA@10": mAA(rot, 10) if n else math.nan,
        "T_mAA@5": mAA(trans, 5) if n else math.nan,
        "T_mAA@10": mAA(trans, 10) if n else math.nan,
        "rot_err_median": _median([r.rot_err_deg for r in ok]),
        "trans_err_median": _median([r.trans_err_deg for r in ok]),
        "trans_err_median_m": _median([r.trans_err_m for r in ok]),
    }
    for field in _LAYOUT_FIELDS:
        values = [0.0 if r.failed or getattr(r, field) is None or not math.isfinite(getattr(r, field))
                  else float(getattr(r, field)) for r in records]
        out[field] = float(np.mean(values)) if n else math.nan
    out["pairs"] = n
    out["failed"] = n - len(ok)
    out["seconds_per_pair"] = float(np.mean([r.seconds for r in records])) if n else math.nan
    return {key: out[key] for key in AGGREGATE_KEYS}


# --------------------------------------------------------------------------------------------------
# Walls and corners of one view's plan against its annotation
# --------------------------------------------------------------------------------------------------
# An annotated edge (ZInD's layout_visible) within this of the camera's ray is the annotation's occlusion,
# not a wall. Of the 16 annotated sample views' edges (layout.edges.grazing_deg), those along a ray lie
# within 1.6 deg of it and the walls from 3.9 deg up; the one edge between is the wall of pano_26's closet
# that its camera stands against (1.9 deg), which it does not see either.
ANNOTATED_OCCLUSION_DEG = 2.0
# A wall within this of an annotated wall (camera heights) is where the annotation has one.
WALL_TOLERANCE = 0.15


def annotated_edge_kinds(visible: np.ndarray) -> tuple[str, ...]:
    """The kinds of an annotated visible layout's edges, seen from the camera at the origin: walls, and
    occlusions where an edge runs along the camera's ray (:data:`ANNOTATED_OCCLUSION_DEG`)."""
    return layout_edge_kinds(np.asarray(visible, dtype=np.float64), max_grazing_deg=ANNOTATED_OCCLUSION_DEG)


def _wall_samples(ring: np.ndarray, kinds: Sequence[str], step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step`` along the ring's wall edges, and the length each stands for."""
    points, weights = [], []
    for a, b, kind in zip(ring, np.roll(ring, -1, axis=0), kinds, strict=True):
        length = float(np.linalg.norm(b - a))
        if kind != WALL or length == 0.0:
            continue
        n = max(int(math.ceil(length / step)), 1)
        t = (np.arange(n) + 0.5) / n
        points.append(a + t[:, None] * (b - a))
        weights.append(np.full(n, length / n))
    if not points:
        return np.zeros((0, 2)), np.zeros(0)
    return np.concatenate(points), np.concatenate(weights)


def _distance_to_walls(points: np.ndarray, ring: np.ndarray, kinds: Sequence[str]) -> np.ndarray:
    """(P,) each point's distance to the nearest wall edge of a ring (inf without walls)."""
    walls = np.array([k == WALL for k in kinds], dtype=bool)
    if not walls.any() or len(points) == 0:
        return np.full(len(points), np.inf)
    return distance_to_segments(points, ring[walls], np.roll(ring, -1, axis=0)[walls]).min(axis=1)


def wall_agreement(
    ring: np.ndarray, kinds: Sequence[str], gt: np.ndarray, gt_kinds: Sequence[str],
    tolerance: float = WALL_TOLERANCE, step: float = 0.02,
) -> tuple[float, float, float, float]:
    """How the walls of a plan lie on an annotation's walls, by length (one frame, camera heights).

    Returns:
        (length of the plan's walls within ``tolerance`` of an annotated wall, length of the plan's walls,
        length of the annotated walls within ``tolerance`` of a plan's wall, length of the annotated walls):
        the first over the second is the share of what is marked wall that is a wall (precision), the
        third over the fourth the share of the annotated walls found as walls (recall). Sums over views
        weight each by its walls' length.
    """
    ring, gt = np.asarray(ring, dtype=np.float64), np.asarray(gt, dtype=np.float64)
    points, weights = _wall_samples(ring, kinds, step)
    gt_points, gt_weights = _wall_samples(gt, gt_kinds, step)
    on_gt = _distance_to_walls(points, gt, gt_kinds) <= tolerance
    found = _distance_to_walls(gt_points, ring, kinds) <= tolerance
    return (float(weights[on_gt].sum()), float(weights.sum()), float(gt_weights[found].sum()),
            float(gt_weights.sum()))


def real_corners(ring: np.ndarray, kinds: Sequence[str]) -> np.ndarray:
    """(C, 2) the vertices where two walls meet (both edges walls), not the ends of an occlusion."""
    ring = np.asarray(ring, dtype=np.float64)
    walls = np.array([k == WALL for k in kinds], dtype=bool)
    return ring[walls & np.roll(walls, 1)]  # vertex i: edge i - 1 arrives, edge i leaves


def corner_errors(ring: np.ndarray, kinds: Sequence[str], gt: np.ndarray, gt_kinds: Sequence[str]) -> np.ndarray:
    """(C,) the distance (camera heights) from each of the plan's real corners to the nearest annotated real
    corner; empty where either has none."""
    mine, theirs = real_corners(ring, kinds), real_corners(gt, gt_kinds)
    if len(mine) == 0 or len(theirs) == 0:
        return np.zeros(0)
    return np.linalg.norm(mine[:, None, :] - theirs[None, :, :], axis=2).min(axis=1)


# --------------------------------------------------------------------------------------------------
# Doors, windows and openings (gprcli.wdo)
# --------------------------------------------------------------------------------------------------
# A detected door, window or opening matches an annotated one of its kind where their column extents
# overlap by at least this IoU (the PASCAL VOC box rule, on the panorama's columns).
WDO_MATCH_IOU = 0.5


def arc_iou(a: tuple[float, float], b: tuple[float, float]) -> float:
    """IoU of two arcs of the panorama, each (start u, width), cyclic."""
    shift = (b[0] - a[0]) % 1.0
    inter = 0.0
    for offset in (shift - 1.0, shift):  # b placed before and after a's start
        inter += max(0.0, min(a[1], offset + b[1]) - max(0.0, offset))
    union = a[1] + b[1] - inter
    return inter / union if union > 0 else 0.0


def wdo_matches(found: Sequence, seen: dict[str, np.ndarray], min_iou: float = WDO_MATCH_IOU
                ) -> list[tuple[int, str, int]]:
    """Match one view's detected segments (``kind``, ``start``, ``width``, ``score``:
    :class:`gprcli.wdo.detect.Segment`) to its annotated ones (:attr:`gprcli.data.zind.Panorama.seen`):
    greedy by score, each annotation used once, same kind, arc IoU >= ``min_iou``.

    Returns:
        (index into ``found``, kind, index into ``seen[kind]``) per match.
    """
    from gprcli.wdo.targets import segment_arc

    arcs = {kind: [segment_arc(s) for s in segs] for kind, segs in seen.items()}
    used: set[tuple[str, int]] = set()
    out = []
    for i in sorted(range(len(found)), key=lambda i: -found[i].score):
        seg = found[i]
        best, best_iou = None, min_iou
        for j, arc in enumerate(arcs.get(seg.kind, [])):
            iou = arc_iou((seg.start, seg.width), arc)
            if (seg.kind, j) not in used and iou >= best_iou:
                best, best_iou = j, iou
        if best is not None:
            used.add((seg.kind, best))
            out.append((i, seg.kind, best))
    return out


def wdo_scores(found: Sequence[Sequence], seen: Sequence[dict[str, np.ndarray]],
               min_iou: float = WDO_MATCH_IOU) -> dict:
    """Precision, recall and F1 of detected doors, windows and openings over views (lists per view), all
    kinds together and per kind (``{kind}_precision``, ...), with the counts."""
    from gprcli.wdo.targets import CLASSES

    kinds = CLASSES[1:]
    n_found = dict.fromkeys(kinds, 0)
    n_seen = dict.fromkeys(kinds, 0)
    n_match = dict.fromkeys(kinds, 0)
    for f, s in zip(found, seen, strict=True):
        for seg in f:
            n_found[seg.kind] += 1
        for kind in kinds:
            n_seen[kind] += len(s.get(kind, ()))
        for _, kind, _ in wdo_matches(f, s, min_iou):
            n_match[kind] += 1

    def prf(m: int, nf: int, ns: int) -> tuple[float, float, float]:
        p = m / nf if nf else 0.0
        r = m / ns if ns else 0.0
        return p, r, (2 * p * r / (p + r) if p + r else 0.0)

    p, r, f1 = prf(sum(n_match.values()), sum(n_found.values()), sum(n_seen.values()))
    out = {"precision": p, "recall": r, "f1": f1, "found": sum(n_found.values()), "seen": sum(n_seen.values()),
           "matched": sum(n_match.values())}
    for kind in kinds:
        kp, kr, kf = prf(n_match[kind], n_found[kind], n_seen[kind])
        out.update({f"{kind}_precision": kp, f"{kind}_recall": kr, f"{kind}_f1": kf,
                    f"{kind}_found": n_found[kind], f"{kind}_seen": n_seen[kind]})
    return out


def end_point_errors(found: Sequence[Sequence], panos: Sequence, kinds: Sequence[str] = ("door", "window")
                     ) -> np.ndarray:
    """The distance (camera heights) of each end point of the detected segments that match an annotated one
    (:func:`wdo_matches`) and carry their own end points (``points``) to the annotated end, over views;
    ``panos``: each view's :class:`~gprcli.data.zind.Panorama` (its ``seen``)."""
    from gprcli.wdo.targets import ordered_ends

    out = []
    for segments, pano in zip(found, panos, strict=True):
        for i, kind, j in wdo_matches(segments, pano.seen):
            if kind in kinds and segments[i].points is not None:
                out += list(np.linalg.norm(segments[i].points - ordered_ends(pano.seen[kind][j]), axis=1))
    return np.asarray(out, dtype=np.float64)


def end_point_error(found: Sequence[Sequence], panos: Sequence) -> float:
    """The median of :func:`end_point_errors` (NaN where none)."""
    errors = end_point_errors(found, panos)
    return float(np.median(errors)) if len(errors) else math.nan
