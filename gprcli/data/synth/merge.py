"""Spaces of a home joined by an opening, annotated as ZInD annotates them: one complete room.

In ZInD a hallway that opens onto a living area, or a kitchen open to its dining room, is a partial room of
the same complete room, and every view's visible layout (``layout_visible``) runs on through the opening
into the space beyond; only a door closes a room. The homes world renders each space on its own, with the
space behind an opening seen through it (:class:`gprcli.data.synth.render.Portal`). This module leaves the
rendering as it is and changes the annotation only: the spaces of a group joined by openings become the
partial rooms of one complete room whose outline is their union with the passage through the wall between
them, each view's visible layout is what its camera sees of that outline, and each partial room's own
layout (``layout_raw``) lists the opening on it. Closets stay rooms of their own, as ZInD's do.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import Polygon
from shapely.ops import unary_union

from gprcli.data.synth.homes import Home
from gprcli.data.synth.rooms import Room, WallFeature, feature_segments
from gprcli.geometry.polygon import from_shapely, largest_polygon

_NEVER_MERGED = ("closet",)  # a closet is a room of its own in ZInD, whatever its doorway


def opening_groups(home: Home) -> list[list[int]]:
    """The home's spaces grouped by the openings that join them (closets never joined), each group in
    room order, the groups in the order of their first room."""
    parent = list(range(len(home.rooms)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for link in home.links:
        feature = home.rooms[link.a].features[link.feature_a]
        if feature.kind != "opening" or {home.kinds[link.a], home.kinds[link.b]} & set(_NEVER_MERGED):
            continue
        parent[root(link.b)] = root(link.a)
    groups: dict[int, list[int]] = {}
    for i in range(len(home.rooms)):
        groups.setdefault(root(i), []).append(i)
    return sorted(groups.values(), key=lambda g: g[0])


def _segment(room: Room, feature: WallFeature) -> np.ndarray:
    (segment,) = [s for f, s in feature_segments(room) if f is feature]
    return segment


def merged_room(home: Home, group: list[int]) -> tuple[Room, dict]:
    """The spaces of ``group`` as one complete room, and the keyword arguments of
    :func:`~gprcli.data.synth.rooms.pano_annotations` that annotate it.

    The outline is the union of the spaces' outlines and of each opening's passage (the quadrilateral
    between its two faces); the doors, windows and openings on that outline are the spaces', less the
    openings that join them, which go to the partial rooms' own layouts (``internal``), as does a space's
    own line between two partial rooms (its ``cut``). Cameras keep their space's height and label.
    """
    rooms = [home.rooms[i] for i in group]
    if len(rooms) == 1:
        return rooms[0], {}
    members = set(group)
    joins = [link for link in home.links if link.a in members and link.b in members
             and home.rooms[link.a].features[link.feature_a].kind == "opening"]
    joining = {(link.a, link.feature_a) for link in joins} | {(link.b, link.feature_b) for link in joins}
    passages, internal = [], []
    for link in joins:
        fa, fb = home.rooms[link.a].features[link.feature_a], home.rooms[link.b].features[link.feature_b]
        sa, sb = _segment(home.rooms[link.a], fa), _segment(home.rooms[link.b], fb)
        # The two faces run in opposite directions round their rooms: sa[1] faces sb[0].
        passages.append(Polygon([sa[0], sa[1], sb[0], sb[1]]).buffer(0))
        internal += [(fa, sa), (fb, sb)]
    items = []
    for i, room in zip(group, rooms, strict=True):
        index = {id(f): j for j, f in enumerate(room.features)}
        items += [(f, s) for f, s in feature_segments(room) if (i, index[id(f)]) not in joining]
        if room.cut is not None:
            internal.append((WallFeature("opening", -1, 0.0, 0.0, 0.0, room.ceiling), room.cut))
    eps = 1e-7  # closes the hairline seams between outlines that only share an edge
    union = unary_union([Polygon(r.complete) for r in rooms] + passages)
    union = union.buffer(eps, join_style="mitre").buffer(-eps, join_style="mitre")
    outline = largest_polygon(union)
    complete = from_shapely(Polygon(outline.exterior).simplify(1e-6, preserve_topology=True))

    partials, camera_partial, ceilings, labels = [], [], [], []
    for room in rooms:
        camera_partial += [len(partials) + int(k) for k in room.camera_partial]
        ceilings += [room.ceiling] * len(room.cameras)
        labels += [room.label] * len(room.cameras)
        partials += list(room.partials)
    cameras = [r.cameras.reshape(-1, 2) for r in rooms]
    main = rooms[0]
    merged = Room(
        complete=complete, partials=partials, cut=None, ceiling=main.ceiling, camera_m=main.camera_m,
        cameras=np.concatenate(cameras), yaws_deg=np.concatenate([r.yaws_deg for r in rooms]),
        camera_partial=np.asarray(camera_partial, dtype=int), label=main.label,
    )
    return merged, {"items": items, "internal": internal, "ceilings": ceilings, "labels": labels}
