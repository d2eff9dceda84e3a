"""Many views of one room: pairs registered, the likeliest first, the poses chained along the most
confident registrations, the layouts fused into one plan."""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass

import numpy as np

from gprcli.errors import InputError
from gprcli.estimate import Estimator, PairEstimate
from gprcli.fusion import FloorPlan, fuse
from gprcli.geometry.pose import Pose
from gprcli.image import same_image
from gprcli.layout import Layout, layout_from_boundaries
from gprcli.registration import Registration

ALL_PAIRS, RANKED_PAIRS = "all", "ranked"
PAIR_ORDERS = (ALL_PAIRS, RANKED_PAIRS)
# With ranked pairs, registration stops once every view is joined to view 0 through registrations at least
# this confident and is in at least MIN_REGISTERED registered pairs (its layout is the median over them;
# the others check the first). On the shared sample's six views of one open plan
# (`python bench/multiview.py --data ../shared/zind_sample --pairs ranked|all`) 3 registers 13 of the 15
# pairs, places all six views with the same rotations and gives the same plan as every pair (IoU with the
# complete room 0.750 against 0.749); 2 registers 10 and the plan drops to 0.714. On the 13 homes-world
# validation rooms of five to eight views (`python bench/stopping.py --data homes_val2`) 3, 2 and 1 register
# 190, 169 and 160 pairs, place 72 of the 77 views each, and give plans of mean IoU 0.608, 0.591, 0.586.
CONFIDENT = 0.9
MIN_REGISTERED = 3


@dataclass(frozen=True)
class Reconstruction:
    """A multi-view result: the plan (None if some view could not be registered, unless ``partial``: then
    the registered views') and its parts."""

    plan: FloorPlan | None
    layouts: list[Layout]
    poses: list[Pose | None]
    edges: list[tuple[int, int, Registration]]  # (parent, child, registration child -> parent)
    estimates: dict[tuple[int, int], PairEstimate]

    @property
    def unregistered(self) -> list[int]:
        return [i for i, p in enumerate(self.poses) if p is None]


def reconstruct(
    images: list[np.ndarray],
    estimator: Estimator,
    names: list[str] | None = None,
    camera_height_m: float | None = None,
    full_images: list[np.ndarray] | None = None,
    progress=None,
    frames: list | None = None,
    partial: bool = False,
    pairs: str = RANKED_PAIRS,
    min_registered: int = MIN_REGISTERED,
) -> Reconstruction:
    """Register every view to the first and fuse.

    Pairs of views are registered (:func:`pair_order`): with ``pairs="all"`` every pair; with
    ``"ranked"`` the pairs that share the most SIFT matches first, until every view is joined to view 0
    through registrations of confidence at least :data:`CONFIDENT` and is in :data:`MIN_REGISTERED`
    registered pairs (or its pairs run out). The poses are chained along the most confident
    registrations (a maximum spanning tree grown from view 0, Prim's algorithm), so a view that does not
    see view 0 well can still join through another. Each view's layout is the median of its boundaries
    over the pairs it is in.

    Args:
        images: V >= 2 panoramas at the network's input size.
        estimator: the registration method.
        progress: optional callable(advance) called once per pair.
        frames: each view's :meth:`Estimator.wall_frame` of its full image, if already measured.
        partial: where some views cannot be registered, fuse those that are (view 0 and at least one
            other) instead of giving no plan.
        pairs: :data:`RANKED_PAIRS` or :data:`ALL_PAIRS`.
        min_registered: with ranked pairs, the registered pairs each view needs before registration
            stops (:data:`MIN_REGISTERED`).
    """
    if pairs not in PAIR_ORDERS:
        raise InputError(f"pairs must be one of {', '.join(PAIR_ORDERS)}, got {pairs!r}")
    v = len(images)
    if v < 2:
        raise InputError("reconstruction needs at least two panoramas")
    full = full_images if full_images is not None else images
    # Each view's wall direction and, when there are several pairs to match, SIFT features, computed once.
    if frames is None:
        frames = [estimator.wall_frame(f) for f in full]
    features = [None] * v
    if v > 2 and (estimator.method != "gprnet" or all(f is not None for f in frames)):
        features = [estimator.view_features(f) for f in full]
    done = threading.Event()
    threading.Thread(target=_prepare_views, args=(estimator, images, full, done), daemon=True,
                     name="gprcli-views").start()
    estimates: dict[tuple[int, int], PairEstimate] = {}
    try:  # the helper stops once the pairs are registered, or one of them raised
        order = pair_order(features, estimator) if pairs == RANKED_PAIRS else [
            (i, j) for i in range(v) for j in range(i + 1, v)]
        for n, (i, j) in enumerate(order):
            pair_features = None if features[i] is None else (features[i], features[j])
            estimate = estimator.estimate(images[i], images[j], full[i], full[j], (frames[i], frames[j]),
                                          pair_features)
            if same_image(images[i], images[j]):  # a duplicate says nothing about where it was taken
                failed = Registration.failed("the same image twice", estimator.method)
                estimate = dataclasses.replace(estimate, registration=failed)
            estimates[(i, j)] = estimate
            if progress is not None:
                progress(1)
            if pairs == RANKED_PAIRS and enough(estimates, v, order[n + 1 :], min_registered):
                if progress is not None:
                    progress(len(order) - n - 1)  # the pairs not needed
                break
    finally:
        done.set()

    # Per-view layouts: median boundaries over the pairs registered.
    layouts = []
    for k in range(v):
        ceil, floor = [], []
        for (i, j), est in estimates.items():
            if k in (i, j):
                side = 0 if k == i else 1
                ceil.append(est.prediction.ceiling_v[side])
                floor.append(est.prediction.floor_v[side])
        u = next(iter(estimates.values())).prediction.u
        layouts.append(
            layout_from_boundaries(
                np.median(ceil, axis=0), np.median(floor, axis=0), u, estimator.layout_config,
                None if frames[k] is None else frames[k].plan_direction,
            )
        )

    # Maximum-confidence spanning tree from view 0.
    poses: list[Pose | None] = [Pose.identity()] + [None] * (v - 1)
    edges = []
    while True:
        best = None
        for (i, j), est in estimates.items():
            reg = est.registration
            if not reg.ok or (poses[i] is None) == (poses[j] is None):
                continue
            if best is None or reg.confidence > best[2].confidence:
                best = (i, j, reg)
        if best is None:
            break
        i, j, reg = best
        if poses[i] is not None:  # j joins: view0_from_j = view0_from_i o i_from_j
            poses[j] = poses[i].compose(reg.a_from_b)
            edges.append((i, j, reg))
        else:  # i joins: view0_from_i = view0_from_j o j_from_i
            poses[i] = poses[j].compose(reg.a_from_b.inverse())
            edges.append((j, i, reg))
    kept = [k for k in range(v) if poses[k] is not None]
    plan = None
    if len(kept) == v or (partial and len(kept) >= 2):
        plan = fuse([layouts[k] for k in kept], [poses[k] for k in kept],
                    [names[k] if names is not None else f"view {k}" for k in kept], camera_height_m)
    return Reconstruction(plan, layouts, poses, edges, estimates)


