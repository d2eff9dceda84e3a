"""The user-facing chain: image files -> Prediction -> Layout per view -> Pose -> FloorPlan.

Each command's library function: :func:`register_files` (``gpr register``), :func:`reconstruct_files`
(``gpr reconstruct``), :func:`layout_file` (``gpr layout``). They decode the images, start loading the
network, measure what needs no network and chain the stages: :class:`~gprcli.estimate.Estimator` for a
pair, :func:`~gprcli.multiview.reconstruct` for many views, :func:`~gprcli.fusion.fuse` for the plan.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from gprcli.estimate import Estimator, PairEstimate
from gprcli.fusion import FloorPlan, fuse
from gprcli.geometry.pose import Pose
from gprcli.image import frozen, read_panorama, resize_panorama, same_image
from gprcli.layout import layout_from_boundaries
from gprcli.multiview import Reconstruction, reconstruct
from gprcli.registration import Registration

log = logging.getLogger(__name__)

FEATURE_SIZE = (1024, 512)  # (W, H) at most: SIFT matches and the wall directions are measured at this size


def feature_image(image: np.ndarray) -> np.ndarray:
    """A decoded panorama at ``FEATURE_SIZE``, or as it is if it is smaller (never enlarged: detail that is
    not there would only be interpolated)."""
    return resize_panorama(image, FEATURE_SIZE) if image.shape[1] > FEATURE_SIZE[0] else image


def read_feature_images(paths: list[str | os.PathLike]) -> list[np.ndarray]:
    """Every panorama as a :func:`feature_image`, each decoded image dropped once it is made (a 2048 x 1024
    panorama is 25 MB as floats, its feature image 6 MB); a bad file raises :class:`InputError` naming it
    before any work is done. Needs no network. A JPEG four or more times as wide as ``FEATURE_SIZE`` is
    decoded at a fraction of its size (:func:`~gprcli.image.read_panorama`'s ``needed_width``). The images
    are read-only (:func:`~gprcli.image.frozen`), so what is kept per view is found again without hashing
    them."""
    return [frozen(feature_image(read_panorama(p, needed_width=FEATURE_SIZE[0]))) for p in paths]


def network_inputs(full: list[np.ndarray], paths: list[str | os.PathLike], estimator: Estimator) -> list[np.ndarray]:
    """The panoramas at the network's input size, area-averaged from their :func:`feature_image` (waits for
    the network), with a warning for each two that are the same image. From a 2048-wide original, averaging
    2 x 2 twice is averaging 4 x 4 once: the input is the original's, to float32 rounding."""
    images = [frozen(resize_panorama(im, estimator.input_size)) for im in full]
    for i in range(len(images)):
        for j in range(i + 1, len(images)):
            if same_image(images[i], images[j]):
                log.warning("%s and %s are the same image", paths[i], paths[j])
    return images


def read_inputs(
    paths: list[str | os.PathLike], estimator: Estimator
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Every panorama at the network's size and as a :func:`feature_image` (:func:`read_feature_images`,
    :func:`network_inputs`)."""
    full = read_feature_images(paths)
    return network_inputs(full, paths, estimator), full


def measure_views(paths: list[str | os.PathLike], estimator: Estimator, sift: bool = True
                  ) -> tuple[list, list, list]:
    """Every panorama's :func:`feature_image`, its wall direction (:meth:`Estimator.wall_frame`) and, with
    ``sift`` and for the methods that match them, its SIFT features (:meth:`Estimator.view_features`, else
    None): the work that needs no network, two views at a time (decoding, OpenCV and most of numpy release
    the GIL), with the same results as one after another. A bad file raises :class:`InputError` naming it."""

    def measure(path):
        (full,) = read_feature_images([path])
        features = estimator.view_features(full) if sift and estimator.method != "gprnet" else None
        return full, estimator.wall_frame(full), features

    with ThreadPoolExecutor(max_workers=2) as pool:
        measured = list(pool.map(measure, paths))
    return [m[0] for m in measured], [m[1] for m in measured], [m[2] for m in measured]


class DecodedViews:
    """Panorama files decoded once: each path's network input and :func:`feature_image`
    (:func:`read_inputs`), kept for the last ``keep`` paths (``gpr eval`` meets a view in several pairs;
    7.5 MB a view at the shipped sizes). Threads may share one (:meth:`prepare` on another thread)."""

    def __init__(self, estimator: Estimator, keep: int = 16):
        self.estimator = estimator
        self.keep = keep
        self._views: collections.OrderedDict[str, tuple[np.ndarray, np.ndarray]] = collections.OrderedDict()
        self._lock = threading.Lock()

    def get(self, path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
        key = str(path)
        with self._lock:
            if key in self._views:
                self._views.move_to_end(key)
                return self._views[key]
        (image,), (full,) = read_inputs([path], self.estimator)
        with self._lock:
            if key in self._views:  # decoded on another thread meanwhile: one copy, known by its identity
                return self._views[key]
            self._views[key] = (image, full)
            while len(self._views) > self.keep:
                self._views.popitem(last=False)
        return image, full

    def prepare(self, path: str | os.PathLike) -> None:
        """Decode a view and compute what the estimator keeps of every view (its backbone map, wall
        direction and, for the methods that match them, SIFT features), for a later pair: ``gpr eval``
        prepares the next pair's views on a thread while it estimates the current pair."""
        image, full = self.get(path)
        self.estimator.view_maps(image)
        self.estimator.wall_frame(full)
        if self.estimator.method != "gprnet":
            self.estimator.view_features(full)


