"""One pair of panoramas -> both views' layouts and the registration of B to A (:class:`PairEstimate`).

The :class:`Estimator` holds a method and its network. Methods that register a pair:
- ``gprnet``: the network predicts boundaries, correspondence and covisibility; its boundaries are
  moved onto the images' edges (:func:`gprcli.layout.boundary.refine_boundaries`); RANSAC gives the pose,
  which is then refined with the images (:func:`refine_with_images`): the rotation snapped to the views'
  wall directions, the translation's direction from SIFT matches. ``refine=False`` turns off both refinements.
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
from concurrent.futures import Future
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gprcli.errors import InputError
from gprcli.geometry.pose import Pose
from gprcli.image import PerImage, read_panorama
from gprcli.layout import Layout, LayoutConfig, layout_from_boundaries
from gprcli.layout.openings import through_openings
from gprcli.registration import RansacConfig, Registration, register_prediction
from gprcli.registration.appearance import AppearanceCue
from gprcli.registration.verifier import VerifierConfig
from gprcli.types import Prediction

if TYPE_CHECKING:
    from gprcli.layout.manhattan import ManhattanFrame
    from gprcli.registration.sift import Matches, SiftConfig

log = logging.getLogger(__name__)

WEIGHTS_DIR = Path(__file__).parent / "weights"
DEFAULT_WEIGHTS = WEIGHTS_DIR / "gprnet-lite0.safetensors"
METHODS = ("gprnet", "sift", "auto")
# The method of `gpr register`, `gpr reconstruct` and `gpr eval`, and of an Estimator or evaluate() not told
# otherwise: the verifier over the wall directions, SIFT and the network (the README's figures).
DEFAULT_METHOD = "auto"
# Narrower images are not refined: their wall directions are too coarse to snap to (4 deg off on a
# 256-wide pair), and a 1-pixel edge there is 4 pixels of the 1024-wide images the refinement was tuned on.
REFINE_MIN_WIDTH = 512
# Views whose backbone maps, wall directions and SIFT features an Estimator keeps (about 0.55 MB a view at
# the shipped sizes: a 160 KB map, some 700 features).
KEEP_VIEWS = 64


def _refine_sift():
    from gprcli.registration.sift import SiftConfig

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
    :class:`~gprcli.layout.manhattan.ManhattanFrame`) give a Manhattan layout its wall direction."""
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
       layouts (:func:`gprcli.registration.snap.snap_registration`).
    2. If it was snapped, the translation's direction is re-estimated from SIFT matches with the rotation
       held (:func:`gprcli.registration.sift.direction_given_rotation`), its length kept.
       ``extra["sift_direction"]`` records the inliers and the change.

    ``matches``: the pair's SIFT matches if already computed. Returns the registration and the SIFT matches
    (None if step 2 did not run and none were given), which the ``sift`` and ``auto`` methods reuse.
    """
    from gprcli.registration.sift import direction_given_rotation, match_panoramas
    from gprcli.registration.snap import snap_registration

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
        method: "gprnet", "sift" or "auto" (:data:`DEFAULT_METHOD`, as on the command line).
        weights: checkpoint file; default the weights shipped in the package.
        layout_config, ransac_config: post-processing settings.
        model: an already built network to use instead of loading ``weights``.
        refine: refine the network's boundaries and pose with the images (:meth:`refined`,
            :func:`refine_with_images`).
        runtime: where the networks run (:mod:`gprcli.runtime`): "auto" (ONNX Runtime where installed
            and the weights are exported, else torch), "onnx" or "torch". With a ``model``, torch.
    """

    def __init__(
        self,
        method: str = DEFAULT_METHOD,
        weights: str | os.PathLike | None = None,
        layout_config: LayoutConfig = LayoutConfig(),
        ransac_config: RansacConfig = RansacConfig(),
        model=None,
        refine: bool = True,
        verifier_config: VerifierConfig = VerifierConfig(),
        runtime: str = "auto",
    ):
        from gprcli.runtime import RUNTIMES

        if runtime not in RUNTIMES:
            raise InputError(f"unknown runtime {runtime!r}; choose one of {', '.join(RUNTIMES)}")
        if method not in METHODS:
            raise InputError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
        self.method = method
        self.weights = Path(weights) if weights is not None else DEFAULT_WEIGHTS
        self.layout_config = layout_config
        self.ransac_config = ransac_config
        self.refine = refine
        self.verifier_config = verifier_config
        # An in-memory network (training's validation) runs on torch, and so does everything else then:
        # no ONNX Runtime threads in a torchrun process.
        self.runtime = "torch" if model is not None else runtime
        self.appearance = AppearanceCue(verifier_config.appearance, runtime=self.runtime)
        self._loader: threading.Thread | None = None
        self._maps = PerImage(KEEP_VIEWS)
        self._frames = PerImage(KEEP_VIEWS)
        self._features = PerImage(KEEP_VIEWS)
        if model is not None:  # an in-memory network (e.g. during training)
            from gprcli.runtime.torch_network import TorchNetwork

            self.__dict__["model"] = model
            self.__dict__["network"] = TorchNetwork(model=model)

    def load_in_background(self) -> None:
        """Start loading the network (reading the weights, on torch importing it: over a second of a cold
        run) on a thread, so that it overlaps the work that needs no network (decoding the images, the wall
        directions, SIFT). :attr:`network` waits for it; a failure there is raised again, on the caller's
        thread, by the next use of :attr:`network`."""
        if "network" in self.__dict__ or self._loader is not None:
            return

        def load() -> None:
            try:
                self.network  # noqa: B018
            except Exception:  # noqa: BLE001 - raised again where the network is used
                pass

        # Not a daemon: an interpreter that exits while ONNX Runtime loads a network on another thread
        # aborts (a truncated image's one-line error then ended `gpr register` with SIGABRT or SIGSEGV
        # instead of exit 2); Python waits for the load to finish before it exits.
        self._loader = threading.Thread(target=load, name="gprcli-model-load", daemon=False)
        self._loader.start()

    @cached_property
    def network(self):
        """The network for inference (:func:`gprcli.runtime.load_network`): ``input_size``,
        ``backbone_maps``, ``predict_from_maps``."""
        loader = self._loader
        if loader is not None and loader is not threading.current_thread():
            loader.join()
            if "network" in self.__dict__:
                return self.__dict__["network"]
        from gprcli.runtime import load_network

        if not self.weights.exists():
            raise InputError(
                f"{self.weights}: no such weights file"
                + (
                    " (the package ships none yet: train with `gpr train` and pass --weights)"
                    if self.weights == DEFAULT_WEIGHTS
                    else ""
                )
            )
        return load_network(self.weights, self.runtime)

    @cached_property
    def model(self):
        """The network as a torch :class:`~gprcli.model.gprnet.GPRNet` (for the W/D/O detector and the
        benches that read its parts), the inference network's own where that runs on torch."""
        network = self.network
        if network.runtime == "torch":
            return network.model
        from gprcli.runtime import require_torch

        require_torch("the network's torch model (the W/D/O detector, the structure cue)")
        from gprcli.model.checkpoint import load_checkpoint

        return load_checkpoint(self.weights)[0]

    @cached_property
    def detector(self):
        """The W/D/O detector over this network's backbone (:mod:`gprcli.wdo`), for the structure cue."""
        from gprcli.wdo.model import DEFAULT_WDO_WEIGHTS, load_wdo

        return load_wdo(DEFAULT_WDO_WEIGHTS)[0]

    def predict_and_detect(self, image_a: np.ndarray, image_b: np.ndarray) -> tuple[Prediction, list[list]]:
        """The network's prediction and each view's doors, windows and openings
        (:class:`gprcli.wdo.detect.Segment`), from one backbone pass."""
        from gprcli.model.gprnet import predict_with_taps
        from gprcli.wdo.detect import detect_maps
        from gprcli.wdo.model import TAPS

        prediction, maps = predict_with_taps(self.model, image_a, image_b, TAPS)
        return prediction, detect_maps(self.detector, maps)

    @property
    def input_size(self) -> tuple[int, int]:
        return self.network.input_size

    def read(self, path: str | os.PathLike) -> np.ndarray:
        """A panorama at the network's input size."""
        return read_panorama(path, self.input_size, needed_width=self.input_size[0])

    def predict(self, image_a: np.ndarray, image_b: np.ndarray) -> Prediction:
        """The network's prediction for a pair; each view's backbone map is computed once and kept
        (:meth:`view_maps`), so a view in many pairs (``gpr reconstruct``, ``gpr eval``) pays for it once."""
        return self.network.predict_from_maps(self.view_maps(image_a), self.view_maps(image_b))

    def forget_views(self) -> None:
        """Drop what is kept per view (:meth:`view_maps`, :meth:`wall_frame`, :meth:`view_features`): the
        next pair pays for its views again."""
        for kept in (self._maps, self._frames, self._features):
            kept.clear()

    def view_maps(self, image: np.ndarray):
        """A view's backbone map (the network's ``backbone_maps``), from the last
        ``KEEP_VIEWS`` views' maps where it is one of them (by its pixels)."""
        return self._maps.get(image, self.network.backbone_maps)

    def refined(self, prediction: Prediction, full_a: np.ndarray, full_b: np.ndarray) -> Prediction:
        """The prediction with each view's boundary run on through its openings where the network has an
        open boundary head (:func:`gprcli.layout.openings.through_openings`), then refined on
        ``full_a``/``full_b`` when refining and both are at least ``REFINE_MIN_WIDTH`` wide
        (:func:`gprcli.layout.boundary.refine_boundaries`)."""
        prediction = through_openings(prediction, self.layout_config.openings)
        if not self.refine or min(full_a.shape[1], full_b.shape[1]) < REFINE_MIN_WIDTH:
            return prediction
        from gprcli.layout.boundary import refine_boundaries

        return refine_boundaries(prediction, full_a, full_b)

    @property
    def sift_config(self) -> SiftConfig:
        """The SIFT settings of this method's matches."""
        from gprcli.registration.sift import SiftConfig

        return _refine_sift() if self.method == "gprnet" else SiftConfig()

    def wall_frame(self, full: np.ndarray) -> ManhattanFrame | None:
        """A view's wall direction for the refinement (kept per view, as :meth:`view_maps`); None when it
        is off or the image is too small."""
        if not self.refine or full.shape[1] < REFINE_MIN_WIDTH:
            return None
        from gprcli.layout.manhattan import manhattan_frame

        return self._frames.get(full, manhattan_frame)

    def view_features(self, full: np.ndarray):
        """A view's SIFT features at this method's settings (:func:`gprcli.registration.sift.extract_features`,
        kept per view, as :meth:`view_maps`)."""
        from gprcli.registration.sift import extract_features

        return self._features.get(full, lambda image: extract_features(image, self.sift_config))

    def estimate(self, image_a: np.ndarray, image_b: np.ndarray, full_a=None, full_b=None,
                 frames: tuple | None = None, features: tuple | Future | None = None,
                 matches: Matches | None = None) -> PairEstimate:
        """Register B to A: ``image_a``/``image_b`` at the network's input size, ``full_a``/``full_b`` at
        up to ``gprcli.pipeline.FEATURE_SIZE`` (:func:`gprcli.pipeline.feature_image`; default: the same
        images) for SIFT and the wall directions; ``frames``: the views' :meth:`wall_frame`, ``features``
        their :func:`~gprcli.registration.sift.extract_features` (or a future of them, still being
        computed: it is waited for after the network's part) and ``matches`` the pair's
        :func:`~gprcli.registration.sift.match_features` of them, if already computed."""
        full_a = image_a if full_a is None else full_a
        full_b = image_b if full_b is None else full_b
        if frames is None:
            frames = (self.wall_frame(full_a), self.wall_frame(full_b))
        wall_frames = frames
        if any(f is None for f in frames):
            frames = None
        structure = self.method != "gprnet" and self.verifier_config.structure_weight > 0
        if structure and self.verifier_config.structure.kinds:
            raw, found = self.predict_and_detect(image_a, image_b)
        else:
            raw, found = self.predict(image_a, image_b), ([], [])
        network = estimate_refined(raw, self.refined(raw, full_a, full_b), self.layout_config,
                                   self.ransac_config, frames)
        prediction = network.prediction
        if matches is None and features is None and self.method != "gprnet":  # gprnet matches only where its pose snaps
            features = (self.view_features(full_a), self.view_features(full_b))
        if matches is None and features is not None:
            from gprcli.registration.sift import match_features

            if isinstance(features, Future):
                features = features.result()

            matches = match_features(*features, self.sift_config)
        if self.method == "gprnet":
            if frames is not None and network.registration.ok:
                registration, _ = refine_with_images(network, frames, full_a, full_b, self.ransac_config, matches)
                network = dataclasses.replace(network, registration=registration)
            return network
        from gprcli.registration.hypotheses import verifier_proposals
        from gprcli.registration.sift import register_sift
        from gprcli.registration.verifier import verify

        layout_a, layout_b = network.layout_a, network.layout_b
        sift = register_sift(full_a, full_b, depth_a=layout_a.depth, depth_b=layout_b.depth, u_grid=prediction.u,
                             seed=self.ransac_config.seed, matches=matches)
        proposals, vote = verifier_proposals(network.registration, sift, self.method)
        config = self.verifier_config
        if self.method == "sift":  # images only: the network gives the layouts (the length), not the pose
            config = dataclasses.replace(config, agreement_weight=0.0, consistent_agreement_weight=0.0,
                                         network_translation=False)
        marks = None
        if structure:
            from gprcli.registration.structure import corner_landmarks, landmarks

            marks = tuple(landmarks(found[k], config.structure) for k in range(2))
            if config.structure.corners:
                marks = tuple(m + corner_landmarks(layout.polygon, layout.edge_kinds)
                              for m, layout in zip(marks, (layout_a, layout_b), strict=True))
        registration = verify(layout_a, layout_b, prediction, wall_frames, matches, proposals, config,
                              self.ransac_config, self.method, vote,
                              lambda: self.appearance.similarity(full_a, full_b), marks)
        return PairEstimate(layout_a, layout_b, prediction, registration)
