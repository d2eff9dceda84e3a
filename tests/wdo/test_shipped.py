"""The shipped W/D/O detector on rendered homes it was never trained on, and in the verifier."""

import dataclasses

import numpy as np
import pytest

from gprcli.estimate import DEFAULT_WEIGHTS, Estimator
from gprcli.metrics import end_point_errors, wdo_scores
from gprcli.wdo.model import DEFAULT_WDO_WEIGHTS, load_wdo

EXAMPLES = DEFAULT_WEIGHTS.parents[2] / "examples"
# The shipped detector on these 14 views finds 0.70 of the 53 annotated doors, 0.82 of its 45 doors are
# right, and the end points lie a median 0.09 camera heights off: the bounds leave room for BLAS rounding.
DOOR_RECALL, DOOR_PRECISION = 0.6, 0.7


@pytest.fixture(scope="module")
def homes(tmp_path_factory):
    """The first two tours of the homes world's validation set (seed 8600, never trained on)."""
    from gprcli.data.synth import synthesize
    from gprcli.data.zind import load_root

    root = tmp_path_factory.mktemp("homes")
    synthesize(root, 2, seed=8600, size=(1024, 512), world="homes")
    return [p for p in load_root(root) if p.seen]


def test_shipped_detector_finds_the_doors_and_windows_of_unseen_homes(homes):
    from gprcli.wdo.detect import detect

    detector, extra = load_wdo(DEFAULT_WDO_WEIGHTS)
    assert extra["val_data"] == "homes_val2" and extra["val"]["f1"] > 0.6
    estimator = Estimator("auto")
    found = detect(detector, estimator.model.backbone, [estimator.read(p.image_path) for p in homes])
    scores = wdo_scores(found, [p.seen for p in homes])
    assert scores["door_recall"] >= DOOR_RECALL and scores["door_precision"] >= DOOR_PRECISION, scores
    errors = end_point_errors(found, homes)
    assert len(errors) >= 10 and np.median(errors) < 0.2


def test_the_structure_cue_runs_in_the_verifier_on_the_examples():
    from gprcli.registration.verifier import VerifierConfig

    plain = Estimator("auto")
    cued = Estimator("auto", verifier_config=dataclasses.replace(VerifierConfig(), structure_weight=5.0))
    a, b = (plain.read(EXAMPLES / "pair1" / name) for name in ("a.jpg", "b.jpg"))
    without, with_cue = plain.estimate(a, b), cued.estimate(a, b)
    assert without.registration.ok and with_cue.registration.ok
    assert all(h["landmark_matches"] == 0 for h in without.registration.extra["hypotheses"])
    assert with_cue.registration.a_from_b.rotation_deg == pytest.approx(without.registration.a_from_b.rotation_deg,
                                                                       abs=1.0)
    # The detector reads the network's own backbone pass: the same prediction either way.
    np.testing.assert_allclose(without.prediction.floor_v, with_cue.prediction.floor_v, atol=1e-5)
