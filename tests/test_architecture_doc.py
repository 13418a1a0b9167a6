"""docs/architecture.md stays true: every repository path and every `tisim.module.name` it
mentions in backticks exists."""

import importlib
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"
PATH = re.compile(r"`((?:tisim|tools|tests|scenes|docs|examples)/[\w./-]*)`")
DOTTED = re.compile(r"`(tisim(?:\.\w+)+)`")


def test_every_path_the_map_names_exists():
    paths = PATH.findall(DOC.read_text())
    assert len(paths) > 30  # the map names the modules, not just a few
    missing = [p for p in paths if not (ROOT / p).exists()]
    assert not missing, f"docs/architecture.md names missing paths: {missing}"


def test_every_dotted_name_the_map_uses_resolves():
    names = DOTTED.findall(DOC.read_text())
    assert names
    bad = []
    for name in names:
        parts = name.split(".")
        for cut in range(len(parts), 0, -1):  # the longest importable module, then attributes
            try:
                obj = importlib.import_module(".".join(parts[:cut]))
            except ImportError:
                continue
            try:
                for attr in parts[cut:]:
                    obj = getattr(obj, attr)
            except AttributeError:
                bad.append(name)
            break
        else:
            bad.append(name)
    assert not bad, f"docs/architecture.md names what does not exist: {bad}"
