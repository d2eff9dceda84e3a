"""Doors, windows and openings (W/D/O) seen in one panorama, as ZInD annotates them.

- :mod:`~gprcli.wdo.targets`: the per-column classes of a view's annotated doors, windows and openings.
- :mod:`~gprcli.wdo.model`: the detector, a small head over the GPR-Net backbone's maps that gives each
  panorama column a class (none, door, window, opening) and the distance to what it sees.
- :mod:`~gprcli.wdo.detect`: column classes and distances -> segments (kind, extent, score) with their
  floor-plane end points.
- :mod:`~gprcli.wdo.train`: the head's training on cached backbone maps of synthetic tours.
"""

from gprcli.wdo.targets import CLASSES, COLUMNS, column_labels, segment_arc

__all__ = ["CLASSES", "COLUMNS", "column_labels", "segment_arc"]
