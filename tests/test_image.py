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
