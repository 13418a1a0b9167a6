"""The fingertip section of a scene: the built-in O-grid (`fingertip.py`) or an own mesh file
(`imported.py`), both giving a `fingertip.FingertipMesh`."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .fingertip import FingertipMesh, build_fingertip_mesh
from .imported import read_fingertip_mesh

if TYPE_CHECKING:
    from ..scene import Fingertip


def section_mesh(ft: Fingertip, element_size: float, half: bool) -> FingertipMesh:
    """Read from `ft.mesh_file` when given, else the built-in O-grid of `element_size` (m).
    ValueError (MeshFileError for a bad file) if it cannot be meshed."""
    if ft.mesh_file is not None:
        return read_fingertip_mesh(ft.mesh_file, ft.mesh_scale, half, ft.center_x, ft.tag_map())
    return build_fingertip_mesh(ft, element_size, half)
