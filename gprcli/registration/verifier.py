"""The verifier: every rotation hypothesis gets a full pose from each cue, and the image evidence chooses.

For each rotation (:mod:`gprcli.registration.hypotheses`):
1. The bearing cue (:mod:`gprcli.registration.bearings`): the translation direction that the most SIFT
   matches fit, and how many do.
2. The network's cue: its matched floor points give the translation with the rotation held
   (:func:`~gprcli.registration.network.translation_given_rotation`), refined on the outlines.
3. Up to three full poses: the bearing direction (where enough matches fit it) with the length under
   which the layouts fit best (:func:`~gprcli.registration.outline.best_length_along`), the network's
   translation, and the bearings' best direction within ``near_window_deg`` of the network's (with its
   layout length).
4. Each pose is scored (:func:`score`) by the SIFT matches that fit it (those whose point would lie
   beyond both views' outlines at half weight, :func:`outside_outlines`) and by the layout cue, its
   :func:`~gprcli.registration.outline.layout_agreement`, weighted by how consistent the two layouts
   prove to be (:func:`layout_weight`), and by the network's vote for its rotation, weighted by the
   network's own confidence (:func:`network_vote`).
5. With the structure cue on (:attr:`VerifierConfig.structure_weight` above 0, off by default), each
   rotation also gets the translation that the most detected doors and windows of the two views agree on
   (:mod:`gprcli.registration.structure`), and every pose's landmark matches count in its score.

The best-scored pose wins. Where the layouts gave its length, the matches' points give one too (they lie
inside both rooms, those on a wall or the floor on its edge: :func:`length_from_matches`), and the two are
mixed by how far the layouts prove consistent (:func:`choose_length`). Its confidence is the logistic of
the margin over the best hypothesis of another rotation (:func:`confidence_from_margin`), less the
appearance cue's evidence where the panoramas do not look like one room
(:mod:`gprcli.registration.appearance`; consulted only where the geometric evidence is not decisive,
:func:`confidence`). Two rotations the evidence cannot tell
apart, two views that look like different rooms and share little geometric evidence, or a pair whose best
pose fewer than ``min_bearing_inliers`` SIFT matches fit (no shared evidence: a blank image), is reported
as failed instead of guessed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from gprcli.geometry.equirect import lon_to_u
from gprcli.geometry.pose import Pose, wrap_degrees
from gprcli.geometry.upright import triangulate
from gprcli.layout import Layout
from gprcli.registration.appearance import AppearanceConfig, log_odds
from gprcli.registration.bearings import BearingConfig, BearingFit, directions_given_rotations, inlier_mask_at
from gprcli.registration.hypotheses import Hypothesis, HypothesisConfig, rotation_hypotheses
from gprcli.registration.network import match_points, sample_depth, translation_given_rotation
from gprcli.registration.outline import best_length_along, layout_agreement, refine_pose
from gprcli.registration.result import Registration
from gprcli.registration.rigid import RansacConfig
from gprcli.registration.sift import robust_scale, scale_bounds
from gprcli.registration.structure import Landmark, StructureConfig, best_translation, landmark_matches
from gprcli.types import Prediction

if TYPE_CHECKING:
    from gprcli.layout.manhattan import ManhattanFrame
    from gprcli.registration.sift import Matches


@dataclass(frozen=True)
class VerifierConfig:
    """Settings of the verifier.

    Attributes:
        bearing, hypotheses: settings of those parts.
        min_bearing_inliers: fewer SIFT inliers leave a hypothesis the network's translation direction.
        require_evidence: fail a pair whose best pose fewer than ``min_bearing_inliers`` SIFT matches fit,
            unless its layouts prove consistent (best agreement at least ``consistency[0]``) and decide
            the rotation by a margin of at least ``layouts_only_margin``.
        layouts_only_margin: where no image evidence supports the best pose, the layouts alone must prefer
            its rotation by this margin over the best other one (in SIFT inliers, :func:`choose`): rooms
            of rectangles fit each other at more than one multiple of 90 deg. Chosen on the homes world's
            validation pairs (``python bench/answers.py --data homes_val2 --per-kind 50``): of the answers
            whose best pose fewer than 5 SIFT matches fit, the right one (within one partial room) had a
            margin of 31.7 and the wrong one (across partial rooms, a quarter turn off) 11.3. The 200 +
            200 ``homes_test`` pairs lose 12 wrong answers to it and no right one (``python
            bench/structure.py --data homes_test --per-kind 200 --weights-list 0``); the 18 real pairs
            and the 100 synthetic test pairs give the same results as without it.
        length_candidates: translation lengths tried along the bearing direction
            (:func:`~gprcli.registration.outline.best_length_along`).
        near_window_deg: the bearings' best direction is also searched this far either side of the
            network's translation (a third candidate pose).
        network_translation: use the network's correspondences for the translation where the bearings
            cannot give it (off: such a hypothesis keeps a zero translation; ``--method sift``).
        agreement_weight: what a layout agreement of 1 is worth in SIFT inliers (:func:`score`) where the
            layouts do not prove consistent.
        consistent_agreement_weight: added to it in full where the layouts do (:func:`layout_weight`).
        consistency: (low, high) of the best layout agreement of the pair, between which the added weight
            ramps from none to full.
        network_vote: what the network's own rotation is worth, in SIFT inliers, to the hypotheses within
            45 deg of it, at full confidence (:func:`network_vote`).
        network_confidence: (low, high) of the network registration's confidence between which its vote
            ramps from none to full.
        outside_weight: what a SIFT inlier is worth in :func:`score` when its triangulated point lies beyond
            both views' outlines (:func:`outside_outlines`). A camera sees nothing behind a wall, so under
            the right pose and right layouts there are none, while a wrong pose's chance inliers land
            anywhere; not nothing, since both layouts may close across an opening their cameras see through.
        outside_tolerance: a point lies beyond an outline when its horizontal distance from the camera exceeds
            the outline's depth there by more than this fraction of it plus this many camera heights.
        margin_scale: the margin (in score units) at which the confidence is 0.73 (logistic of 1).
        margin_offset: the margin at which it is 0.5.
        appearance: settings of the appearance cue.
        appearance_below: the appearance is consulted where the geometric log-odds
            (``(margin - margin_offset) / margin_scale``) are below this: the default, the cue's
            ``max_penalty``, is where it can no longer bring the confidence under 0.5.
        min_confidence: below it the pair is reported as failed.
        structure: settings of the structure cue (:mod:`gprcli.registration.structure`).
        structure_weight: what one landmark of B laid on a landmark of A of its kind is worth, in SIFT
            inliers (:func:`score`); 0 (the default) turns the cue off (no detection runs). Chosen on the
            homes world's validation pairs (``python bench/structure.py --data homes_val2 --per-kind 50
            --weights-list 0 5``): at 5, of 50 pairs across partial rooms 15 are answered and 8 right, against
            13 and 8 at 0; of 50 within one partial room 44 and 43, against 43 and 42. The cue adds wrong
            answers where it is needed most: the doors two partial rooms share are far from one of the
            cameras, where the detector misses them, so it matches the wrong doors.
    """

    bearing: BearingConfig = field(default_factory=BearingConfig)
    hypotheses: HypothesisConfig = field(default_factory=HypothesisConfig)
    min_bearing_inliers: int = 5
    require_evidence: bool = True
    layouts_only_margin: float = 20.0
    length_candidates: int = 40
    near_window_deg: float = 20.0
    network_translation: bool = True
    agreement_weight: float = 2.0
    consistent_agreement_weight: float = 50.0
    consistency: tuple[float, float] = (0.8, 0.95)
    network_vote: float = 40.0
    network_confidence: tuple[float, float] = (0.25, 0.5)
    outside_weight: float = 0.5
    outside_tolerance: float = 0.15
    margin_scale: float = 2.0
    margin_offset: float = 2.0
    appearance: AppearanceConfig = field(default_factory=AppearanceConfig)
    appearance_below: float = 6.0
    min_confidence: float = 0.5
    structure: StructureConfig = field(default_factory=StructureConfig)
    structure_weight: float = 0.0


@dataclass(frozen=True)
class Evidence:
    """One hypothesis, its pose and what each cue says of it; ``inlier_mask`` (M,) marks the SIFT matches
    that fit the pose (``bearing_inliers`` of them; None where not kept)."""

    hypothesis: Hypothesis
    pose: Pose
    bearing_inliers: int
    network_inliers: int
    agreement: float
    translation_source: str
    outside_inliers: int = 0
    inlier_mask: np.ndarray | None = field(default=None, compare=False, repr=False)
    landmark_matches: int = 0

    def to_dict(self, score: float) -> dict:
        return {"rotation_deg": self.pose.rotation_deg, "source": self.hypothesis.source,
                "translation": list(self.pose.translation), "translation_source": self.translation_source,
                "bearing_inliers": self.bearing_inliers, "outside_inliers": self.outside_inliers,
                "network_inliers": self.network_inliers, "agreement": self.agreement,
                "landmark_matches": self.landmark_matches, "score": score}


def layout_weight(evidence: list[Evidence], config: VerifierConfig) -> float:
    """The weight of the layout cue for one pair, in SIFT inliers per unit of agreement.

    Layout agreement tells poses apart only where the layouts are right, and two layouts that are right
    fit each other almost everywhere under the right pose, while wrong ones fit nowhere well. So the
    pair's best agreement over all candidate poses measures the cue's reliability: the weight ramps from
    ``agreement_weight`` to that plus ``consistent_agreement_weight`` as it goes from ``consistency[0]``
    to ``consistency[1]``. On the real ZInD views, whose layouts are poor, the best agreement was 0.48 to
    0.83 in 17 of 18 pairs; on synthetic validation pairs it was above 0.9 in most, and there the SIFT
    matches on tiled textures often favour a wrong translation direction that the layouts rule out.
    """
    return config.agreement_weight + config.consistent_agreement_weight * layout_reliability(evidence, config)


def layout_reliability(evidence: list[Evidence], config: VerifierConfig) -> float:
    """How far the pair's layouts prove consistent, in [0, 1]: the pair's best agreement over all
    candidate poses, ramped from ``consistency[0]`` (0) to ``consistency[1]`` (1) (:func:`layout_weight`)."""
    best = max((e.agreement for e in evidence), default=0.0)
    low, high = config.consistency
    return float(np.clip((best - low) / max(high - low, 1e-9), 0.0, 1.0))


def length_from_matches(pose: Pose, bearings_a: np.ndarray, bearings_b: np.ndarray, layout_a: Layout,
                        layout_b: Layout) -> float | None:
    """The translation length (camera heights) at which the matches' points reach the rooms' walls and floor.

    Each match, triangulated along the pose's direction, bounds the length: its point lies inside both
    views' outlines and above the floor, and the points on a wall or on the floor reach the bound
    (:func:`~gprcli.registration.sift.scale_bounds`); the length is the densest cluster of the bounds
    (:func:`~gprcli.registration.sift.robust_scale`), or None where fewer than five agree. ``bearings_a``/``bearings_b``:
    (M, 3) the pose's inliers in each view's frame.
    """
    if len(bearings_a) == 0 or np.linalg.norm(pose.t) <= 0:
        return None
    bounds = scale_bounds(math.radians(pose.rotation_deg), math.atan2(*pose.t), bearings_a, bearings_b,
                          layout_a.depth, layout_b.depth, layout_a.u)
    return robust_scale(bounds)[0]


def choose_length(pose: Pose, matched: float | None, reliability: float) -> Pose:
    """The pose with its length taken from both cues: the layouts' best fit (the pose's own length) and the
    matches' (:func:`length_from_matches`), their geometric mean weighted by how far the layouts prove
    consistent (``reliability``, :func:`layout_reliability`).

    The layouts' length is the one under which they fit each other best. Where they are poor, the best fit
    can be far off: two partial rooms' outlines fit best laid nearly on top of each other (real pano_4 and
    pano_8: 0.10 camera heights for 2.06), while the matches' points, which must lie inside both rooms,
    give 2.09. On 17 real pairs the matches' length was within 20% wherever five bounds agreed (14 pairs),
    the layouts' in 86% of them; on 99 synthetic test pairs, where the layouts are good, 95% and 96%.
    """
    length = float(np.linalg.norm(pose.t))
    if matched is None or length <= 0:
        return pose
    mixed = math.exp(reliability * math.log(length) + (1.0 - reliability) * math.log(matched))
    return Pose(pose.rotation_deg, tuple(np.asarray(pose.t) * (mixed / length)))


def network_vote(rotation_deg: float, network: tuple[float, float] | None, config: VerifierConfig) -> float:
    """The network's vote for a rotation: ``network_vote`` times a ramp of its registration's confidence,
    for rotations within 45 deg of its own (the wall multiple it points to), else 0.

    The network was trained on synthetic rooms. Where it is in its domain its RANSAC confidence is high
    and its rotation right, elsewhere both are poor; the ramp lets it speak only in the first case. It was
    set on weights that gave a median confidence of 0.62 where right on synthetic validation pairs, and
    0.16 where wrong, 0.24 where right on the 18 real same-room pairs.
    ``network``: (rotation in degrees, confidence), or None.
    """
    if network is None:
        return 0.0
    rotation, confidence = network
    low, high = config.network_confidence
    if abs(wrap_degrees(rotation_deg - rotation)) >= 45.0:
        return 0.0
    return config.network_vote * float(np.clip((confidence - low) / max(high - low, 1e-9), 0.0, 1.0))


def score(evidence: Evidence, agreement_weight: float, vote: float = 0.0, outside_weight: float = 1.0,
          structure_weight: float = 0.0) -> float:
    """A candidate pose's score, in units of SIFT inliers: the matches that fit it (those beyond an outline
    at ``outside_weight``, :attr:`VerifierConfig.outside_weight`), its layout agreement at
    ``agreement_weight`` (:func:`layout_weight`), the network's ``vote`` (:func:`network_vote`) and its
    landmark matches at ``structure_weight``."""
    inliers = evidence.bearing_inliers - (1.0 - outside_weight) * evidence.outside_inliers
    return inliers + agreement_weight * evidence.agreement + vote + structure_weight * evidence.landmark_matches


def outside_outlines(pose: Pose, bearings_a: np.ndarray, bearings_b: np.ndarray, layout_a: Layout,
                     layout_b: Layout, tolerance: float = 0.15) -> int:
    """How many matches, triangulated under ``pose`` (its length included), lie beyond both views' outlines.

    A point lies beyond a view's outline when it is farther from the camera, along the plan direction of its
    bearing, than that view's boundary (:func:`~gprcli.registration.network.sample_depth`) by more than
    ``tolerance`` of it plus ``tolerance`` camera heights. A point that both cameras see lies inside at
    least one of the two rooms: an outline closes its room across the doors and openings, and the camera of
    one room sees the other through them. So two views of one room see no point beyond both outlines, and
    nor do two of neighbouring rooms. ``bearings_a``/``bearings_b``: (M, 3) the matches (inliers of the
    pose) in each view's frame. Returns 0 for a pose without a translation.
    """
    length = float(np.linalg.norm(pose.t))
    if length <= 0 or len(bearings_a) == 0:
        return 0
    lam_a, lam_b, _ = triangulate(np.radians(pose.rotation_deg), math.atan2(*pose.t), bearings_a, bearings_b)
    beyond = np.ones(len(bearings_a), bool)
    for lam, f, layout in ((lam_a, bearings_a, layout_a), (lam_b, bearings_b, layout_b)):
        distance = length * lam * np.hypot(f[:, 0], f[:, 2])
        depth = sample_depth(layout.depth, layout.u, lon_to_u(np.arctan2(f[:, 0], f[:, 2])))
        beyond &= distance > depth * (1.0 + tolerance) + tolerance
    return int(beyond.sum())


def _logistic(x: float) -> float:
    return float(1.0 / (1.0 + math.exp(-x))) if x > -700.0 else 0.0


def confidence_from_margin(margin: float, config: VerifierConfig) -> float:
    """Logistic of (margin - offset) / scale, in (0, 1)."""
    return _logistic((margin - config.margin_offset) / config.margin_scale)


def confidence(margin: float, appearance: Callable[[], float] | None, config: VerifierConfig = VerifierConfig()
               ) -> tuple[float, float | None]:
    """The winner's confidence: the logistic of the geometric log-odds (:func:`confidence_from_margin`)
    plus the appearance cue's (:func:`~gprcli.registration.appearance.log_odds`, at most 0).

    ``appearance`` gives the pair's similarity when called; it is called only where it can decide (describing
    a panorama costs a network pass): not where the geometric log-odds reach ``config.appearance_below``,
    nor where the geometric confidence alone is under ``config.min_confidence`` (the pair fails anyway).
    Returns the confidence and the similarity (None where not consulted).
    """
    geometric = (margin - config.margin_offset) / config.margin_scale
    if (appearance is None or geometric >= config.appearance_below
            or _logistic(geometric) < config.min_confidence):
        return _logistic(geometric), None
    value = appearance()
    return _logistic(geometric + log_odds(value, config.appearance)), value


def gather_evidence(
    hypotheses: list[Hypothesis],
    layout_a: Layout,
    layout_b: Layout,
    prediction: Prediction,
    matches: Matches | None,
    config: VerifierConfig = VerifierConfig(),
    ransac: RansacConfig = RansacConfig(),
    landmarks: tuple[list[Landmark], list[Landmark]] | None = None,
) -> list[Evidence]:
    """Steps 1 to 3 of the module docstring: every candidate pose of every hypothesis, unscored; with
    ``landmarks`` (each view's, :func:`~gprcli.registration.structure.landmarks`) also the pose the most
    landmark pairs agree on, and every pose's landmark matches."""
    points_a, points_b, weights = match_points(layout_a, layout_b, prediction)
    rotations = [h.rotation_deg for h in hypotheses]
    if matches is not None and len(matches):
        fits = directions_given_rotations(rotations, matches.bearings_a, matches.bearings_b, matches.width,
                                          config.bearing)
    else:
        fits = [BearingFit(r, None, 0, np.zeros(0, bool)) for r in rotations]
    lengths = np.geomspace(0.1, 12.0, config.length_candidates)

    def _along(rotation: float, phi: float) -> tuple[Pose, float]:  # a direction, the layouts' length
        length, agreement = best_length_along(rotation, phi, layout_a, layout_b, prediction, ransac, lengths)
        d = np.array([math.sin(math.radians(phi)), math.cos(math.radians(phi))])
        return Pose(rotation, tuple(length * d)), agreement

    out = []
    for hypothesis, fit in zip(hypotheses, fits, strict=True):
        rotation = hypothesis.rotation_deg
        candidates = []  # (translation source, pose, its layout agreement)
        if fit.phi_deg is not None and fit.inliers >= config.min_bearing_inliers:
            candidates.append(("bearings", *_along(rotation, fit.phi_deg)))
        t_net, n_net = (translation_given_rotation(rotation, points_a, points_b, weights, ransac)
                        if config.network_translation else (None, 0))
        if t_net is not None:
            pose = refine_pose(Pose(rotation, tuple(t_net)), layout_a, layout_b, prediction, ransac,
                               fix_rotation=True)[0]
            candidates.append(("gprnet", pose, layout_agreement(pose, layout_a, layout_b, prediction, ransac)))
            if matches is not None and len(matches) and np.linalg.norm(pose.t) > 0:
                # The bearings' direction near the network's: SIFT's precision where its whole-circle best
                # is a repeated texture's false direction.
                (near,) = directions_given_rotations([rotation], matches.bearings_a, matches.bearings_b,
                                                     matches.width, config.bearing,
                                                     math.degrees(math.atan2(*pose.t)), config.near_window_deg)
                far = fit.phi_deg is None or abs(wrap_degrees(near.phi_deg - fit.phi_deg)) > 1.0
                if near.inliers >= config.min_bearing_inliers and far:
                    candidates.append(("bearings near gprnet", *_along(rotation, near.phi_deg)))
        if landmarks is not None:
            found = best_translation(rotation, *landmarks, config.structure)
            if found is not None:
                pose = found[0]
                candidates.append(("structure", pose, layout_agreement(pose, layout_a, layout_b, prediction, ransac)))
        if not candidates:
            pose = Pose(rotation, (0.0, 0.0))
            candidates.append(("none", pose, layout_agreement(pose, layout_a, layout_b, prediction, ransac)))
        for source, pose, agreement in candidates:
            if source == "bearings":
                mask = fit.inlier_mask
            elif source == "bearings near gprnet":
                mask = near.inlier_mask
            elif matches is not None and np.linalg.norm(pose.t) > 0:
                mask = inlier_mask_at(rotation, math.degrees(math.atan2(*pose.t)), matches.bearings_a,
                                      matches.bearings_b, matches.width, config.bearing)
            else:
                mask = np.zeros(0, bool)
            outside = (outside_outlines(pose, matches.bearings_a[mask], matches.bearings_b[mask], layout_a, layout_b,
                                        config.outside_tolerance) if mask.any() else 0)
            marks = 0 if landmarks is None else len(landmark_matches(pose, *landmarks, config.structure))
            out.append(Evidence(hypothesis, pose, int(mask.sum()), n_net, agreement, source, outside, mask, marks))
    return out


def choose(evidence: list[Evidence], scores: list[float], config: VerifierConfig = VerifierConfig()
           ) -> tuple[int, float]:
    """Index of the best-scored candidate and its margin over the best one of another rotation (more than
    ``hypotheses.merge_deg`` away); the margin is the best score itself when there is no other."""
    best = int(np.argmax(scores))
    rotation = evidence[best].pose.rotation_deg
    others = [s for e, s in zip(evidence, scores, strict=True)
              if abs(wrap_degrees(e.pose.rotation_deg - rotation)) >= config.hypotheses.merge_deg]
    return best, scores[best] - (max(others) if others else 0.0)


def verify(
    layout_a: Layout,
    layout_b: Layout,
    prediction: Prediction,
    frames: tuple[ManhattanFrame | None, ManhattanFrame | None],
    matches: Matches | None,
    proposals: dict[str, float] | None = None,
    config: VerifierConfig = VerifierConfig(),
    ransac: RansacConfig = RansacConfig(),
    method: str = "auto",
    network: tuple[float, float] | None = None,
    appearance: Callable[[], float] | None = None,
    landmarks: tuple[list[Landmark], list[Landmark]] | None = None,
) -> Registration:
    """Register B to A from the hypotheses and the evidence (the module docstring).

    Args:
        layout_a, layout_b, prediction: the views' layouts and the network's per-column prediction.
        frames: the views' wall directions (None where not measured).
        matches: the pair's SIFT matches (None: the bearing cue is silent).
        proposals: other methods' rotations (degrees) by name, see :func:`rotation_hypotheses`.
        network: the network's own registration as (rotation in degrees, confidence), for
            :func:`network_vote`; None: no vote.
        appearance: gives the two panoramas' appearance similarity when called
            (:meth:`~gprcli.registration.appearance.AppearanceCue.similarity`), for :func:`confidence`;
            None: the cue is silent.
        landmarks: each view's doors, windows and openings on its layout, for the structure cue; None:
            the cue is silent.
    Returns:
        The winner as a :class:`Registration` (inliers: its SIFT inliers; correspondences: the tentative
        matches), or failed with the reason when its confidence is under ``min_confidence``.
        ``extra["hypotheses"]`` lists every hypothesis' evidence, ``extra["margin"]`` the winner's margin,
        ``extra["rotation_from"]`` / ``extra["translation_from"]`` which cue gave each part of its pose,
        ``extra["appearance_similarity"]`` the appearance similarity (None where not consulted).
    """
    hypotheses = rotation_hypotheses(*frames, proposals, config.hypotheses)
    evidence = gather_evidence(hypotheses, layout_a, layout_b, prediction, matches, config, ransac, landmarks)
    weight, reliability = layout_weight(evidence, config), layout_reliability(evidence, config)
    scores = [score(e, weight, network_vote(e.pose.rotation_deg, network, config), config.outside_weight,
                    config.structure_weight) for e in evidence]
    best, margin = choose(evidence, scores, config)
    winner = evidence[best]
    pose, matched = winner.pose, None
    mask = winner.inlier_mask
    if winner.translation_source.startswith("bearings") and mask is not None and mask.any():
        # The layouts gave this pose's length; the matches' points say where the walls are too.
        matched = length_from_matches(pose, matches.bearings_a[mask], matches.bearings_b[mask], layout_a, layout_b)
        pose = choose_length(pose, matched, reliability)
    tentative = 0 if matches is None else len(matches)
    extra = {"hypotheses": [e.to_dict(x) for e, x in zip(evidence, scores, strict=True)], "margin": margin,
             "layout_weight": weight, "length_from_matches": matched,
             "rotation_from": winner.hypothesis.source, "translation_from": winner.translation_source,
             "verifier_confidence": confidence_from_margin(margin, config), "appearance_similarity": None,
             "translation_scale_known": True}
    consistent = max(e.agreement for e in evidence) >= config.consistency[0]
    structured = config.structure_weight > 0 and winner.landmark_matches >= config.structure.min_support
    if (config.require_evidence and winner.bearing_inliers < config.min_bearing_inliers and not consistent
            and not structured):
        reason = (f"the images share too little evidence: {winner.bearing_inliers} of {tentative} SIFT matches fit "
                  f"the best pose ({config.min_bearing_inliers} needed) and the layouts do not fit each other")
        return Registration.failed(reason, method, tentative, **extra)
    if (config.require_evidence and winner.bearing_inliers < config.min_bearing_inliers and not structured
            and margin < config.layouts_only_margin):
        reason = (f"only the layouts support the best pose ({winner.bearing_inliers} of {tentative} SIFT matches "
                  f"fit it) and they do not decide its rotation: margin {margin:.1f} < "
                  f"{config.layouts_only_margin:g}")
        return Registration.failed(reason, method, tentative, **extra)
    value, looks = confidence(margin, appearance, config)
    extra.update(verifier_confidence=value, appearance_similarity=looks)
    if value < config.min_confidence:
        if confidence_from_margin(margin, config) >= config.min_confidence:
            reason = (f"the panoramas do not look like one room (appearance similarity {looks:.2f} < "
                      f"{config.appearance.neutral:.2f}) and too little geometry says they are: "
                      f"{winner.bearing_inliers} of {tentative} SIFT matches fit the best pose, margin "
                      f"{margin:.1f}; confidence {value:.2f} < {config.min_confidence:.2f}")
        else:
            reason = (f"the image evidence does not decide the rotation (best {winner.pose.rotation_deg:.1f} deg "
                      f"with {winner.bearing_inliers} of {tentative} SIFT matches, margin {margin:.1f}; "
                      f"confidence {value:.2f} < {config.min_confidence:.2f})")
        return Registration.failed(reason, method, tentative, **extra)
    return Registration("ok", pose, "", winner.bearing_inliers, tentative, value, method, extra)


__all__ = ["VerifierConfig", "Evidence", "layout_weight", "layout_reliability", "length_from_matches",
           "choose_length", "network_vote", "score", "outside_outlines", "confidence_from_margin", "confidence",
           "gather_evidence", "choose", "verify"]
