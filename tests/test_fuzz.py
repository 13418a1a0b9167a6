"""Property-based fuzzing of the scene loader and validator (hypothesis).

Mutated shipped scenes (values replaced by junk or rescaled, keys deleted, misspelt or
added, whole files truncated or corrupted) go through the same entry points as the
command line (`tisim validate`, `tisim run`, in process). Every case must end with
exit 0 (a valid scene, which must then build its model) or exit 2 with one line naming
the file; never a traceback (exit 1), never a file in the output folder, and never
longer than PER_CASE_S. A sample of the valid mutations is then run for real.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import time
from collections import Counter
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import SCENES, tisim_cli
from tisim.model import build_model
from tisim.scene import SceneError, load_scene

SAFE_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # LibYAML's emitter where PyYAML has it
SHIPPED = {p.name: yaml.safe_load(p.read_text()) for p in sorted(SCENES.glob("*.yaml"))}
FUZZ_EXAMPLES = int(os.environ.get("TISIM_FUZZ_EXAMPLES", "600"))  # more for a local hunt
PER_CASE_S = 10.0

JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.sampled_from([0, -1, 1, 2**63, -(2**31), 10**400]),
    st.sampled_from([0.0, -0.0, -1.0, 1e-300, 1e300, math.nan, math.inf, -math.inf, 0.5, 7.0]),
    st.text(max_size=12),
    st.sampled_from(["", "nan", ".inf", "1e-3", "0x10", "yes", "~", "mooney_rivlin", "half", "[1, 2]"]),
    st.lists(st.integers(-3, 3), max_size=3),
    st.just([[0.0, 0.0], [1e-3, 1e-3]]),
    st.dictionaries(st.sampled_from(["model", "x", "c10", "value"]), st.integers(-2, 2), max_size=2),
)


def _paths(node, prefix=()):
    """Every (path, value) in a nested YAML document."""
    out = [(prefix, node)]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, prefix + (i,))
    return out


def _set(doc, path, value):
    node = doc
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


def _delete(doc, path):
    node = doc
    for p in path[:-1]:
        node = node[p]
    del node[path[-1]]


@st.composite
def mutated_scene(draw) -> tuple[str, bytes]:
    """(description, file bytes) of a shipped scene after one to three mutations."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    doc = copy.deepcopy(SHIPPED[name])
    what = [name]
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p, _ in _paths(doc) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        kind = draw(st.sampled_from(["junk", "scale", "nonfinite", "delete", "typo", "extra"]))
        numeric = [p for p, v in _paths(doc) if p and isinstance(v, (int, float)) and not isinstance(v, bool)]
        if kind in ("scale", "nonfinite") and numeric:
            path = draw(st.sampled_from(numeric))
        old = _get(doc, path)
        if kind == "nonfinite":
            _set(doc, path, draw(st.sampled_from([math.nan, math.inf, -math.inf])))
        elif kind == "junk":
            _set(doc, path, copy.deepcopy(draw(JUNK)))
        elif kind == "scale" and isinstance(old, (int, float)) and not isinstance(old, bool):
            _set(doc, path, old * draw(st.sampled_from([-1, 0, 0.1, 0.5, 2, 10, 1000])))
        elif kind == "delete":
            _delete(doc, path)
        elif kind == "typo" and isinstance(path[-1], str):
            parent = _get(doc, path[:-1])
            parent[path[-1][:-1] + "x"] = parent.pop(path[-1])
        elif kind == "extra" and isinstance(old, dict):
            old[draw(st.sampled_from(["colour", "thickness", "bubbles", "material", "x"]))] = copy.deepcopy(draw(JUNK))
        what.append(f"{kind} {'.'.join(map(str, path))}")
    try:
        text = yaml.dump(doc, Dumper=SAFE_DUMPER, allow_unicode=True).encode()
    except (yaml.YAMLError, OverflowError, ValueError):
        text = b"{}"
    corrupt = draw(st.sampled_from(["none"] * 6 + ["truncate", "bytes", "tabs"]))
    if corrupt == "truncate":
        text = text[: draw(st.integers(0, len(text)))]
    elif corrupt == "bytes":
        at = draw(st.integers(0, len(text)))
        text = text[:at] + draw(st.binary(min_size=1, max_size=8)) + text[at:]
    elif corrupt == "tabs":
        text = text.replace(b"  ", b"\t", 1)
    what.append(corrupt)
    return "; ".join(what), text