def register_files(
    path_a: str | os.PathLike, path_b: str | os.PathLike, estimator: Estimator
) -> PairEstimate:
    """Register panorama B to panorama A (files); the same image twice fails with a reason.

    The network loads on a thread while the images are decoded and their wall directions computed; the
    SIFT features (for the methods that match them) are computed on a thread while the network's part
    runs: the same result as :meth:`Estimator.estimate` on :func:`read_inputs`, sooner from a cold start
    (``python bench/cold.py``).
    """
    estimator.load_in_background()
    paths = [path_a, path_b]
    full, frames, _ = measure_views(paths, estimator, sift=False)
    with ThreadPoolExecutor(max_workers=1) as pool:
        features = None
        if estimator.method != "gprnet":
            features = pool.submit(lambda: tuple(estimator.view_features(f) for f in full))
        image_a, image_b = network_inputs(full, paths, estimator)
        estimate = estimator.estimate(image_a, image_b, *full, frames=tuple(frames), features=features)
    if same_image(image_a, image_b):
        reason = "the two panoramas are the same image: nothing to register"
        return dataclasses.replace(estimate, registration=Registration.failed(reason, estimator.method))
    return estimate


def reconstruct_files(
    paths: list[str | os.PathLike],
    estimator: Estimator,
    camera_height_m: float | None = None,
    progress=None,
    partial: bool = False,
    pairs: str = "ranked",
) -> Reconstruction:
    """:func:`reconstruct` on image files, named by their file names; the network loads while the images are
    decoded and their wall directions measured (as in :func:`register_files`)."""
    estimator.load_in_background()
    # SIFT after the decoding, in reconstruct, one view at a time (two at once gave no faster run and 90 MB
    # more memory). Decoding and the wall directions two at a time: `gpr reconstruct` of the shared sample's
    # six views, alternated, 10.05 / 9.74 / 9.63 s against 10.28 / 10.15 / 9.77 s one view at a time, the
    # same room JSON; peak RSS (/usr/bin/time) 797 against 769 MB.
    full, frames, _ = measure_views(paths, estimator, sift=False)
    images = network_inputs(full, paths, estimator)
    names = [Path(p).name for p in paths]
    return reconstruct(images, estimator, names, camera_height_m, full, progress, frames, partial, pairs)


def layout_file(
    path: str | os.PathLike, estimator: Estimator, camera_height_m: float | None = None
) -> FloorPlan:
    """One view's room: the network sees the panorama as both views of a pair; view A's boundaries are used."""
    estimator.load_in_background()
    (full,) = read_feature_images([path])
    frame = estimator.wall_frame(full) if estimator.layout_config.uses_wall_direction else None
    (image,) = network_inputs([full], [path], estimator)
    prediction = estimator.refined(estimator.predict(image, image), full, full)
    layout = layout_from_boundaries(
        prediction.ceiling_v[0], prediction.floor_v[0], prediction.u, estimator.layout_config,
        None if frame is None else frame.plan_direction,
    )
    return fuse([layout], [Pose.identity()], [Path(path).name], camera_height_m)
