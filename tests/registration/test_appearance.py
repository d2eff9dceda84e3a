"""The appearance cue: descriptions, the pair similarity and its evidence, on rendered rooms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gprcli.geometry.pose import Pose
from gprcli.registration.appearance import (
    AppearanceConfig,
    AppearanceCue,
    describe,
    log_odds,
    similarity,
)
from gprcli.registration.verifier import VerifierConfig, confidence, confidence_from_margin
from gprcli.runtime import load_describer
from tests.registration.test_verifier import GT, render_square_room

SMALL = AppearanceConfig(width=256, tiles=4)  # feature maps 8 columns wide: 2 per sector


@pytest.fixture(scope="module")
def network():
    pytest.importorskip("torch")  # at this small size only torch runs it (tests/test_runtime.py: ONNX's)
    return load_describer("torch")


@pytest.fixture(scope="module")
def room():
    return render_square_room(Pose.identity(), 256), render_square_room(GT, 256)


def test_descriptions_are_unit_vectors_per_sector(network, room):
    out = describe(network, room[0], SMALL)
    assert out.shape == (4, 1280)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-5)


def test_convention_similarity_ignores_the_yaw(network, room):
    """A quarter turn of the camera (one sector; the backbone pads circularly) changes nothing."""
    turned = np.roll(room[0], 64, axis=1)
    assert similarity(describe(network, room[0], SMALL), describe(network, turned, SMALL)) == pytest.approx(1.0, abs=1e-5)


def test_two_views_of_one_room_look_more_alike_than_a_room_and_another_scene(network, room):
    a, b = (describe(network, image, SMALL) for image in room)
    noise = np.random.default_rng(0).random(room[0].shape).astype(np.float32)
    striped = room[0].copy()
    striped[100:160] = (0.3 + 0.6 * ((np.arange(256) // 8) % 2))[None, :, None]  # other walls
    same = similarity(a, b)
    assert same == pytest.approx(similarity(b, a))
    assert same > similarity(a, describe(network, striped, SMALL)) + 0.05
    assert same > similarity(a, describe(network, noise, SMALL)) + 0.2


def test_log_odds_are_zero_above_neutral_and_capped_below():
    config = AppearanceConfig(neutral=0.6, scale=0.03, max_penalty=6.0)
    assert log_odds(0.9, config) == 0.0 and log_odds(0.6, config) == 0.0
    assert log_odds(0.57, config) == pytest.approx(-1.0)
    assert log_odds(0.0, config) == pytest.approx(-6.0)


def test_the_cue_describes_each_image_once(room, monkeypatch):
    pytest.importorskip("torch")
    import gprcli.registration.appearance as appearance

    calls = []
    real = appearance.describe
    monkeypatch.setattr(appearance, "describe", lambda *a: calls.append(1) or real(*a))
    cue = AppearanceCue(SMALL)
    first = cue.similarity(*room)
    assert cue.similarity(room[1], room[0]) == pytest.approx(first) and len(calls) == 2
    cue.similarity(room[0], room[0].copy())  # the same pixels: no new description
    assert len(calls) == 2


def test_appearance_lowers_a_weak_confidence_and_is_not_consulted_for_a_strong_one():
    config = VerifierConfig()
    weak = config.margin_offset + config.margin_scale  # geometric log-odds 1
    value, looks = confidence(weak, lambda: 0.45, config)
    assert looks == 0.45 and value == pytest.approx(1.0 / (1.0 + math.exp(-(1.0 - 5.0))))
    assert confidence(weak, lambda: 0.8, config) == (pytest.approx(confidence_from_margin(weak, config)), 0.8)

    def never():
        raise AssertionError("the appearance was consulted")

    strong = config.margin_offset + config.margin_scale * config.appearance_below
    assert confidence(strong, never, config) == (confidence_from_margin(strong, config), None)
    failing = config.margin_offset - config.margin_scale  # fails on its geometry alone
    assert confidence(failing, never, config) == (confidence_from_margin(failing, config), None)
    assert confidence(weak, None, config) == (confidence_from_margin(weak, config), None)
