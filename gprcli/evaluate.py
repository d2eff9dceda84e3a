"""`gpr eval`: score a registration method on ZInD-format pairs with the metrics of DESIGN section 4.

Every method goes through the same layout, registration and fusion code; ``oracle`` feeds the ground-truth
per-column targets through it, which measures the ceiling of the chain.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import logging
import math
import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from shapely.ops import unary_union

from gprcli.atomic import atomic_path, write_text
from gprcli.data.targets import layout_depth_map, pair_targets
from gprcli.data.zind import Pair
from gprcli.errors import GprError, InputError
from gprcli.estimate import DEFAULT_METHOD, Estimator, PairEstimate, estimate_from_prediction
from gprcli.fusion import fuse
from gprcli.geometry.polygon import from_shapely, largest_polygon, to_shapely
from gprcli.geometry.pose import Pose
from gprcli.layout import LayoutConfig
from gprcli.metrics import (
    PairResult,
    delta1,
    iou2d,
    iou3d,
    rotation_error_deg,
    translation_error,
    translation_error_deg,
)
from gprcli.pipeline import DecodedViews
from gprcli.registration import RansacConfig
from gprcli.registration.verifier import VerifierConfig

log = logging.getLogger(__name__)

EVAL_METHODS = ("gprnet", "sift", "auto", "oracle")
DEPTH_MAP_WIDTH = 512


def joint_visible_layout(pair: Pair) -> np.ndarray:
    """GT of the two-view protocol: the union of both panoramas' ``layout_visible`` in A's frame."""
    union = unary_union([to_shapely(pair.a.layout_visible), to_shapely(pair.a_from_b.apply(pair.b.layout_visible))])
    return from_shapely(largest_polygon(union))


def score_pair(pair: Pair, estimate: PairEstimate, seconds: float) -> PairResult:
    """Per-pair metrics of one estimate against the pair's ground truth."""
    reg = estimate.registration
    if not reg.ok:
        return PairResult(key=pair.key, failed=True, seconds=seconds, reason=reg.reason,
                          same_partial_room=pair.same_partial_room)
    gt = pair.a_from_b
    pred = reg.a_from_b
    scale_known = reg.extra.get("translation_scale_known", True)
    t_err = translation_error(pred, gt) if scale_known else None
    metres = pair.a.meters_per_unit
    plan = fuse([estimate.layout_a, estimate.layout_b], [Pose.identity(), pred])
    gt_height = pair.a.ceiling_height
    visible = joint_visible_layout(pair)
    complete = pair.a.layout_complete
    try:
        d_pred = layout_depth_map(plan.polygon, plan.height, DEPTH_MAP_WIDTH)
        d_gt = layout_depth_map(visible, gt_height, DEPTH_MAP_WIDTH)
        d1 = delta1(d_pred, d_gt)
    except GprError as err:
        log.warning("%s: no delta_1 (%s)", pair.key, err)
        d1 = None
    return PairResult(
        key=pair.key,
        rot_err_deg=rotation_error_deg(pred, gt),
        trans_err_deg=translation_error_deg(pred, gt),
        trans_err=t_err,
        trans_err_m=t_err * metres if (t_err is not None and metres is not None) else None,
        iou2d_visible=iou2d(plan.polygon, visible),
        iou3d_visible=iou3d(plan.polygon, plan.height, visible, gt_height),
        delta1=d1,
        iou2d_complete=iou2d(plan.polygon, complete),
        iou3d_complete=iou3d(plan.polygon, plan.height, complete, gt_height),
        seconds=seconds,
        confidence=float(reg.confidence),
        same_partial_room=pair.same_partial_room,
    )


