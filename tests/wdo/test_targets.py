import numpy as np

from gprcli.geometry import equirect
from gprcli.wdo.targets import CLASSES, column_labels, ordered_ends, point_u, segment_arc


def test_convention_point_u_straight_ahead_is_the_image_centre():
    # +Z (straight ahead) is longitude 0, the centre column; +X (right) is a quarter turn further.
    assert point_u(np.array([0.0, 1.0])) == 0.5
    assert np.isclose(point_u(np.array([1.0, 0.0])), 0.75)
    assert np.isclose(point_u(np.array([-1.0, 0.0])), 0.25)


def test_segment_arc_is_the_shorter_arc_in_either_order():
    seg = np.array([[-1.0, 2.0], [1.0, 2.0]])  # a door 2 ahead, 2 wide
    start, width = segment_arc(seg)
    expected = 2 * np.arctan(0.5) / (2 * np.pi)
    assert np.isclose(width, expected)
    assert np.isclose(start, 0.5 - expected / 2)
    assert np.allclose(segment_arc(seg[::-1]), (start, width))
    assert np.allclose(ordered_ends(seg[::-1]), seg)


def test_segment_arc_across_the_seam():
    seg = np.array([[1.0, -2.0], [-1.0, -2.0]])  # behind the camera: u near 0 and 1
    start, width = segment_arc(seg)
    assert start > 0.9 and np.isclose(equirect.wrap_u(start + width), 1 - start)


def test_column_labels_paint_the_columns_inside_each_arc():
    seen = {"door": np.array([[[-1.0, 2.0], [1.0, 2.0]]]), "window": np.array([[[2.0, 1.0], [2.0, -1.0]]]),
            "opening": np.zeros((0, 2, 2))}
    labels = column_labels(seen, 128)
    u = equirect.column_centres(128)
    door = np.abs(u - 0.5) < np.arctan(0.5) / (2 * np.pi)
    window = np.abs(u - 0.75) < np.arctan(0.5) / (2 * np.pi)
    assert np.all(labels[door] == CLASSES.index("door"))
    assert np.all(labels[window] == CLASSES.index("window"))
    assert np.all(labels[~door & ~window] == 0)


def test_a_door_beyond_an_opening_keeps_its_columns():
    seen = {"opening": np.array([[[-2.0, 2.0], [2.0, 2.0]]]), "door": np.array([[[-0.5, 4.0], [0.5, 4.0]]])}
    labels = column_labels(seen, 128)
    assert labels[64] == CLASSES.index("door")  # u = 0.504, straight ahead
    assert labels[54] == CLASSES.index("opening")
