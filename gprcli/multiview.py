"""Many views of one room: pairs registered, the likeliest first, the poses chained along the most
confident registrations, the layouts fused into one plan."""

from __future__ import annotations

import dataclasses
import itertools
import threading
from collections.abc import Iterable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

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
# this confident and needs no more pairs to check it (StopRule).
CONFIDENT = 0.9
MIN_REGISTERED = 3
# Pairs registered at once (_PairsAhead). Most of a pair's work holds the GIL, yet two at a time use the
# second core, which the views' helper leaves idle once it has described every view. The 10-view
# homes_test room (tour s9700_00036), warm, one at a time and two, alternated three times (two runs
# each): 4.81, 4.78, 4.64, 4.71, 4.46, 4.51 s against 4.61, 4.49, 4.31, 4.44, 4.54, 4.47 s, the same poses;
# `python bench/multiview.py` cold 6.0 and 5.7 s against 5.4 and 5.4 s, peak 782-793 MB against 835-862
# MB. The shared sample's six views (12 pairs) gain nothing: cold 3.6 and 3.5 s against 3.7 and 3.5 s.
# Three at once lose (`python bench/multiview.py --pairs-ahead 2|3 --no-cold`, the ten views, alternated:
# 4.5, 4.5, 4.8 s against 5.0, 4.9, 4.8 s).
PAIRS_AHEAD = 2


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


@dataclass(frozen=True)
class StopRule:
    """When ranked registration stops, and which pairs it skips (:func:`reconstruct`).

    The defaults were chosen on the 13 homes-world validation rooms of five to eight views (``python
    bench/stopping.py --data homes_val2 --values 3,3f2s,3f1s,3f1st4,3f1st6``): 3 registered pairs alone
    register 190 pairs, place 72 of the 77 views and give plans of mean IoU 0.608 with the complete room;
    with a view settled after one failed pair and the settled views' pairs skipped, 166 pairs, 72 views,
    0.609; giving up a view after 6 tries, 165, 72, 0.610; after 4, 152 pairs but 71 views. Confirmed on
    the shared sample's six views (``--data ../shared/zind_sample``: 12 pairs instead of 13, all six placed,
    IoU 0.750 against 0.748) and on a 10-view ``homes_test`` room (tour ``s9700_00036``: 19 pairs instead
    of 44, all ten placed, IoU 0.812 against 0.800). 2 registered pairs instead of 3 cost plan quality
    (``2s``: 153 pairs, 0.594).

    Attributes:
        min_registered: the registered pairs a view needs (its layout is the median over them; the others
            check the first): :data:`MIN_REGISTERED`.
        max_failed: a view whose pairs failed this many times needs no more, once it is joined
            (None: never). A view that sees few of the others keeps failing with them.
        skip_settled: a pair whose two views need no more pairs and are already joined to each other
            through confident registrations is not registered: it can neither join nor check a view.
        max_tries: a view not yet joined to view 0 after this many of its pairs were tried is given up
            (None: never): its other pairs are skipped and registration no longer waits for it. Its
            pairs come in the order of their SIFT matches, so the first ones are its likeliest partners.
    """

    min_registered: int = MIN_REGISTERED
    max_failed: int | None = 1
    skip_settled: bool = True
    max_tries: int | None = 6