def evaluate(
    pairs: list[Pair],
    method: str = DEFAULT_METHOD,
    weights: str | os.PathLike | None = None,
    columns: int = 256,
    layout_config: LayoutConfig = LayoutConfig(),
    ransac_config: RansacConfig = RansacConfig(),
    progress: Callable[[int], None] | None = None,
    estimator: Estimator | None = None,
    refine: bool = True,
    verifier_config: VerifierConfig = VerifierConfig(),
    runtime: str = "auto",
    on_result: Callable[[PairResult], None] | None = None,
) -> list[PairResult]:
    """Run ``method`` on every pair and score it.

    Args:
        pairs: ZInD pairs (images are needed except for ``oracle``).
        method: "gprnet", "sift", "auto" (:data:`~gprcli.estimate.DEFAULT_METHOD`) or "oracle".
        columns: columns of the oracle's GT targets (the network has its own).
        progress: optional callable(advance) called once per pair.
        estimator: reuse an already loaded estimator (e.g. a model being trained).
        refine: the estimator's image refinement (:class:`~gprcli.estimate.Estimator`); ignored
            with ``estimator``.
        verifier_config: the verifier's settings (``auto``, ``sift``), its ``min_confidence`` above all;
            ignored with ``estimator``.
        runtime: where the networks run (:mod:`gprcli.runtime`); ignored with ``estimator``.
        on_result: optional callable(result) called with each pair's result as soon as it is scored
            (:class:`CsvLog.add`: nothing finished is lost if the run stops).
    Returns:
        One :class:`PairResult` per pair; a pair whose estimate raised a domain error counts as failed
        with the error as its reason.
    """
    if method not in EVAL_METHODS:
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(EVAL_METHODS)}")
    if method != "oracle":
        if estimator is None:
            estimator = Estimator(method, weights, layout_config, ransac_config, refine=refine,
                                  verifier_config=verifier_config, runtime=runtime)
        estimator.network  # noqa: B018 - load the weights now: a missing file is one error, not one per pair
    decoded = DecodedViews(estimator) if estimator is not None else None
    results = []
    with ThreadPoolExecutor(max_workers=1) as ahead:  # the next pair's views, while this pair is estimated
        prepared = ahead.submit(_prepare, decoded, pairs[0]) if decoded is not None and pairs else None
        for n, pair in enumerate(pairs):
            start = time.perf_counter()
            if prepared is not None:
                prepared.result()
                prepared = ahead.submit(_prepare, decoded, pairs[n + 1]) if n + 1 < len(pairs) else None
            try:
                if method == "oracle":
                    # Exact point-to-point correspondences fix the pose even where they all lie on one wall,
                    # and two of them suffice.
                    exact = dataclasses.replace(ransac_config, min_spread=0.0, min_inliers=2)
                    estimate = estimate_from_prediction(pair_targets(pair, columns), layout_config, exact, "oracle")
                else:
                    if pair.a.image_path is None or pair.b.image_path is None:
                        raise InputError(f"{pair.key}: images missing")
                    (image_a, full_a), (image_b, full_b) = (decoded.get(p) for p in (pair.a.image_path,
                                                                                     pair.b.image_path))
                    estimate = estimator.estimate(image_a, image_b, full_a, full_b)
                seconds = time.perf_counter() - start
                results.append(score_pair(pair, estimate, seconds))
            except GprError as err:
                log.warning("%s: %s", pair.key, err)
                results.append(PairResult(key=pair.key, failed=True, seconds=time.perf_counter() - start, reason=str(err),
                                          same_partial_room=pair.same_partial_room))
            if on_result is not None:
                on_result(results[-1])
            if progress is not None:
                progress(1)
    return results


def _prepare(decoded: DecodedViews, pair: Pair) -> None:
    """Both views of a pair decoded and measured (:meth:`DecodedViews.prepare`); a bad view is left for the
    pair's own turn to report."""
    for path in (pair.a.image_path, pair.b.image_path):
        if path is not None:
            try:
                decoded.prepare(path)
            except GprError:
                return


CSV_FIELDS = tuple(f.name for f in dataclasses.fields(PairResult))


def _csv_row(result: PairResult) -> dict:
    return {k: ("" if v is None else v) for k, v in dataclasses.asdict(result).items()}


def write_csv(results: list[PairResult], path: str | os.PathLike) -> None:
    """Per-pair results as CSV (one row per pair, the PairResult fields as columns), written at once."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_FIELDS)
    writer.writeheader()
    for r in results:
        writer.writerow(_csv_row(r))
    write_text(path, buf.getvalue())


def _parse(name: str, text: str):
    """One CSV cell back to its PairResult field's value (:func:`write_csv` writes None as an empty cell)."""
    if name in ("key", "reason"):
        return text if name == "key" or text else None
    if name in ("failed", "same_partial_room"):
        if text == "" and name == "same_partial_room":
            return None
        if text not in ("True", "False"):
            raise ValueError(f"{name} must be True or False, got {text!r}")
        return text == "True"
    return None if text == "" else float(text)


def read_csv(path: str | os.PathLike) -> list[PairResult]:
    """The per-pair results of a :func:`write_csv` or :class:`CsvLog` file, as they were written.

    Raises:
        InputError: the file is not such a CSV (other columns, a cell that does not parse).
    """
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != CSV_FIELDS:
            raise InputError(f"{path}: not a gpr eval CSV (columns {', '.join(reader.fieldnames or [])}; "
                             f"expected {', '.join(CSV_FIELDS)})")
        try:
            return [PairResult(**{k: _parse(k, row[k]) for k in CSV_FIELDS}) for row in reader]
        except (TypeError, ValueError) as err:
            raise InputError(f"{path}: line {reader.line_num}: {err}") from err


class CsvLog:
    """Per-pair results written to a CSV file as each pair is scored, so that a run that crashes or is
    interrupted keeps every pair it finished (``gpr eval --csv``, and ``--resume`` to go on from them).

    Opening writes the header and the ``kept`` results (a resumed run's earlier pairs); :meth:`add` appends
    one row and flushes it to the disk. The finished file is what :func:`write_csv` writes of the same
    results. A context manager: leaving it closes the file."""

    def __init__(self, path: str | os.PathLike, kept: list[PairResult] = ()):
        self.path = Path(path)
        self.count = 0
        # The header and the kept rows go to a new file that then takes the path's place (atomic_path), so
        # that the old file is never left cut short; the rows after them are appended to it there.
        with atomic_path(self.path) as tmp:
            self._file = open(tmp, "w", newline="", encoding="utf-8")  # noqa: SIM115 - closed by close()
            try:
                self._writer = csv.DictWriter(self._file, fieldnames=CSV_FIELDS)
                self._writer.writeheader()
                for result in kept:
                    self._writer.writerow(_csv_row(result))
                    self.count += 1
                self._sync()
            except BaseException:
                self._file.close()
                raise

    def add(self, result: PairResult) -> None:
        self._writer.writerow(_csv_row(result))
        self.count += 1
        self._sync()

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> CsvLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def json_safe(summary: dict) -> dict:
    """NaN -> None so the report is strict JSON."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in summary.items()}