def _get(doc, path):
    node = doc
    for p in path:
        node = node[p]
    return node


def _numbers(node):
    """Every number in a Scene (dataclasses, lists)."""
    if dataclasses.is_dataclass(node):
        for f in dataclasses.fields(node):
            yield from _numbers(getattr(node, f.name))
    elif isinstance(node, (list, tuple)):
        for v in node:
            yield from _numbers(v)
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield float(node)


def _cli(*argv) -> tuple[int, str, str]:
    p = tisim_cli(*argv)
    return p.returncode, p.stdout, p.stderr


def test_fuzzed_scenes_exit_0_or_2_with_one_line_and_write_nothing(tmp_path):
    tally: Counter = Counter()
    slowest = [0.0, ""]

    @settings(
        max_examples=FUZZ_EXAMPLES,
        deadline=None,
        derandomize=True,  # the same cases on every CI run; run with HYPOTHESIS_SEED-free local edits to explore
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
        database=None,
    )
    @given(mutated_scene())
    def check(case):
        what, text = case
        k = sum(tally.values())
        path = tmp_path / f"case{k}.yaml"
        path.write_bytes(text)
        out = tmp_path / f"out{k}"
        t0 = time.perf_counter()
        rc, stdout, stderr = _cli("validate", str(path))
        assert rc in (0, 2), f"{what}: validate exit {rc}: {stdout}{stderr}"
        if rc == 2:
            lines = stdout.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith(f"error: {path}"), f"{what}: {stdout!r}"
            rc_run, _, err = _cli("run", str(path), "-o", str(out))
            assert rc_run == 2 and len(err.strip().splitlines()) == 1, f"{what}: run exit {rc_run}: {err}"
            assert not out.exists(), f"{what}: bad input wrote {out}"
            tally["exit 2"] += 1
        else:
            scene = load_scene(path)
            bad = [v for v in _numbers(scene) if not math.isfinite(v)]
            assert not bad, f"{what}: a valid scene holds {bad}"
            build_model(scene)  # a valid scene must discretise (no exit 1 later)
            tally["valid"] += 1
        dt = time.perf_counter() - t0
        if dt > slowest[0]:
            slowest[:] = [dt, what]
        assert dt < PER_CASE_S, f"{what}: {dt:.1f} s"

    check()
    print(f"fuzzed scenes: {dict(tally)}, slowest {slowest[0]:.2f} s ({slowest[1]})")
    assert sum(tally.values()) >= FUZZ_EXAMPLES // 2 and tally["exit 2"] > 0 and tally["valid"] > 0


# valid mutations of the quasi-static scenes, run for real on a coarse mesh with a step budget
VALID_RUNS = [
    ("single_bubble.yaml", ["gas.initial_pressure_ratio=0.0", "contact.friction=0.5"]),
    ("single_bubble.yaml", ["bubbles.0.height=2.0e-3", "bubbles.0.membrane.thickness=0.6e-3"]),
    ("double_bubble.yaml", ["gas.connected=true", "fingertip.nail.thickness=0.0"]),
    ("bare_finger.yaml", ["fingertip.width=12.0e-3", "fingertip.bone.offset_y=0.0"]),
    ("single_bubble.yaml", ["fingertip.layers.inner_skin.material.c10=2.0e6", "loading.max_displacement=6.0e-3"]),
]


@pytest.mark.parametrize("scene,sets", VALID_RUNS)
def test_valid_mutations_run_or_fail_cleanly(tmp_path, scene, sets):
    """`tisim run` in this process (the command's own entry point, its kernels already loaded):
    exit 0 or 3, one error line at most, a complete output folder."""
    coarse = ["mesh.element_size=1.0e-3", "loading.increments=2", "solver.max_steps=30000"]
    args = [a for s in coarse + sets for a in ("--set", s)]
    rc, _, err = _cli("run", str(SCENES / scene), "-o", str(tmp_path / "o"), "-q", *args)
    assert rc in (0, 3), err
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 1, err
    assert Path(tmp_path / "o" / "summary.json").is_file()


