"""The synthetic world: rooms and homes rendered as ZInD-format tours (``gpr synth``).

- :mod:`~gprcli.data.synth.rooms`: a room's plan (complete and partial polygons, doors, windows, openings,
  furniture, lamps) and its ZInD annotation.
- :mod:`~gprcli.data.synth.homes`: the homes world, rooms joined by doors and openings.
- :mod:`~gprcli.data.synth.textures`: procedural textures and decals.
- :mod:`~gprcli.data.synth.light`: the homes world's window light, sun patches, trim and exposure.
- :mod:`~gprcli.data.synth.look`: a room's look (textures, trim, light) drawn at random.
- :mod:`~gprcli.data.synth.render`: the equirectangular renderer.
- :mod:`~gprcli.data.synth.tours`: tours rendered and written to disk (:func:`synthesize`).
"""

from gprcli.data.synth.tours import DEFAULT_WORLD, WORLDS, render_tour, synthesize, tour_id

__all__ = ["DEFAULT_WORLD", "WORLDS", "render_tour", "synthesize", "tour_id"]
