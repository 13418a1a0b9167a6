"""JSON Schema (draft 2020-12) of scene files, generated from the dataclasses in scene.py.

    tisim schema > docs/scene.schema.json

Editors (e.g. VS Code with the YAML extension: `# yaml-language-server: $schema=...`) use
it to complete and check scene keys. It covers what one key can say (types, units, bounds,
allowed values, unknown keys); the checks across keys (layer stack, bone inside, bubbles
apart, vibration settings) stay in `scene.check_geometry`, which `tisim validate` runs.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from typing import Literal, Union

from . import scene as S

_ITEMS = {key: tp for key, tp in S._LIST_ITEM_TYPES.items()}


def _describe(meta: dict) -> dict:
    out = {}
    doc = meta.get("doc", "")
    if doc:
        out["description"] = doc + (f" [{meta['unit']}]" if meta.get("unit") else "")
    return out


def _number(meta: dict, integer: bool = False) -> dict:
    out = {"type": "integer" if integer else "number"}
    if meta.get("lo") is not None:
        out["exclusiveMinimum" if meta.get("lo_open") else "minimum"] = meta["lo"]
    if meta.get("hi") is not None:
        out["exclusiveMaximum" if meta.get("hi_open") else "maximum"] = meta["hi"]
    return out


def _type(tp, meta: dict, owner=None, name=None, defs=None) -> dict:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is Union and type(None) in args:
        inner = [a for a in args if a is not type(None)]
        sub = _type(inner[0] if len(inner) == 1 else Union[tuple(inner)], meta, owner, name, defs)
        return {"anyOf": [sub, {"type": "null"}]}
    if tp is S.MooneyRivlin:
        return {"$ref": "#/$defs/MooneyRivlin"}
    if tp is S.Material or (origin is Union and set(args) == set(S.MATERIAL_MODELS.values())):
        return {"oneOf": [{"$ref": f"#/$defs/{cls.__name__}"} for cls in S.MATERIAL_MODELS.values()]}
    if origin is Literal:
        return {"enum": list(args)}
    if dataclasses.is_dataclass(tp):
        _object(tp, defs)
        return {"$ref": f"#/$defs/{tp.__name__}"}
    if tp is float:
        return _number(meta)
    if tp is int:
        return _number(meta, integer=True)
    if tp is bool:
        return {"type": "boolean"}
    if tp is str:
        return {"type": "string"}
    if tp is list:
        item = _ITEMS.get((owner, name))
        if item is float:
            return {"type": "array", "items": _number(meta)}
        if item is not None:
            return {"type": "array", "items": _type(item, {}, defs=defs)}
        point = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
        return {"anyOf": [point, {"type": "array", "items": point}]}
    raise TypeError(f"no JSON Schema for {tp}")


def _object(cls, defs: dict) -> None:
    if cls.__name__ in defs:
        return
    defs[cls.__name__] = {}  # placeholder against recursion
    hints = typing.get_type_hints(cls)
    props, required = {}, []
    for f in dataclasses.fields(cls):
        if f.name == "source":
            continue
        prop = _type(hints[f.name], f.metadata, cls, f.name, defs)
        prop.update(_describe(f.metadata))
        if f.default is not dataclasses.MISSING and isinstance(f.default, (int, float, str, bool)):
            prop["default"] = f.default
        props[f.name] = prop
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            required.append(f.name)
    out = {"type": "object", "properties": props, "additionalProperties": False}
    if cls.__doc__:
        out["description"] = " ".join(cls.__doc__.split())
    if required:
        out["required"] = required
    defs[cls.__name__] = out


def json_schema() -> dict:
    """The scene schema as a dict: the `Scene` object at the top, nested dataclasses and materials in `$defs`."""
    defs: dict = {}
    for cls in S.MATERIAL_MODELS.values():
        _object(cls, defs)
    _object(S.Scene, defs)
    top = defs.pop("Scene")
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://tisim.invalid/scene.schema.json",
        "title": "tisim scene",
        **top,
        "$defs": dict(sorted(defs.items())),
    }


def schema_text() -> str:
    """`json_schema()` as indented JSON text with a trailing newline (what `tisim schema` prints)."""
    return json.dumps(json_schema(), indent=2) + "\n"
