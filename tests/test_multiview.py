"""Ranked registration of many views: which pairs come first and when it may stop."""

from types import SimpleNamespace

import numpy as np

from gprcli.geometry.pose import Pose
from gprcli.multiview import StopRule, Tally, pair_order
from gprcli.registration import Registration


def registered(confidence: float) -> SimpleNamespace:
    return SimpleNamespace(registration=Registration("ok", Pose.identity(), confidence=confidence))


def refused() -> SimpleNamespace:
    return SimpleNamespace(registration=Registration.failed("undecided", "auto"))


def enough(estimates: dict, v: int, remaining: list, rule: StopRule = StopRule()) -> bool:
    """Whether ranked registration may stop after ``estimates`` with ``remaining`` pairs untried."""
    tally = Tally(v, rule)
    for (i, j), est in estimates.items():
        tally.add(i, j, est.registration)
    return tally.enough(remaining)


# Only the registered pairs per view decide: no view settled by a failure, none given up, no pair skipped.
PLAIN = StopRule(max_failed=None, skip_settled=False, max_tries=None)


def test_enough_needs_every_view_joined_by_confident_registrations():
    # Four views: 0-1 and 1-2 confident, 3 only through a weak one.
    estimates = {(0, 1): registered(0.95), (1, 2): registered(0.99), (2, 3): registered(0.6)}
    assert not enough(estimates, 4, [], PLAIN)
    estimates[(0, 3)] = registered(0.92)
    # Joined, but views 0 and 2 are in two registered pairs and 3 pairs remain for them.
    assert not enough(estimates, 4, [(0, 2)], PLAIN)
    assert enough(estimates, 4, [(0, 2)], StopRule(min_registered=2))  # two are enough at 2
    estimates[(0, 2)] = registered(0.97)
    estimates[(1, 3)] = registered(0.97)
    assert enough(estimates, 4, [], PLAIN)  # every view in three registered pairs
    estimates[(1, 3)] = refused()
    assert not enough(estimates, 4, [(1, 3)], PLAIN)
    assert enough(estimates, 4, [(1, 3)])  # by default a failed pair settles its views
    assert enough(estimates, 4, [], PLAIN)  # its pairs ran out: nothing more to try


def test_pair_order_puts_the_pairs_with_most_matches_first(monkeypatch):
    import gprcli.registration.sift as sift

    shared = {(0, 1): 5, (0, 2): 40, (1, 2): 12}
    features = [np.array([0]), np.array([1]), np.array([2])]
    monkeypatch.setattr(sift, "match_features",
                        lambda a, b, config: [None] * shared[(int(a[0]), int(b[0]))])
    matched = {}
    assert pair_order(features, SimpleNamespace(sift_config=None), matched) == [(0, 2), (1, 2), (0, 1)]
    assert {pair: len(m) for pair, m in matched.items()} == shared  # kept for the pairs' registration
    assert pair_order([None, None], SimpleNamespace(sift_config=None)) == [(0, 1)]


def test_a_view_that_keeps_failing_is_settled_after_max_failed():
    tally = Tally(3, StopRule(min_registered=2, max_failed=2))
    tally.add(0, 1, registered(0.95).registration)
    tally.add(0, 2, registered(0.95).registration)
    tally.add(1, 2, refused().registration)
    assert not tally.settled(1) and not tally.enough([(1, 3)])
    tally.add(1, 2, refused().registration)  # its second failure
    assert tally.settled(1) and tally.settled(2)  # 2 also: two registered pairs
    assert tally.enough([(1, 2)])


def test_pairs_of_settled_joined_views_are_skipped_only_with_skip_settled():
    for skip in (False, True):
        tally = Tally(4, StopRule(min_registered=1, skip_settled=skip))
        tally.add(0, 1, registered(0.95).registration)
        tally.add(2, 3, registered(0.95).registration)
        assert tally.needed(0, 2)  # two groups not joined yet: the pair may join them
        tally.add(1, 2, registered(0.95).registration)
        assert tally.needed(0, 3) is not skip  # joined and settled: nothing to add
        tally.add(0, 2, registered(0.5).registration)
        assert tally.needed(1, 3) is not skip


def test_a_view_that_does_not_join_is_given_up_after_max_tries():
    tally = Tally(4, StopRule(min_registered=1, max_tries=2))
    tally.add(0, 1, registered(0.95).registration)
    tally.add(1, 2, registered(0.95).registration)
    tally.add(0, 3, refused().registration)
    assert not tally.given_up(3) and tally.needed(1, 3) and not tally.enough([(1, 3), (2, 3)])
    tally.add(1, 3, registered(0.6).registration)  # registered, but not confidently enough to join
    assert tally.given_up(3) and not tally.needed(2, 3)
    assert tally.enough([(2, 3)])  # registration no longer waits for it
    joined = Tally(2, StopRule(max_tries=1))
    joined.add(0, 1, registered(0.95).registration)
    assert not joined.given_up(1)  # a joined view is never given up


def test_a_pair_that_raises_ends_the_reconstruction_with_its_error_not_an_abort():
    """The views' helper thread may be inside ONNX Runtime when a pair raises; the error must reach the
    caller and the process exit with it (an interpreter that exits during such a run aborts: SIGABRT)."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    code = (
        "from gprcli.errors import GeometryError\n"
        "from gprcli.estimate import Estimator\n"
        "from gprcli.pipeline import reconstruct_files\n"
        "estimator = Estimator('auto')\n"
        "def fail(*args, **kwargs):\n"
        "    raise GeometryError('this pair cannot be registered')\n"
        "estimator.estimate = fail\n"
        "paths = [f'examples/pair{i}/{side}.jpg' for i in (1, 2, 3) for side in 'ab']\n"
        "reconstruct_files(paths, estimator)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "GeometryError: this pair cannot be registered" in proc.stderr


def test_pairs_registered_ahead_give_the_same_reconstruction_as_one_at_a_time(monkeypatch):
    """With the next pairs started on threads (PAIRS_AHEAD), ranked registration keeps the same pairs, in
    the same order, with the same poses and plan as one pair at a time; a pair started and then not needed
    is dropped."""
    from pathlib import Path

    import gprcli.multiview as multiview
    from gprcli.estimate import Estimator
    from gprcli.pipeline import read_inputs

    examples = Path(__file__).resolve().parents[1] / "examples"
    paths = [examples / f"pair{i}" / f"{side}.jpg" for i in (1, 2, 3) for side in "ab"]
    estimator = Estimator("auto")
    images, full = read_inputs(paths, estimator)
    index = {id(image): k for k, image in enumerate(images)}
    estimate, calls = estimator.estimate, []

    def recorded(image_a, image_b, *args, **kwargs):
        calls.append((index[id(image_a)], index[id(image_b)]))
        return estimate(image_a, image_b, *args, **kwargs)

    monkeypatch.setattr(estimator, "estimate", recorded)
    results = {}
    for width in (1, 2):
        monkeypatch.setattr(multiview, "PAIRS_AHEAD", width)
        calls.clear()
        results[width] = (multiview.reconstruct(images, estimator, full_images=full, partial=True), set(calls))
    (one, one_calls), (two, two_calls) = results[1], results[2]
    assert list(two.estimates) == list(one.estimates) and one_calls == set(one.estimates)
    assert two_calls >= one_calls
    for a, b in zip(one.poses, two.poses, strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            assert a.rotation_deg == b.rotation_deg
            np.testing.assert_array_equal(a.translation, b.translation)
    np.testing.assert_array_equal(one.plan.polygon, two.plan.polygon)
