"""Reading panoramas: the size check on user input (the other checks run through tests/test_cli.py)."""

import cv2
import numpy as np
import pytest

from gprcli.errors import InputError
from gprcli.image import MIN_WIDTH, read_panorama, to_rgb_float


def _png(path, width: int, height: int):
    cv2.imwrite(str(path), np.full((height, width, 3), 128, np.uint8))
    return path


def test_a_tiny_panorama_is_an_error_that_names_the_file(tmp_path):
    path = _png(tmp_path / "tiny.png", 64, 32)
    with pytest.raises(InputError, match=r"tiny\.png: 64x32 is too small \(at least 256x128 is needed\)"):
        read_panorama(path)


def test_the_smallest_accepted_panorama_is_min_width_by_half(tmp_path):
    assert MIN_WIDTH == 256
    image = read_panorama(_png(tmp_path / "a.png", MIN_WIDTH, MIN_WIDTH // 2))
    assert image.shape == (MIN_WIDTH // 2, MIN_WIDTH, 3) and image.dtype == np.float32
    with pytest.raises(InputError, match="too small"):
        read_panorama(_png(tmp_path / "b.png", MIN_WIDTH - 2, MIN_WIDTH // 2 - 1))


def test_the_size_is_checked_on_the_file_not_after_resizing(tmp_path):
    path = _png(tmp_path / "tiny.png", 64, 32)
    with pytest.raises(InputError, match="too small"):
        read_panorama(path, (512, 256))
    with pytest.raises(InputError, match="frame: 64x32 is too small"):
        to_rgb_float(np.zeros((32, 64, 3), np.uint8), "frame", (512, 256))


def test_readers_of_training_data_may_lower_the_minimum(tmp_path):
    """Synthetic training tours may be smaller than user input (``gpr synth --size 128x64``)."""
    path = _png(tmp_path / "tiny.png", 64, 32)
    assert read_panorama(path, min_width=0).shape == (32, 64, 3)
    assert read_panorama(path, (128, 64), min_width=64).shape == (64, 128, 3)


def test_the_aspect_is_checked_before_the_size(tmp_path):
    with pytest.raises(InputError, match="not an equirectangular"):
        read_panorama(_png(tmp_path / "square.png", 32, 32))


def test_a_frozen_image_is_known_by_identity_and_any_other_by_its_pixels():
    from gprcli.image import PerImage, frozen

    calls = []
    kept = PerImage(keep=2)
    pixels = np.random.default_rng(0).random((8, 16, 3)).astype(np.float32)
    image = frozen(pixels.copy())
    assert not image.flags.writeable
    for _ in range(3):
        assert kept.get(image, lambda im: calls.append(1) or im.sum()) == pixels.sum()
    assert len(calls) == 1
    assert kept.get(pixels, lambda im: calls.append(1) or -1.0) == -1.0  # writeable: by its pixels
    assert kept.get(pixels.copy(), lambda im: calls.append(1)) == -1.0  # the same pixels
    assert len(calls) == 2
    kept.get(frozen(pixels * 2.0), lambda im: calls.append(1))  # keep=2: the first image is forgotten
    kept.get(image, lambda im: calls.append(1))
    assert len(calls) == 4


def test_frozen_copies_a_view_whose_owner_could_change():
    from gprcli.image import frozen

    owner = np.zeros((4, 8, 3), np.float32)
    view = frozen(owner[:, ::-1])
    owner[:] = 1.0
    assert view.sum() == 0.0 and not view.flags.writeable and owner.flags.writeable


def test_measure_views_gives_each_view_what_one_after_another_gives(tmp_path):
    from pathlib import Path

    from gprcli.estimate import Estimator
    from gprcli.layout.manhattan import manhattan_frame
    from gprcli.pipeline import measure_views, read_feature_images
    from gprcli.registration.sift import extract_features

    examples = Path(__file__).resolve().parents[1] / "examples" / "pair1"
    paths = [examples / "a.jpg", examples / "b.jpg"]
    estimator = Estimator(method="auto")
    full, frames, features = measure_views(paths, estimator)
    for k, alone in enumerate(read_feature_images(paths)):
        np.testing.assert_array_equal(full[k], alone)
        assert not full[k].flags.writeable
        np.testing.assert_array_equal(features[k][0].descriptors, extract_features(alone)[0].descriptors)
        assert frames[k] == manhattan_frame(alone)
    bad = tmp_path / "bad.jpg"
    bad.write_bytes(b"not an image")
    with pytest.raises(InputError, match="bad.jpg"):
        measure_views([paths[0], bad], estimator)


def test_prepared_views_are_decoded_and_measured_once():
    from pathlib import Path

    from gprcli.estimate import Estimator
    from gprcli.pipeline import DecodedViews

    path = Path(__file__).resolve().parents[1] / "examples" / "pair1" / "a.jpg"
    estimator = Estimator(method="auto")
    decoded = DecodedViews(estimator)
    decoded.prepare(path)
    image, full = decoded.get(path)
    assert decoded.get(path)[0] is image  # decoded once

    def again(_):
        raise AssertionError("computed twice")

    for kept, view in ((estimator._maps, image), (estimator._frames, full), (estimator._features, full)):
        kept.get(view, again)
