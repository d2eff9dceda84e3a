"""The boundary through openings: the open head's boundary over gaps wider than a door, the closed one
elsewhere (:mod:`gprcli.layout.openings`)."""

from __future__ import annotations

import numpy as np
import pytest

from gprcli.geometry import equirect
from gprcli.layout.openings import OpeningConfig, door_columns, gaps, through_openings
from gprcli.types import Prediction
from gprcli.wdo.detect import Segment

N = 256
HEIGHT = 2.6  # floor to ceiling, camera heights


def _square_depth(u: np.ndarray, half: float = 2.0) -> np.ndarray:
    """Horizon depth to the walls of a square room of side 2 ``half`` around the camera."""
    ray = equirect.depth_to_points(np.ones_like(u), u)  # (N, 2) unit (X, Z)
    return half / np.abs(ray).max(axis=1)


def _through(u: np.ndarray, axis: int, sign: float, lo: float, hi: float, far: float, depth: np.ndarray):
    """``depth`` with the columns whose ray crosses the wall at ``sign`` * 2 on ``axis`` between ``lo`` and
    ``hi`` (the other coordinate) running on to ``far`` on that axis: a gap in the wall."""
    ray = equirect.depth_to_points(np.ones_like(u), u)
    out = depth.copy()
    toward = ray[:, axis] * sign > 0
    at_wall = np.where(toward, 2.0 / np.maximum(np.abs(ray[:, axis]), 1e-9), np.inf)
    other = ray[:, 1 - axis] * at_wall
    inside = toward & (other > lo) & (other < hi) & np.isclose(at_wall, depth)
    out[inside] = far / np.abs(ray[inside, axis])
    return out, inside


def _prediction(closed: np.ndarray, opened: np.ndarray, u: np.ndarray) -> Prediction:
    def rows(depth):
        return (equirect.depth_to_boundary_v(depth, HEIGHT - 1.0, floor=False),
                equirect.depth_to_boundary_v(depth, 1.0, floor=True))

    (cc, cf), (oc, of) = rows(closed), rows(opened)
    two = np.stack
    return Prediction(u=u, ceiling_v=two([cc, cc]), floor_v=two([cf, cf]), correspondence=two([u, u]),
                      covisibility=np.ones((2, u.size)), open_ceiling_v=two([oc, oc]), open_floor_v=two([of, of]))


@pytest.fixture(scope="module")
def room():
    """A square room with a 1.6 wide opening onto a space beyond its +Z wall and a 0.5 wide open door in
    its -X wall that the open head also runs through."""
    u = equirect.column_centres(N)
    closed = _square_depth(u)
    opened, opening = _through(u, 1, 1.0, -0.8, 0.8, 5.0, closed)
    opened, door = _through(u, 0, -1.0, -0.25, 0.25, 4.0, opened)
    return u, closed, opened, opening, door


def test_gaps_are_found_with_their_widths(room):
    u, closed, opened, opening, door = room
    pred = _prediction(closed, opened, u)
    found = sorted(gaps(u, pred.floor_v[0], pred.open_floor_v[0]), key=lambda g: -g[1])
    assert len(found) == 2
    (run_a, width_a), (run_b, width_b) = found
    np.testing.assert_array_equal(np.sort(run_a), np.flatnonzero(opening))
    np.testing.assert_array_equal(np.sort(run_b), np.flatnonzero(door))
    # Measured between the closed boundary's points beside the run: the gap to within a column.
    assert width_a == pytest.approx(1.6, abs=2.5 * 2 * np.pi / N)
    assert width_b == pytest.approx(0.5, abs=2.5 * 2 * np.pi / N)


def test_the_opening_is_seen_through_and_the_door_stays_closed(room):
    u, closed, opened, opening, door = room
    pred = _prediction(closed, opened, u)
    out = through_openings(pred)
    np.testing.assert_array_equal(out.floor_v[:, opening], pred.open_floor_v[:, opening])
    np.testing.assert_array_equal(out.ceiling_v[:, opening], pred.open_ceiling_v[:, opening])
    np.testing.assert_array_equal(out.floor_v[:, ~opening], pred.floor_v[:, ~opening])
    assert not np.array_equal(pred.open_floor_v[:, door], pred.floor_v[:, door])
    # A wider door limit closes the opening too; none runs through the door as well.
    wide = through_openings(pred, OpeningConfig(min_width=2.0))
    np.testing.assert_array_equal(wide.floor_v, pred.floor_v)
    none = through_openings(pred, OpeningConfig(min_width=0.0))
    np.testing.assert_array_equal(none.floor_v, pred.open_floor_v)


def test_a_gap_a_detected_door_covers_stays_closed_whatever_its_width(room):
    u, closed, opened, opening, door = room
    pred = _prediction(closed, opened, u)
    columns = np.flatnonzero(opening)
    # A door segment over the opening's columns (a detector's Segment: start and width in u), in view A only.
    segment = Segment("door", float(u[columns].min()), float(u[columns].max() - u[columns].min()), 0.9)
    np.testing.assert_array_equal(door_columns(u, [segment])[opening].mean(), (opening.sum() - 1) / opening.sum())
    out = through_openings(pred, OpeningConfig(min_width=0.0), doors=([segment], []))
    np.testing.assert_array_equal(out.floor_v[0, opening], pred.floor_v[0, opening])
    np.testing.assert_array_equal(out.floor_v[1, opening], pred.open_floor_v[1, opening])
    np.testing.assert_array_equal(out.floor_v[0, door], pred.open_floor_v[0, door])  # no door detected there
    # A door across the seam covers columns at both ends of u.
    seam = door_columns(u, [Segment("door", 0.99, 0.02, 0.9)])
    assert seam[0] and seam[-1] and seam.sum() == np.sum((u >= 0.99) | (u < 0.01))


def test_a_prediction_without_an_open_boundary_is_unchanged(room):
    u, closed, _, _, _ = room
    pred = _prediction(closed, closed, u)
    plain = Prediction(u=u, ceiling_v=pred.ceiling_v, floor_v=pred.floor_v, correspondence=pred.correspondence,
                       covisibility=pred.covisibility)
    assert through_openings(plain) is plain
    assert gaps(u, pred.floor_v[0], pred.open_floor_v[0]) == []
