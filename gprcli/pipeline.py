"""The user-facing chain: images -> Prediction -> Layout per view -> Pose -> FloorPlan.

Methods that register a pair:
- ``gprnet``: the network predicts boundaries, correspondence and covisibility; its boundaries are
  moved onto the images' edges (:func:`gprcli.boundary.refine_boundaries`); RANSAC gives the pose, which is
  then refined with the images (:func:`refine_with_images`): the rotation snapped to the views' wall
  directions, the translation's direction from SIFT matches. ``refine=False`` turns off both refinements.
- ``auto`` (the CLI's default): the verifier (:mod:`gprcli.registration.verifier`). The rotation
  hypotheses are the four multiples of 90 deg on the views' wall directions plus the network's and SIFT's
  own rotations; each gets its translation from SIFT bearings (with the length from the layouts) and from
  the network's correspondences; the SIFT matches that fit each pose and the layouts' agreement choose,
  and the margin over the runner-up is the confidence. A pair the evidence does not decide fails.
- ``sift``: the same verifier on image evidence alone (wall directions and SIFT bearings); the network
  only gives the layouts, whose fit gives the translation's length.
- ``oracle`` (evaluation only): ground-truth per-column targets fed through the same code as a model's.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import threading
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gprcli.errors import InputError
from gprcli.fusion import FloorPlan, fuse
from gprcli.geometry.pose import Pose
from gprcli.image import read_panorama, resize_panorama
from gprcli.layout import Layout, LayoutConfig, layout_from_boundaries
from gprcli.registration import RansacConfig, Registration, register_prediction
from gprcli.registration.appearance import AppearanceCue
from gprcli.registration.verifier import VerifierConfig
from gprcli.types import Prediction

if TYPE_CHECKING:
    from gprcli.manhattan import ManhattanFrame
    from gprcli.sift import Matches

log = logging.getLogger(__name__)

WEIGHTS_DIR = Path(__file__).parent / "weights"
DEFAULT_WEIGHTS = WEIGHTS_DIR / "gprnet-lite0.safetensors"
METHODS = ("gprnet", "sift", "auto")
FEATURE_SIZE = (1024, 512)  # (W, H) at most: SIFT matches and the wall directions are measured at this size
# Narrower images are not refined: their wall directions are too coarse to snap to (4 deg off on a
# 256-wide pair), and a 1-pixel edge there is 4 pixels of the 1024-wide images the refinement was tuned on.
REFINE_MIN_WIDTH = 512


def _refine_sift():
    from gprcli.sift import SiftConfig

    # The network's direction refinement (DirectionConfig) was tuned with OpenCV's contrast threshold and
    # Lowe's 0.8; the verifier's whole-circle search takes the denser, looser default.
    return SiftConfig(ratio=0.8, contrast_threshold=0.04)


@dataclass(frozen=True)
class PairEstimate:
    """Everything estimated for one pair: both layouts, the per-column prediction and the registration."""

    layout_a: Layout
    layout_b: Layout
    prediction: Prediction
    registration: Registration


def layouts_from_prediction(
    prediction: Prediction, config: LayoutConfig = LayoutConfig(), frames: tuple | None = None
) -> tuple[Layout, Layout]:
    """Both views' layouts from a pair's per-column boundaries; ``frames`` (two
    :class:`~gprcli.manhattan.ManhattanFrame`) give a Manhattan layout its wall direction."""
    return tuple(
        layout_from_boundaries(prediction.ceiling_v[k], prediction.floor_v[k], prediction.u, config,
                               None if frames is None else frames[k].plan_direction)
        for k in (0, 1)
    )


def estimate_from_prediction(
    prediction: Prediction,
    layout_config: LayoutConfig = LayoutConfig(),
    ransac_config: RansacConfig = RansacConfig(),
    method: str = "gprnet",
    frames: tuple | None = None,
) -> PairEstimate:
    """Layouts and registration from a per-column prediction (a network's, or ground truth's)."""
    layout_a, layout_b = layouts_from_prediction(prediction, layout_config, frames)
    registration = register_prediction(layout_a, layout_b, prediction, ransac_config, method)
    return PairEstimate(layout_a, layout_b, prediction, registration)


def estimate_refined(
    raw: Prediction,
    refined: Prediction,
    layout_config: LayoutConfig = LayoutConfig(),
    ransac_config: RansacConfig = RansacConfig(),
    frames: tuple | None = None,
) -> PairEstimate:
    """:func:`estimate_from_prediction` of the network's prediction with refined boundaries, or of its
    own (``raw``) where only those register: the refined floors can leave the agreeing correspondences on one
    wall where the network's spread (1 of 100 validation pairs), and the refinement should never turn a
    registered pair into a failure."""
    estimate = estimate_from_prediction(refined, layout_config, ransac_config, "gprnet", frames)
    if estimate.registration.ok or refined is raw:
        return estimate
    fallback = estimate_from_prediction(raw, layout_config, ransac_config, "gprnet", frames)
    if not fallback.registration.ok:
        return estimate
    log.info("registered with the network's own boundaries (refined ones: %s)", estimate.registration.reason)
    return fallback


def verifier_proposals(
    network: Registration, sift: Registration, method: str = "auto"
) -> tuple[dict[str, float], tuple[float, float] | None]:
    """The rotations other methods propose to the verifier, and the network's vote (rotation, confidence):
    SIFT's free upright RANSAC, and for ``auto`` the network's RANSAC pose (before its refinement)."""
    proposals = {"sift": sift.a_from_b.rotation_deg} if sift.ok else {}
    if method != "auto" or not network.ok:
        return proposals, None
    pose = network.extra.get("ransac_pose", network.a_from_b)
    proposals["gprnet"] = pose.rotation_deg
    return proposals, (pose.rotation_deg, network.confidence)


def refine_with_images(
    network: PairEstimate,
    frames: tuple[ManhattanFrame, ManhattanFrame],
    full_a: np.ndarray,
    full_b: np.ndarray,
    config: RansacConfig = RansacConfig(),
    matches: Matches | None = None,
) -> tuple[Registration, Matches | None]:
    """The network's registration refined with image evidence the network does not use precisely.

    1. The rotation is snapped to the two views' wall directions and the translation refit to the
       layouts (:func:`gprcli.manhattan.snap_registration`).
    2. If it was snapped, the translation's direction is re-estimated from SIFT matches with the rotation
       held (:func:`gprcli.sift.direction_given_rotation`), its length kept. ``extra["sift_direction"]``
       records the inliers and the change.

    ``matches``: the pair's SIFT matches if already computed. Returns the registration and the SIFT matches
    (None if step 2 did not run and none were given), which the ``sift`` and ``auto`` methods reuse.
    """
    from gprcli.manhattan import snap_registration
    from gprcli.sift import direction_given_rotation, match_panoramas

    reg = snap_registration(network.registration, *frames, network.layout_a, network.layout_b,
                            network.prediction, config)
    if not reg.ok or not reg.extra["manhattan"]["snapped"]:
        return reg, matches
    if matches is None:
        matches = match_panoramas(full_a, full_b, _refine_sift())
    pose = reg.a_from_b
    prior = math.degrees(math.atan2(pose.t[0], pose.t[1]))
    phi, inliers = direction_given_rotation(pose.rotation_deg, prior, matches)
    info = {"inliers": inliers, "matches": len(matches), "change_deg": None}
    if phi is not None:
        length = float(np.linalg.norm(pose.t))
        pose = Pose(pose.rotation_deg, (length * math.sin(math.radians(phi)), length * math.cos(math.radians(phi))))
        info["change_deg"] = (phi - prior + 180.0) % 360.0 - 180.0
    return dataclasses.replace(reg, a_from_b=pose, extra={**reg.extra, "sift_direction": info}), matches


class Estimator:
    """Registers pairs of panorama images with one method; loads the network once, lazily.

    Args:
        method: "gprnet", "sift" or "auto".
        weights: checkpoint file; default the weights shipped in the package.
        layout_config, ransac_config: post-processing settings.
        model: an already built network to use instead of loading ``weights``.
        refine: refine the network's boundaries and pose with the images (:meth:`refined`,
            :func:`refine_with_images`).
    """

    def __init__(
        self,
        method: str = "gprnet",
        weights: str | os.PathLike | None = None,
        layout_config: LayoutConfig = LayoutConfig(),
        ransac_config: RansacConfig = RansacConfig(),
        model=None,
        refine: bool = True,
        verifier_config: VerifierConfig = VerifierConfig(),
    ):
        if method not in METHODS:
            raise InputError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
        self.method = method
        self.weights = Path(weights) if weights is not None else DEFAULT_WEIGHTS
        self.layout_config = layout_config
        self.ransac_config = ransac_config
        self.refine = refine
        self.verifier_config = verifier_config
        self.appearance = AppearanceCue(verifier_config.appearance)
        self._loader: threading.Thread | None = None
        if model is not None:
            self.__dict__["model"] = model  # an in-memory network (e.g. during training)

    def load_in_background(self) -> None:
        """Start loading the network (importing torch, reading the weights: over a second of a cold run) on
        a thread, so that it overlaps the work that needs no network (decoding the images, the wall
        directions, SIFT). :attr:`model` waits for it; a failure there is raised again, on the caller's
        thread, by the next use of :attr:`model`."""
        if "model" in self.__dict__ or self._loader is not None:
            return

        def load() -> None:
            try:
                self.model  # noqa: B018
            except Exception:  # noqa: BLE001 - raised again where the model is used
                pass

        self._loader = threading.Thread(target=load, name="gprcli-model-load", daemon=True)
        self._loader.start()

    @cached_property
    def model(self):
        loader = self._loader
        if loader is not None and loader is not threading.current_thread():
            loader.join()
            if "model" in self.__dict__:
                return self.__dict__["model"]
        from gprcli.model.checkpoint import load_checkpoint

        if not self.weights.exists():
            raise InputError(
                f"{self.weights}: no such weights file"
                + (
                    " (the package ships none yet: train with `gpr train` and pass --weights)"
                    if self.weights == DEFAULT_WEIGHTS
                    else ""
                )
            )
        model, config, _ = load_checkpoint(self.weights)
        return model

    @property
    def input_size(self) -> tuple[int, int]:
        config = self.model.config
        return config.image_width, config.image_height

    def read(self, path: str | os.PathLike) -> np.ndarray:
        """A panorama at the network's input size."""
        return read_panorama(path, self.input_size)

    def predict(self, image_a: np.ndarray, image_b: np.ndarray) -> Prediction:
        from gprcli.model.gprnet import predict

        return predict(self.model, image_a, image_b)

    def refined(self, prediction: Prediction, full_a: np.ndarray, full_b: np.ndarray) -> Prediction:
        """The prediction with its boundaries refined on ``full_a``/``full_b`` when refining and both
        are at least ``REFINE_MIN_WIDTH`` wide (:func:`gprcli.boundary.refine_boundaries`); else as it is."""
        if not self.refine or min(full_a.shape[1], full_b.shape[1]) < REFINE_MIN_WIDTH:
            return prediction
        from gprcli.boundary import refine_boundaries

        return refine_boundaries(prediction, full_a, full_b)

    @property
    def sift_config(self):
        """The SIFT settings of this method's matches."""
        from gprcli.sift import SiftConfig

        return _refine_sift() if self.method == "gprnet" else SiftConfig()

    def wall_frame(self, full: np.ndarray) -> ManhattanFrame | None:
        """A view's wall direction for the refinement; None when it is off or the image is too small."""
        if not self.refine or full.shape[1] < REFINE_MIN_WIDTH:
            return None
        from gprcli.manhattan import manhattan_frame

        return manhattan_frame(full)

    def estimate(self, image_a: np.ndarray, image_b: np.ndarray, full_a=None, full_b=None,
                 frames: tuple | None = None, features: tuple | None = None) -> PairEstimate:
        """Register B to A: ``image_a``/``image_b`` at the network's input size, ``full_a``/``full_b`` at
        up to ``FEATURE_SIZE`` (:func:`feature_image`; default: the same images) for SIFT and the wall
        directions; ``frames``: the views' :meth:`wall_frame` and ``features`` their
        :func:`~gprcli.sift.extract_features`, if already computed."""
        full_a = image_a if full_a is None else full_a
        full_b = image_b if full_b is None else full_b
        if frames is None:
            frames = (self.wall_frame(full_a), self.wall_frame(full_b))
        wall_frames = frames
        if any(f is None for f in frames):
            frames = None
        raw = self.predict(image_a, image_b)
        network = estimate_refined(raw, self.refined(raw, full_a, full_b), self.layout_config,
                                   self.ransac_config, frames)
        prediction = network.prediction
        matches = None
        if features is not None:
            from gprcli.sift import match_features

            matches = match_features(*features, self.sift_config)
        if self.method == "gprnet":
            if frames is not None and network.registration.ok:
                registration, _ = refine_with_images(network, frames, full_a, full_b, self.ransac_config, matches)
                network = dataclasses.replace(network, registration=registration)
            return network
        from gprcli.registration.verifier import verify
        from gprcli.sift import match_panoramas, register_sift

        if matches is None:
            matches = match_panoramas(full_a, full_b)
        layout_a, layout_b = network.layout_a, network.layout_b
        sift = register_sift(full_a, full_b, depth_a=layout_a.depth, depth_b=layout_b.depth, u_grid=prediction.u,
                             seed=self.ransac_config.seed, matches=matches)
        proposals, vote = verifier_proposals(network.registration, sift, self.method)
        config = self.verifier_config
        if self.method == "sift":  # images only: the network gives the layouts (the length), not the pose
            config = dataclasses.replace(config, agreement_weight=0.0, consistent_agreement_weight=0.0,
                                         network_translation=False)
        registration = verify(layout_a, layout_b, prediction, wall_frames, matches, proposals, config,
                              self.ransac_config, self.method, vote,
                              lambda: self.appearance.similarity(full_a, full_b))
        return PairEstimate(layout_a, layout_b, prediction, registration)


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
) -> Reconstruction:
    """Register every view to the first and fuse.

    Every pair of views is registered; the poses are chained along the most confident registrations
    (a maximum spanning tree grown from view 0, Prim's algorithm), so a view that does not see view 0
    well can still join through another. Each view's layout is the median of its boundaries over all
    the pairs it is in.

    Args:
        images: V >= 2 panoramas at the network's input size.
        estimator: the registration method.
        progress: optional callable(advance) called once per pair.
        frames: each view's :meth:`Estimator.wall_frame` of its full image, if already measured.
        partial: where some views cannot be registered, fuse those that are (view 0 and at least one
            other) instead of giving no plan.
    """
    v = len(images)
    if v < 2:
        raise InputError("reconstruction needs at least two panoramas")
    full = full_images if full_images is not None else images
    # Each view's wall direction and, when there are several pairs to match, SIFT features, computed once.
    if frames is None:
        frames = [estimator.wall_frame(f) for f in full]
    features = [None] * v
    if v > 2 and (estimator.method != "gprnet" or all(f is not None for f in frames)):
        from gprcli.sift import extract_features

        features = [extract_features(f, estimator.sift_config) for f in full]
    estimates: dict[tuple[int, int], PairEstimate] = {}
    for i in range(v):
        for j in range(i + 1, v):
            pair_features = None if features[i] is None else (features[i], features[j])
            estimate = estimator.estimate(images[i], images[j], full[i], full[j], (frames[i], frames[j]),
                                          pair_features)
            if _same_image(images[i], images[j]):  # a duplicate says nothing about where it was taken
                failed = Registration.failed("the same image twice", estimator.method)
                estimate = dataclasses.replace(estimate, registration=failed)
            estimates[(i, j)] = estimate
            if progress is not None:
                progress(1)

    # Per-view layouts: median boundaries over the pairs.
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


