import numpy as np

from gprcli.estimate import DEFAULT_WEIGHTS, Estimator
from gprcli.model.checkpoint import load_checkpoint
from gprcli.registration import Registration

EXAMPLES = DEFAULT_WEIGHTS.parents[2] / "examples"


def test_shipped_weights_load_strictly_and_predict():
    model, config, extra = load_checkpoint(DEFAULT_WEIGHTS)
    assert config.backbone == "efficientnet-lite0" and config.query_init == "column"
    assert DEFAULT_WEIGHTS.stat().st_size < 30e6
    assert extra["step"] > 0 and "data" in extra
    estimator = Estimator("gprnet")
    a = estimator.read(EXAMPLES / "pair1" / "a.jpg")
    b = estimator.read(EXAMPLES / "pair1" / "b.jpg")
    estimate = estimator.estimate(a, b)
    pred = estimate.prediction
    assert pred.floor_v.shape == (2, config.num_queries)
    assert np.isfinite(pred.floor_v).all() and (pred.floor_v > 0).all() and (pred.ceiling_v < 0).all()
    assert isinstance(estimate.registration, Registration)


def test_shipped_weights_register_the_examples_within_two_degrees():
    """The README's pairs: the network's pose refined with the images (rotation and direction)."""
    import json

    import pytest

    from gprcli.pipeline import register_files

    estimator = Estimator("gprnet")
    for pair in ("pair1", "pair2", "pair3"):
        folder = EXAMPLES / pair
        gt = json.loads((folder / "gt_pose.json").read_text())["a_from_b"]
        reg = register_files(folder / "a.jpg", folder / "b.jpg", estimator).registration
        assert reg.ok and reg.extra["manhattan"]["snapped"], pair
        assert reg.a_from_b.rotation_deg == pytest.approx(gt["rotation_deg"], abs=2.0), pair
        assert reg.extra["sift_direction"]["change_deg"] is not None, pair
        direction = np.degrees(np.arctan2(*reg.a_from_b.translation))
        assert direction == pytest.approx(np.degrees(np.arctan2(*gt["translation"])), abs=2.0), pair


def test_reconstruct_extracts_each_views_sift_features_once_and_registers_as_pair_by_pair(monkeypatch):
    import math

    import gprcli.registration.sift
    from gprcli.geometry.equirect import roll_image
    from gprcli.multiview import reconstruct
    from gprcli.pipeline import read_inputs

    estimator = Estimator()  # auto: the network's refined pose and SIFT's
    images, full = read_inputs([EXAMPLES / "pair1" / "a.jpg", EXAMPLES / "pair1" / "b.jpg"], estimator)
    images.append(roll_image(images[0], math.radians(45.0)))  # a third view: A's camera turned 45 deg
    full.append(roll_image(full[0], math.radians(45.0)))
    extract, calls = gprcli.registration.sift.extract_features, []
    monkeypatch.setattr(gprcli.registration.sift, "extract_features", lambda *a, **k: calls.append(1) or extract(*a, **k))
    result = reconstruct(images, estimator, full_images=full)
    assert len(calls) == 3
    for (i, j), estimate in result.estimates.items():
        alone = estimator.estimate(images[i], images[j], full[i], full[j])
        assert estimate.registration.ok == alone.registration.ok
        if alone.registration.ok:
            assert estimate.registration.a_from_b.rotation_deg == alone.registration.a_from_b.rotation_deg
            np.testing.assert_array_equal(estimate.registration.a_from_b.translation,
                                          alone.registration.a_from_b.translation)


def test_register_files_loads_the_network_on_a_thread_and_gets_the_same_pose():
    from gprcli.pipeline import read_inputs, register_files

    paths = [EXAMPLES / "pair1" / "a.jpg", EXAMPLES / "pair1" / "b.jpg"]
    estimator = Estimator()
    threaded = register_files(*paths, estimator).registration
    assert estimator._loader is not None and not estimator._loader.is_alive()
    direct_estimator = Estimator()
    images, full = read_inputs(paths, direct_estimator)
    direct = direct_estimator.estimate(*images, *full).registration
    assert threaded.ok and direct.ok
    assert threaded.a_from_b.rotation_deg == direct.a_from_b.rotation_deg
    np.testing.assert_array_equal(threaded.a_from_b.translation, direct.a_from_b.translation)
    assert threaded.confidence == direct.confidence