def test_oversized_and_binary_files_exit_2(tmp_path):
    big = tmp_path / "big.yaml"
    with open(big, "wb") as fh:
        fh.truncate(100 * 2**20)  # 100 MB (sparse)
    rc, out, _ = _cli("validate", str(big))
    assert rc == 2 and "MB; expected a scene file under" in out
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(bytes(range(256)))
    rc, out, _ = _cli("validate", str(binary))
    assert rc == 2 and len(out.strip().splitlines()) == 1
    with pytest.raises(SceneError):
        load_scene(tmp_path)  # a folder


MM = 1e-3


@st.composite
def geometry_scene(draw) -> tuple[str, dict]:
    """(class, scene dict) with random geometry: a polyline cell (valid or crossing), one to
    three domes at random places and sizes, or a random fingertip section and bone."""
    kind = draw(st.sampled_from(["polyline", "domes", "section"]))
    if kind == "polyline":
        n = draw(st.integers(3, 8))
        pts = [[draw(st.floats(-6.0, 6.0)) * MM, draw(st.floats(0.15, 6.0)) * MM] for _ in range(n)]
        bub = {"shape": "polyline", "points": pts, "base": draw(st.sampled_from(["free", "seams"]))}
        return kind, {"mesh": {"element_size": 1.0 * MM}, "bubbles": [bub]}
    if kind == "domes":
        domes = [
            {
                "shape": "dome",
                "width": draw(st.floats(0.5, 16.0)) * MM,
                "height": draw(st.floats(0.2, 9.0)) * MM,
                "center_x": draw(st.floats(-12.0, 12.0)) * MM,
                "base": draw(st.sampled_from(["free", "seams", "bonded"])),
            }
            for _ in range(draw(st.integers(1, 3)))
        ]
        return kind, {"mesh": {"element_size": 1.0 * MM}, "bubbles": domes}
    ft = {
        "width": draw(st.floats(3.0, 30.0)) * MM,
        "height": draw(st.floats(3.0, 30.0)) * MM,
        "bone": {
            "width": draw(st.floats(0.5, 12.0)) * MM,
            "height": draw(st.floats(0.5, 10.0)) * MM,
            "offset_y": draw(st.floats(-6.0, 6.0)) * MM,
        },
    }
    return kind, {"mesh": {"element_size": 1.0 * MM}, "fingertip": ft}


def test_fuzzed_geometry_is_valid_and_meshes_or_exits_2_with_one_line(tmp_path):
    """Random outlines (crossing ones among them), bubble placements and sizes, section and bone
    dimensions: each is either refused by `tisim validate` with one line (nothing written by
    `tisim run`), or valid and builds its model; a crossing outline is never valid."""
    from tisim.mesh.bubble import outline_crossing
    import numpy as np

    tally: Counter = Counter()

    @settings(max_examples=300, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])  # fmt: skip
    @given(geometry_scene())
    def check(case):
        kind, doc = case
        k = sum(tally.values())
        path = tmp_path / f"geo{k}.yaml"
        path.write_text(yaml.dump(doc, Dumper=SAFE_DUMPER))
        rc, stdout, stderr = _cli("validate", str(path))
        assert rc in (0, 2), f"{kind} {doc}: validate exit {rc}: {stdout}{stderr}"
        if kind == "polyline":
            pts = np.array(doc["bubbles"][0]["points"])
            if outline_crossing(np.concatenate([pts, pts[:1]])) is not None:
                assert rc == 2 and "crosses or touches itself" in stdout, f"{doc}: {stdout}"
        if rc == 2:
            assert len(stdout.strip().splitlines()) == 1, stdout
            out = tmp_path / f"geo_out{k}"
            rc_run, _, err = _cli("run", str(path), "-o", str(out))
            assert rc_run == 2 and len(err.strip().splitlines()) == 1 and not out.exists(), err
            tally[f"{kind}: exit 2"] += 1
        else:
            build_model(load_scene(path))
            tally[f"{kind}: valid"] += 1

    check()
    print(f"fuzzed geometry: {dict(sorted(tally.items()))}")
    for kind in ("polyline", "domes", "section"):
        assert tally[f"{kind}: exit 2"] > 0 and tally[f"{kind}: valid"] > 0, tally
