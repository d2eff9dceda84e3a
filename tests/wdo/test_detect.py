import numpy as np
import pytest

from gprcli.metrics import arc_iou, wdo_matches, wdo_scores
from gprcli.wdo.detect import Segment, line_ends, place_on_layout, ray_hit, segments_from_probabilities
from gprcli.wdo.targets import CLASSES, column_labels, column_targets, ordered_ends


def one_hot(labels: np.ndarray) -> np.ndarray:
    p = np.full((len(CLASSES), len(labels)), 0.05)
    p[labels, np.arange(len(labels))] = 0.85
    return p


def test_segments_round_trip_the_column_labels_across_the_seam():
    labels = np.zeros(128, dtype=np.int64)
    labels[[126, 127, 0, 1, 2]] = 1  # a door across the seam
    labels[40:50] = 2
    labels[60] = 3  # one column: shorter than MIN_COLUMNS
    segs = segments_from_probabilities(one_hot(labels))
    assert [(s.kind, s.start * 128, s.width * 128) for s in segs] == [("window", 40, 10), ("door", 126, 5)]
    assert segs[0].score == pytest.approx(0.85)


def test_all_one_class():
    assert segments_from_probabilities(one_hot(np.zeros(64, dtype=np.int64))) == []
    (seg,) = segments_from_probabilities(one_hot(np.full(64, 3)))
    assert (seg.kind, seg.start, seg.width) == ("opening", 0.0, 1.0)


def test_ray_hit_and_place_on_layout_in_a_square_room():
    square = np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]])
    assert np.allclose(ray_hit(square, np.array([0.5, 0.75])), [[0.0, 2.0], [2.0, 0.0]])
    seg = Segment("door", 0.5 - 0.0625, 0.125, 0.9)  # 45 deg centred straight ahead
    ends = place_on_layout(seg, square)
    assert np.allclose(ends, [[-2 * np.tan(np.pi / 8), 2.0], [2 * np.tan(np.pi / 8), 2.0]])
    assert np.isnan(ray_hit(np.array([[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]), np.array([0.0]))).all()


def test_detected_labels_match_the_annotation_they_came_from():
    seen = {"door": np.array([[[-1.0, 2.0], [1.0, 2.0]]]), "window": np.array([[[2.0, 1.0], [2.0, -1.0]]]),
            "opening": np.zeros((0, 2, 2))}
    found = segments_from_probabilities(one_hot(column_labels(seen, 128)))
    assert sorted(k for _, k, _ in wdo_matches(found, seen)) == ["door", "window"]
    scores = wdo_scores([found], [seen])
    assert scores["precision"] == scores["recall"] == 1.0
    wrong = [Segment("window", s.start, s.width, s.score) if s.kind == "door" else s for s in found]
    scores = wdo_scores([wrong], [seen])
    assert scores["door_recall"] == 0.0 and scores["window_precision"] == 0.5 and scores["window_recall"] == 1.0


def test_arc_iou_known_values():
    assert arc_iou((0.9, 0.2), (0.95, 0.2)) == pytest.approx(0.6)  # across the seam
    assert arc_iou((0.1, 0.1), (0.15, 0.1)) == pytest.approx(1 / 3)
    assert arc_iou((0.1, 0.1), (0.5, 0.1)) == 0.0
    assert arc_iou((0.2, 0.1), (0.2, 0.1)) == pytest.approx(1.0)


def test_the_detectors_distances_give_the_segments_end_points():
    # A door 1.6 wide, 2.5 ahead and off to the right, and a window behind the camera across the seam.
    seen = {"door": np.array([[[0.4, 2.5], [2.0, 2.5]]]), "window": np.array([[[1.0, -3.0], [-1.0, -3.0]]])}
    labels, distance = column_targets(seen, 512)
    found = {s.kind: s for s in segments_from_probabilities(one_hot(labels), distance)}
    for kind in ("door", "window"):
        truth = ordered_ends(seen[kind][0])
        # The ends lie on the right line; the columns quantise where along it (half a column).
        assert np.linalg.norm(found[kind].points - truth, axis=1).max() < 0.05
    assert line_ends(np.array([0.5]), np.array([2.0]), 0.49, 0.02) is None  # one point: no line
