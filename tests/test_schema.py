"""`tisim validate` and the published JSON Schema of scene files."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from tisim.scene import parse_yaml
from tisim.schema import schema_text

from conftest import SCENES
from test_cli import tisim

SCHEMA_FILE = Path(__file__).resolve().parents[1] / "docs" / "scene.schema.json"
BROKEN = {
    "typo.yaml": ("gas:\n  gama: 1.4\n", "gas.gama: unknown key (did you mean 'gamma'?)"),
    "gamma.yaml": ("gas:\n  gamma: 1.0\n", "gas.gamma: expected > 1"),
    "thickness.yaml": (
        "fingertip:\n  layers:\n    outer_skin:\n      thickness: -1.0e-4\n",
        "fingertip.layers.outer_skin.thickness: expected > 0",
    ),
    "overlap.yaml": (
        "bubbles:\n  - {shape: dome, center_x: 0.0}\n  - {shape: dome, center_x: 5.0e-3}\n",
        "bubbles[1]: overlaps bubbles[0]",
    ),
}


def test_published_schema_is_current():
    assert SCHEMA_FILE.read_text() == schema_text(), "regenerate: tisim schema > docs/scene.schema.json"


def test_schema_accepts_the_shipped_scenes_and_rejects_bad_keys():
    schema = json.loads(SCHEMA_FILE.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    v = jsonschema.Draft202012Validator(schema)
    for path in sorted(SCENES.glob("*.yaml")):
        errors = [e.message for e in v.iter_errors(parse_yaml(path.read_text()))]
        assert not errors, f"{path.name}: {errors[:3]}"
    for name in ("typo.yaml", "gamma.yaml", "thickness.yaml"):
        assert list(v.iter_errors(parse_yaml(BROKEN[name][0]))), name


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_validate_names_file_key_and_expectation(tmp_path, name):
    text, expected = BROKEN[name]
    path = tmp_path / name
    path.write_text(text)
    p = tisim("validate", str(path))
    assert p.returncode == 2
    lines = p.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {path}: ") and expected in lines[0], p.stdout
    assert "Traceback" not in p.stdout + p.stderr


def test_validate_passes_the_shipped_scenes():
    p = tisim("validate", *map(str, sorted(SCENES.glob("*.yaml"))))
    assert p.returncode == 0 and p.stdout.count("ok: ") == len(list(SCENES.glob("*.yaml")))
