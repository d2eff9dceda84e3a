"""Column classes -> doors, windows and openings: segments of a panorama, then of a view's plan.

:func:`segments_from_probabilities` takes the detector's per-column class probabilities and returns each
run of columns whose most likely class is a door, window or opening (cyclic: a run may cross the seam),
as a :class:`Segment` with its u extent and its mean probability of that class. :func:`place_on_layout`
puts a segment's two ends on a view's floor polygon (the first wall point along the ray at each end),
which gives the floor-plane end points ZInD annotates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gprcli.geometry import equirect
from gprcli.wdo.targets import CLASSES

# Shortest run of columns kept as a segment: 2 of 128 columns (5.6 deg; a 0.8 m door 8 m away).
MIN_COLUMNS = 2


@dataclass(frozen=True)
class Segment:
    """A door, window or opening seen in one panorama.

    Attributes:
        kind: "door", "window" or "opening".
        start: u of its first edge; it covers u in start + [0, width], cyclic.
        width: its extent in u, in (0, 1).
        score: the mean probability of ``kind`` over its columns.
        points: (2, 2) its end points (X, Z) on the floor plane from the detector's own distances
            (:func:`line_ends`), in the order of u; None where not known.
    """

    kind: str
    start: float
    width: float
    score: float
    points: np.ndarray | None = field(default=None, compare=False, repr=False)

    @property
    def ends(self) -> np.ndarray:
        """(2,) u of its two edges, in [0, 1)."""
        return equirect.wrap_u(np.array([self.start, self.start + self.width]))


def segments_from_probabilities(probabilities: np.ndarray, distance: np.ndarray | None = None,
                                min_columns: int = MIN_COLUMNS) -> list[Segment]:
    """(K, N) class probabilities per column (K = len(CLASSES), column c centred at u = (c + 0.5) / N) ->
    segments, ordered by start; with ``distance`` (N,) (the detector's, camera heights) each gets its end
    points (:func:`line_ends`)."""
    probabilities = np.asarray(probabilities, dtype=np.float64)
    k, n = probabilities.shape
    if k != len(CLASSES):
        raise ValueError(f"expected {len(CLASSES)} classes, got {k}")
    labels = probabilities.argmax(axis=0)
    if np.all(labels == labels[0]):
        runs = [] if labels[0] == 0 else [(0, n)]
    else:
        first = int(np.flatnonzero(labels != labels[-1])[0])  # start where a run begins, not mid-run
        order = (np.arange(n) + first) % n
        changes = np.flatnonzero(np.diff(labels[order])) + 1
        bounds = np.concatenate([[0], changes, [n]])
        runs = [(int(order[a]), int(b - a)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    out = []
    for start, length in runs:
        cls = int(labels[start])
        if cls == 0 or length < min_columns:
            continue
        cols = (start + np.arange(length)) % n
        points = None
        if distance is not None:
            points = line_ends((cols + 0.5) / n, np.asarray(distance, dtype=np.float64)[cols], start / n, length / n)
        out.append(Segment(CLASSES[cls], start / n, length / n, float(probabilities[cls, cols].mean()), points))
    return sorted(out, key=lambda s: s.start)


def line_ends(u: np.ndarray, distance: np.ndarray, start: float, width: float) -> np.ndarray | None:
    """The end points (2, 2) of a straight segment seen in columns ``u`` at floor-plane ``distance``: the
    line through the columns' points (total least squares), cut by the rays of its two edges (u = start
    and start + width); None where the line is unusable (fewer than two finite points, an edge ray parallel
    to it or meeting it behind the camera)."""
    points = equirect.depth_to_points(distance, u)
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) < 2:
        return None
    centre = points.mean(axis=0)
    direction = np.linalg.svd(points - centre)[2][0]
    reach = 1e3 * (1.0 + float(np.abs(points).max()))  # the line, as a segment longer than any room
    ends = ray_hit(np.stack([centre - reach * direction, centre + reach * direction]),
                   np.array([start, start + width]))
    return None if np.isnan(ends).any() else ends


def ray_hit(polygon: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(M,) panorama u -> (M, 2) the first point (X, Z) of ``polygon`` (K, 2), camera at the origin, along
    each column's floor ray; NaN where the ray meets no edge. A two-vertex ``polygon`` is one segment."""
    u = equirect.wrap_u(np.asarray(u, dtype=np.float64))
    d = equirect.depth_to_points(np.ones(u.shape), u)  # (M, 2) floor direction (X, Z)
    a = np.asarray(polygon, dtype=np.float64)
    e = np.roll(a, -1, axis=0) - a  # (K, 2) edges a + s e, s in [0, 1]
    # Solve t d = a + s e for each ray and edge: [d, -e] [t, s] = a.
    det = d[:, None, 0] * (-e[None, :, 1]) - d[:, None, 1] * (-e[None, :, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (a[None, :, 0] * (-e[None, :, 1]) - a[None, :, 1] * (-e[None, :, 0])) / det
        s = (d[:, None, 0] * a[None, :, 1] - d[:, None, 1] * a[None, :, 0]) / det
    valid = (np.abs(det) > 1e-12) & (t > 1e-9) & (s >= -1e-9) & (s <= 1 + 1e-9)
    t = np.where(valid, t, np.inf)
    best = t.min(axis=1)
    out = d * best[:, None]
    out[~np.isfinite(best)] = np.nan
    return out


def place_on_layout(segment: Segment, polygon: np.ndarray) -> np.ndarray:
    """(2, 2) the floor-plane end points (X, Z) of ``segment`` on a view's plan ``polygon`` (its own camera
    frame, camera-height units): where the rays of its two edges first meet the plan."""
    return ray_hit(polygon, segment.ends)


def detect(detector, backbone, images: list[np.ndarray]) -> list[list[Segment]]:
    """Doors, windows and openings of panoramas at the network's input size ((H, W, 3) float RGB in
    [0, 1]), with the W/D/O ``detector`` (:class:`gprcli.wdo.model.WDONet`) over ``backbone``'s maps (the
    GPR-Net backbone it was trained on)."""
    import torch

    from gprcli.wdo.model import TAPS

    if not images:
        return []
    batch = torch.stack([torch.from_numpy(np.ascontiguousarray(im, dtype=np.float32)).permute(2, 0, 1)
                         for im in images])
    with torch.no_grad():
        maps = backbone.taps(batch, TAPS)
    return detect_maps(detector, maps)


def detect_maps(detector, maps: list) -> list[list[Segment]]:
    """:func:`detect` from the backbone's maps (:data:`gprcli.wdo.model.TAPS`, batch first), as
    :func:`gprcli.model.gprnet.predict_with_taps` gives them."""
    import torch

    with torch.no_grad():
        logits, log_distance = detector.eval()(maps)
        probabilities = torch.softmax(logits, dim=1).numpy()
        distance = torch.exp(log_distance).numpy()
    return [segments_from_probabilities(p, d) for p, d in zip(probabilities, distance, strict=True)]