def _prepare_views(estimator: Estimator, images: list[np.ndarray], full: list[np.ndarray],
                   done: threading.Event) -> None:
    """What a view's pairs may need of it, on a thread while the pairs register, until ``done``: each
    view's backbone map, then its appearance description (for the pairs whose evidence is weak). The
    pairs find them kept (the same values as computing them in turn); a failure is left for the pair that
    needs the value to raise."""
    try:
        for image in images:
            if done.is_set():
                return
            estimator.view_maps(image)
        for image in full:
            if done.is_set():
                return
            estimator.appearance.description(image)
    except Exception:  # noqa: BLE001 - raised again, where it matters, by the pair that needs the value
        return


def pair_order(features: list, estimator: Estimator) -> list[tuple[int, int]]:
    """Every pair (i < j) of the views, those whose SIFT features (one per view, as
    :func:`~gprcli.registration.sift.extract_features` gives them) match most often first; in index order
    where a view has no features."""
    v = len(features)
    pairs = [(i, j) for i in range(v) for j in range(i + 1, v)]
    if any(f is None for f in features):
        return pairs
    from gprcli.registration.sift import match_features

    count = {(i, j): len(match_features(features[i], features[j], estimator.sift_config)) for i, j in pairs}
    return sorted(pairs, key=lambda p: -count[p])


def enough(estimates: dict[tuple[int, int], PairEstimate], v: int, remaining: list[tuple[int, int]],
           min_registered: int = MIN_REGISTERED) -> bool:
    """Whether ranked registration may stop (:func:`reconstruct`): every view joined to view 0 through
    registrations of confidence at least :data:`CONFIDENT`, and in at least ``min_registered`` registered
    pairs unless none of its pairs remain."""
    parent = list(range(v))

    def root(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    registered = [0] * v
    for (i, j), est in estimates.items():
        reg = est.registration
        if reg.ok:
            registered[i] += 1
            registered[j] += 1
            if reg.confidence >= CONFIDENT:
                parent[root(i)] = root(j)
    if len({root(k) for k in range(v)}) > 1:
        return False
    left = {k for pair in remaining for k in pair}
    return all(registered[k] >= min_registered or k not in left for k in range(v))