class Tally:
    """What the registered pairs have given so far, for the :class:`StopRule`: each view's registered and
    failed pairs, and which views are joined through registrations of confidence at least
    :data:`CONFIDENT` (a union-find)."""

    def __init__(self, v: int, rule: StopRule = StopRule()):
        self.rule = rule
        self.registered = [0] * v
        self.failed = [0] * v
        self._parent = list(range(v))

    def root(self, k: int) -> int:
        while self._parent[k] != k:
            self._parent[k] = self._parent[self._parent[k]]
            k = self._parent[k]
        return k

    def add(self, i: int, j: int, registration: Registration) -> None:
        counts = self.registered if registration.ok else self.failed
        counts[i] += 1
        counts[j] += 1
        if registration.ok and registration.confidence >= CONFIDENT:
            self._parent[self.root(i)] = self.root(j)

    def settled(self, k: int) -> bool:
        """Whether view ``k`` needs no more pairs to check it (it may still need one to join)."""
        rule = self.rule
        return self.registered[k] >= rule.min_registered or (
            rule.max_failed is not None and self.failed[k] >= rule.max_failed)

    def joined(self, k: int) -> bool:
        return self.root(k) == self.root(0)

    def given_up(self, k: int) -> bool:
        """Whether view ``k`` is left unjoined (:attr:`StopRule.max_tries`)."""
        tries = self.rule.max_tries
        return tries is not None and self.registered[k] + self.failed[k] >= tries and not self.joined(k)

    def needed(self, i: int, j: int) -> bool:
        """Whether the pair may still add something: see :attr:`StopRule.skip_settled` and
        :attr:`StopRule.max_tries`."""
        if self.given_up(i) or self.given_up(j):
            return False
        return not (self.rule.skip_settled and self.settled(i) and self.settled(j) and self.root(i) == self.root(j))

    def enough(self, remaining: list[tuple[int, int]]) -> bool:
        """Every view joined to view 0 (or given up) and settled, or with none of its pairs left in
        ``remaining``."""
        v = len(self.registered)
        if not all(self.joined(k) or self.given_up(k) for k in range(v)):
            return False
        left = {k for pair in remaining for k in pair}
        return all(self.settled(k) or k not in left or self.given_up(k) for k in range(v))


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
    stop: StopRule = StopRule(),
) -> Reconstruction:
    """Register every view to the first and fuse.

    Pairs of views are registered (:func:`pair_order`): with ``pairs="all"`` every pair; with
    ``"ranked"`` the pairs that share the most SIFT matches first, until every view is joined to view 0
    through registrations of confidence at least :data:`CONFIDENT` and needs no more pairs to check it
    (``stop``, :class:`StopRule`: by default in :data:`MIN_REGISTERED` registered pairs, or one of its
    pairs failed, or its pairs ran out), skipping the pairs that can add nothing and giving up a view that
    its first pairs did not join. The poses are chained along the most confident
    registrations (a maximum spanning tree grown from view 0, Prim's algorithm), so a view that does not
    see view 0 well can still join through another. Each view's layout is the median of its boundaries
    over the pairs it is in. The next pair in the order registers on a thread while the one before it does
    (:data:`PAIRS_AHEAD`, :class:`_PairsAhead`), with the same results as one pair at a time.

    Args:
        images: V >= 2 panoramas at the network's input size.
        estimator: the registration method.
        progress: optional callable(advance) called once per pair.
        frames: each view's :meth:`Estimator.wall_frame` of its full image, if already measured.
        partial: where some views cannot be registered, fuse those that are (view 0 and at least one
            other) instead of giving no plan.
        pairs: :data:`RANKED_PAIRS` or :data:`ALL_PAIRS`.
        stop: with ranked pairs, when registration stops and which pairs it skips.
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
    # numpy's BLAS on one thread while the helper runs the backbone: OpenBLAS's second thread contends with
    # ONNX Runtime's for the cores. Ranking the 45 pairs of a 10-view homes-world room (pair_order) took
    # 2.25 / 1.83 s with two BLAS threads and 0.84 / 0.65 s with one, in alternated warm runs of
    # reconstruct_files (tour s9700_00036 of homes_test), the same room.
    def register(i: int, j: int) -> PairEstimate:
        pair_features = None if features[i] is None else (features[i], features[j])
        estimate = estimator.estimate(images[i], images[j], full[i], full[j], (frames[i], frames[j]),
                                      pair_features, matched.get((i, j)))
        if same_image(images[i], images[j]):  # a duplicate says nothing about where it was taken
            failed = Registration.failed("the same image twice", estimator.method)
            estimate = dataclasses.replace(estimate, registration=failed)
        return estimate

    matched: dict[tuple[int, int], object] = {}  # each pair's SIFT matches, made once
    with (threadpool_limits(limits=1, user_api="blas"), _ViewHelper(estimator, images, full) as helper,
          _PairsAhead(register, PAIRS_AHEAD) as ahead):
        estimates: dict[tuple[int, int], PairEstimate] = {}
        try:  # the helpers stop once the pairs are registered, or one of them raised
            order = pair_order(features, estimator, matched) if pairs == RANKED_PAIRS else [
                (i, j) for i in range(v) for j in range(i + 1, v)]
            tally = Tally(v, stop)
            for n, (i, j) in enumerate(order):
                if pairs == RANKED_PAIRS and not tally.needed(i, j):
                    if progress is not None:
                        progress(1)
                    continue
                ahead.start(p for p in order[n:] if pairs != RANKED_PAIRS or tally.needed(*p))
                estimate = ahead.result((i, j))
                estimates[(i, j)] = estimate
                tally.add(i, j, estimate.registration)
                if progress is not None:
                    progress(1)
                if pairs == RANKED_PAIRS and tally.enough(order[n + 1 :]):
                    if progress is not None:
                        progress(len(order) - n - 1)  # the pairs not needed
                    break
        finally:
            helper.stop()
            ahead.stop()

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


class _ViewHelper:
    """A thread that prepares what a view's pairs may need of it while the pairs register, until
    :meth:`stop`: each view's backbone map, then its appearance description (for the pairs whose evidence
    is weak). The pairs find them kept (the same values as computing them in turn); a failure is left for
    the pair that needs the value to raise. Leaving the ``with`` block stops it and waits for it: an
    interpreter that exits while ONNX Runtime runs on another thread aborts (before, a pair that raised
    ended `gpr reconstruct` with SIGABRT instead of its error). It stops when the pairs are registered, so
    the wait, after the fusion, is short."""

    def __init__(self, estimator: Estimator, images: list[np.ndarray], full: list[np.ndarray]):
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(estimator, images, full), daemon=True,
                                        name="gprcli-views")

    def __enter__(self) -> _ViewHelper:
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop at the next view (without waiting)."""
        self._done.set()

    def __exit__(self, *exc) -> None:
        self.stop()
        self._thread.join()

    def _run(self, estimator: Estimator, images: list[np.ndarray], full: list[np.ndarray]) -> None:
        try:
            for image in images:
                if self._done.is_set():
                    return
                estimator.view_maps(image)
            for image in full:
                if self._done.is_set():
                    return
                estimator.appearance.description(image)
        except Exception:  # noqa: BLE001 - raised again, where it matters, by the pair that needs the value
            return


