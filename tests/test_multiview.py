"""Ranked registration of many views: which pairs come first and when it may stop."""

from types import SimpleNamespace

import numpy as np

from gprcli.geometry.pose import Pose
from gprcli.multiview import enough, pair_order
from gprcli.registration import Registration


def registered(confidence: float) -> SimpleNamespace:
    return SimpleNamespace(registration=Registration("ok", Pose.identity(), confidence=confidence))


def refused() -> SimpleNamespace:
    return SimpleNamespace(registration=Registration.failed("undecided", "auto"))


def test_enough_needs_every_view_joined_by_confident_registrations():
    # Four views: 0-1 and 1-2 confident, 3 only through a weak one.
    estimates = {(0, 1): registered(0.95), (1, 2): registered(0.99), (2, 3): registered(0.6)}
    assert not enough(estimates, 4, [])
    estimates[(0, 3)] = registered(0.92)
    # Joined, but views 0 and 2 are in two registered pairs and 3 pairs remain for them.
    assert not enough(estimates, 4, [(0, 2)])
    assert enough(estimates, 4, [(0, 2)], min_registered=2)  # two are enough at 2
    estimates[(0, 2)] = registered(0.97)
    estimates[(1, 3)] = registered(0.97)
    assert enough(estimates, 4, [])  # every view in three registered pairs
    estimates[(1, 3)] = refused()
    assert not enough(estimates, 4, [(1, 3)])
    assert enough(estimates, 4, [])  # its pairs ran out: nothing more to try


def test_pair_order_puts_the_pairs_with_most_matches_first(monkeypatch):
    import gprcli.registration.sift as sift

    shared = {(0, 1): 5, (0, 2): 40, (1, 2): 12}
    features = [np.array([0]), np.array([1]), np.array([2])]
    monkeypatch.setattr(sift, "match_features",
                        lambda a, b, config: [None] * shared[(int(a[0]), int(b[0]))])
    assert pair_order(features, SimpleNamespace(sift_config=None)) == [(0, 2), (1, 2), (0, 1)]
    assert pair_order([None, None], SimpleNamespace(sift_config=None)) == [(0, 1)]
