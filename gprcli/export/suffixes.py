"""The output files' suffixes, apart from their writers, so that checking a path imports no writer
(trimesh and ezdxf take most of a second to import)."""

from __future__ import annotations

# Mesh suffixes and the trimesh file type each writes (gprcli.export.mesh).
MESH_FORMATS = {".obj": "obj", ".glb": "glb", ".ply": "ply"}
IFC_SUFFIX = ".ifc"

__all__ = ["IFC_SUFFIX", "MESH_FORMATS"]