class _PairsAhead:
    """Threads that register the next pairs of the order while the one before them registers, their
    results read in order (:meth:`result`). A pair's registration depends on its two views alone, so each
    result is the one the pair gets on its own; a pair started and then not needed (the results before it
    settled its views) is dropped. Without threads (``width`` 1) each pair registers when its result is
    read. Leaving the ``with`` block waits for the pairs still running (ONNX Runtime at the interpreter's
    exit aborts, :class:`_ViewHelper`)."""

    def __init__(self, register, width: int):
        self._register = register
        self._width = width
        self._pool = ThreadPoolExecutor(max_workers=width, thread_name_prefix="gprcli-pairs") if width > 1 else None
        self._started: dict[tuple[int, int], Future] = {}

    def __enter__(self) -> _PairsAhead:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
        if self._pool is not None:
            self._pool.shutdown(wait=True)

    def start(self, upcoming: Iterable[tuple[int, int]]) -> None:
        """Start the first ``width`` pairs of ``upcoming`` (the pairs still needed, in order) that are not
        started yet."""
        if self._pool is None:
            return
        for pair in itertools.islice(upcoming, self._width):
            if pair not in self._started:
                self._started[pair] = self._pool.submit(self._register, *pair)

    def result(self, pair: tuple[int, int]):
        """The pair's registration: its thread's, or made now if it was not started."""
        future = self._started.pop(pair, None)
        return self._register(*pair) if future is None else future.result()

    def stop(self) -> None:
        """Drop the pairs not started yet (those running finish)."""
        for future in self._started.values():
            future.cancel()
        self._started.clear()


def pair_order(features: list, estimator: Estimator, matched: dict | None = None) -> list[tuple[int, int]]:
    """Every pair (i < j) of the views, those whose SIFT features (one per view, as
    :func:`~gprcli.registration.sift.extract_features` gives them) match most often first; in index order
    where a view has no features. ``matched``, where given, receives each pair's matches, for its
    registration."""
    v = len(features)
    pairs = [(i, j) for i in range(v) for j in range(i + 1, v)]
    if any(f is None for f in features):
        return pairs
    from gprcli.registration.sift import match_features

    matched = {} if matched is None else matched
    for i, j in pairs:
        matched[(i, j)] = match_features(features[i], features[j], estimator.sift_config)
    return sorted(pairs, key=lambda p: -len(matched[p]))