def feature_image(image: np.ndarray) -> np.ndarray:
    """A decoded panorama at ``FEATURE_SIZE``, or as it is if it is smaller (never enlarged: detail that is
    not there would only be interpolated)."""
    return resize_panorama(image, FEATURE_SIZE) if image.shape[1] > FEATURE_SIZE[0] else image


def _same_image(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and np.array_equal(a, b)


def read_originals(paths: list[str | os.PathLike]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Every panorama as decoded and as a :func:`feature_image`; a bad file raises :class:`InputError` naming
    it before any work is done. Needs no network."""
    originals = [read_panorama(p) for p in paths]
    return originals, [feature_image(im) for im in originals]


def network_inputs(originals: list[np.ndarray], paths: list[str | os.PathLike], estimator: Estimator) -> list[np.ndarray]:
    """The decoded panoramas at the network's input size (waits for the network), with a warning for each
    two that are the same image."""
    images = [resize_panorama(im, estimator.input_size) for im in originals]
    for i in range(len(images)):
        for j in range(i + 1, len(images)):
            if _same_image(images[i], images[j]):
                log.warning("%s and %s are the same image", paths[i], paths[j])
    return images


def read_inputs(
    paths: list[str | os.PathLike], estimator: Estimator
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Every panorama at the network's size and as a :func:`feature_image` (:func:`read_originals`,
    :func:`network_inputs`)."""
    originals, full = read_originals(paths)
    return network_inputs(originals, paths, estimator), full


def register_files(
    path_a: str | os.PathLike, path_b: str | os.PathLike, estimator: Estimator
) -> PairEstimate:
    """Register panorama B to panorama A (files); the same image twice fails with a reason.

    The network loads on a thread while the images are decoded and their wall directions (and, for the
    methods that match them, SIFT features) computed: the same result as :meth:`Estimator.estimate` on
    :func:`read_inputs`, sooner from a cold start (``python bench/pipeline.py``).
    """
    estimator.load_in_background()
    paths = [path_a, path_b]
    originals, full = read_originals(paths)
    frames = (estimator.wall_frame(full[0]), estimator.wall_frame(full[1]))
    features = None
    if estimator.method != "gprnet":
        from gprcli.sift import extract_features

        features = (extract_features(full[0], estimator.sift_config), extract_features(full[1], estimator.sift_config))
    image_a, image_b = network_inputs(originals, paths, estimator)
    estimate = estimator.estimate(image_a, image_b, *full, frames=frames, features=features)
    if _same_image(image_a, image_b):
        reason = "the two panoramas are the same image: nothing to register"
        return dataclasses.replace(estimate, registration=Registration.failed(reason, estimator.method))
    return estimate


def reconstruct_files(
    paths: list[str | os.PathLike],
    estimator: Estimator,
    camera_height_m: float | None = None,
    progress=None,
    partial: bool = False,
) -> Reconstruction:
    """:func:`reconstruct` on image files, named by their file names; the network loads while the images are
    decoded and their wall directions measured (as in :func:`register_files`)."""
    estimator.load_in_background()
    originals, full = read_originals(paths)
    frames = [estimator.wall_frame(f) for f in full]
    images = network_inputs(originals, paths, estimator)
    names = [Path(p).name for p in paths]
    return reconstruct(images, estimator, names, camera_height_m, full, progress, frames, partial)


def layout_file(
    path: str | os.PathLike, estimator: Estimator, camera_height_m: float | None = None
) -> FloorPlan:
    """One view's room: the network sees the panorama as both views of a pair; view A's boundaries are used."""
    estimator.load_in_background()
    (original,), (full,) = read_originals([path])
    frame = estimator.wall_frame(full) if estimator.layout_config.uses_wall_direction else None
    (image,) = network_inputs([original], [path], estimator)
    prediction = estimator.refined(estimator.predict(image, image), full, full)
    layout = layout_from_boundaries(
        prediction.ceiling_v[0], prediction.floor_v[0], prediction.u, estimator.layout_config,
        None if frame is None else frame.plan_direction,
    )
    return fuse([layout], [Pose.identity()], [Path(path).name], camera_height_m)
