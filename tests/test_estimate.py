"""The Estimator's work per view: a view in several pairs is decoded, described and measured once, with the
same registration as when nothing is kept."""

from __future__ import annotations

import numpy as np
import pytest

from gprcli.estimate import Estimator
from gprcli.geometry.pose import Pose
from tests.registration.test_verifier import GT, render_square_room


@pytest.fixture(scope="module")
def views():
    return [render_square_room(pose, 1024) for pose in (Pose.identity(), GT, Pose(30.0, (0.4, -0.3)))]


def test_a_view_in_several_pairs_is_worked_on_once(views, monkeypatch):
    import gprcli.layout.manhattan as manhattan
    import gprcli.registration.sift as sift
    from gprcli.image import resize_panorama

    calls = {"features": 0, "frames": 0}

    def counted(name, real):
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return real(*args, **kwargs)

        return wrapper

    monkeypatch.setattr(sift, "extract_features", counted("features", sift.extract_features))
    monkeypatch.setattr(manhattan, "manhattan_frame", counted("frames", manhattan.manhattan_frame))
    estimator = Estimator("auto")
    small = [resize_panorama(v, estimator.input_size) for v in views]
    first = estimator.estimate(small[0], small[1], views[0], views[1]).registration
    estimator.estimate(small[0], small[2], views[0], views[2])
    again = estimator.estimate(small[0], small[1], views[0], views[1]).registration
    assert calls == {"features": 3, "frames": 3}  # three views, three pairs
    estimator.forget_views()
    fresh = estimator.estimate(small[0], small[1], views[0], views[1]).registration
    assert calls == {"features": 5, "frames": 5}
    for reg in (again, fresh):
        assert reg.ok == first.ok and reg.a_from_b.rotation_deg == first.a_from_b.rotation_deg
        np.testing.assert_array_equal(reg.a_from_b.t, first.a_from_b.t)
        assert reg.confidence == first.confidence


def test_decoded_views_decode_each_file_once(tmp_path, views, monkeypatch):
    import cv2

    import gprcli.pipeline as pipeline

    paths = []
    for k, view in enumerate(views):
        path = tmp_path / f"v{k}.png"
        cv2.imwrite(str(path), np.clip(view[:, :, ::-1] * 255 + 0.5, 0, 255).astype(np.uint8))
        paths.append(path)
    reads = []
    real = pipeline.read_feature_images
    monkeypatch.setattr(pipeline, "read_feature_images", lambda p: reads.append(p) or real(p))
    decoded = pipeline.DecodedViews(Estimator("auto"), keep=2)
    image, full = decoded.get(paths[0])
    assert full.shape == (512, 1024, 3) and image.shape[1::-1] == decoded.estimator.input_size
    assert decoded.get(paths[0])[1] is full and len(reads) == 1
    decoded.get(paths[1])
    decoded.get(paths[2])  # keeps the last two: the first is decoded again
    decoded.get(paths[0])
    assert len(reads) == 4


def test_the_library_and_the_command_line_default_to_the_same_method():
    import inspect

    from gprcli import cli
    from gprcli.estimate import DEFAULT_METHOD
    from gprcli.evaluate import evaluate

    assert Estimator().method == DEFAULT_METHOD == "auto"
    assert inspect.signature(evaluate).parameters["method"].default == DEFAULT_METHOD
    assert cli.METHOD_OPTION.default == DEFAULT_METHOD  # gpr register, gpr reconstruct
    assert inspect.signature(cli.eval_command).parameters["method"].default.default == DEFAULT_METHOD
