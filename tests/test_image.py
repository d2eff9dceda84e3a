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


# --------------------------------------------------------------------------------------------------
# Large JPEGs decoded at a fraction of their size (read_panorama's needed_width)
# --------------------------------------------------------------------------------------------------
def _jpeg(path, width: int, height: int, segments: int = 0, progressive: bool = False):
    """A smooth test JPEG; ``segments`` application segments (as a camera's EXIF and XMP) after SOI."""
    y, x = np.mgrid[0:height, 0:width]
    image = np.stack([x * 255 // max(width - 1, 1), y * 255 // max(height - 1, 1), (x + y) % 256], -1)
    flags = [cv2.IMWRITE_JPEG_QUALITY, 95, cv2.IMWRITE_JPEG_PROGRESSIVE, int(progressive)]
    ok, data = cv2.imencode(".jpg", image.astype(np.uint8), flags)
    data = data.tobytes()
    app = b"".join(b"\xff\xe1" + (60002).to_bytes(2, "big") + bytes(60000) for _ in range(segments))
    path.write_bytes(data[:2] + app + data[2:])
    return path


def test_a_jpegs_size_is_read_from_its_frame_header(tmp_path):
    from gprcli.image import jpeg_size

    for name, kwargs in [("plain", {}), ("exif", {"segments": 3}), ("progressive", {"progressive": True})]:
        path = _jpeg(tmp_path / f"{name}.jpg", 640, 320, **kwargs)
        data = np.fromfile(str(path), np.uint8)
        assert cv2.imdecode(data, cv2.IMREAD_UNCHANGED).shape == (320, 640, 3)
        assert jpeg_size(data) == (640, 320), name
    png = np.fromfile(str(_png(tmp_path / "a.png", 64, 32)), np.uint8)
    assert jpeg_size(png) is None
    cut = np.fromfile(str(_jpeg(tmp_path / "cut.jpg", 64, 32)), np.uint8)[:4]
    assert jpeg_size(cut) is None


def test_the_decoding_scale_keeps_twice_the_width_needed():
    from gprcli.image import decode_scale

    assert decode_scale(2048, 1024) == 1  # a ZInD panorama for the pipeline's 1024 columns: whole
    assert decode_scale(4096, 1024) == 2
    assert decode_scale(5760, 1024) == 2
    assert decode_scale(11008, 1024) == 4
    assert decode_scale(16384, 1024) == 8
    assert decode_scale(2048, 512) == 2


def test_a_large_jpeg_is_decoded_smaller_and_checked_at_its_own_size(tmp_path):
    path = _jpeg(tmp_path / "big.jpg", 2048, 1024, segments=1)
    whole = read_panorama(path)
    assert whole.shape == (1024, 2048, 3)
    reduced = read_panorama(path, needed_width=256)
    assert reduced.shape == (256, 512, 3)  # 1/4: still twice the width needed
    # The same picture: against the whole decode averaged 4 x 4, within JPEG's rounding.
    averaged = cv2.resize(whole, (512, 256), interpolation=cv2.INTER_AREA)
    assert np.abs(reduced - averaged).mean() < 0.01
    assert read_panorama(path, (256, 128), needed_width=256).shape == (128, 256, 3)
    # Checked at the file's own size: a 600 x 300 file decoded at 1/2 is still wide enough ...
    small = _jpeg(tmp_path / "small.jpg", 600, 300)
    assert read_panorama(small, needed_width=128).shape == (150, 300, 3)
    # ... and a file that is not 2:1 is refused with its own size.
    square = _jpeg(tmp_path / "square.jpg", 1200, 1200)
    with pytest.raises(InputError, match=r"square\.jpg: 1200x1200 is not an equirectangular"):
        read_panorama(square, needed_width=128)
