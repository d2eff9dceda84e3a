"""The layout stage: each view's room from its floor and ceiling boundaries.

- :mod:`~gprcli.layout.boundary`: the boundaries moved onto the image's floor and ceiling edges.
- :mod:`~gprcli.layout.manhattan`: the room's wall direction, measured in the image.
- :mod:`~gprcli.layout.depth`: each column's horizon depth from both boundaries.
- :mod:`~gprcli.layout.walls`: straight walls meeting at corners, fitted to the per-column points.
- :mod:`~gprcli.layout.polygon`: the raw and the Manhattan outlines.
- :mod:`~gprcli.layout.view`: one view's :class:`Layout`, chaining the parts above.
"""

from gprcli.layout.view import POLYGONS, Layout, LayoutConfig, layout_from_boundaries

__all__ = ["POLYGONS", "Layout", "LayoutConfig", "layout_from_boundaries"]
