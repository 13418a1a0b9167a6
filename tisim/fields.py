"""Scene-file fields with their metadata (description, SI unit, bounds), shared by the scene's
blocks (`tisim.scene`) and the material laws (`tisim.materials`); read by the validator and the
JSON schema."""

from __future__ import annotations

import copy
from dataclasses import field


def spec(
    doc: str,
    unit: str = "",
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
) -> dict:
    """Field metadata: description, SI unit and optional bounds (open or closed), read by the
    validator and the JSON schema."""
    return {"doc": doc, "unit": unit, "lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open}


def param(default, doc, unit="", **bounds):
    """A scalar field with metadata; `default=...` (Ellipsis) means required."""
    if default is ...:
        return field(metadata=spec(doc, unit, **bounds))
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda d=default: copy.deepcopy(d), metadata=spec(doc, unit, **bounds))
    return field(default=default, metadata=spec(doc, unit, **bounds))
