"""The study's claims file (tisim/studies/wu2012_claims.yaml, read by tisim.claims) without a
simulation: it gives the rows of a real quick reproduction exactly, its rule parameters decide the
verdicts, and a malformed file is one error line naming file, key and expectation.

tests/data/claims_quick.json holds, per scene set, the parts of a reproduction record that the
measures read and the claim rows that reproduction wrote. It was made with

    tisim reproduce --quick -j 1 -o /tmp/claims_ref
    python tests/test_claims.py /tmp/claims_ref/reproduction.json

(the second command trims the record to `NEEDED`; run both again after a change that should
change the rows, and check the difference).
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import pytest
import yaml

from tisim.claims import STUDY_FILE, claims, load_study, prediction_counts
from tisim.scene import SceneError, parse_yaml

FIXTURE = Path(__file__).resolve().parent / "data" / "claims_quick.json"

# The keys of a scene set's record that the measures read (True: the whole value; [spec]: each item).
_CURVE = {k: True for k in ("initial_pressure_ratio", "force_at_3mm_N_per_m", "skin_plate_clearance_at_3mm_mm")}
_OPTIMIZE = {k: True for k in ("bracket", "best_value", "best_stiffness_N_per_m2", "unimodal")}
_PEAK = {k: True for k in ("abs", "distance_to_bone_mm", "layer", "depth_mm", "position_skin0_bone1")}
NEEDED = {
    "calibrated_claims": True,
    "setups": {
        "*": {
            "study_minimum": True,
            "study_pressures": True,
            "optimize": _OPTIMIZE | {"evaluations": [{"value": True, "stiffness_N_per_m2": True}]},
            "curves": [_CURVE | {"initial_area_m2": True, "inflated_area_m2": True}],
        }
    },
    "reference_states": [
        {
            "setup": True,
            "initial_pressure_ratio": True,
            "volumetric_strain_max": _PEAK,
            "volumetric_strain_interior_max": _PEAK,
            "displacement": {"relative_max_on_skin_surface": True},
        }
    ],
}


def _trim(value, spec):
    if spec is True:
        return value
    if isinstance(spec, list):
        return [_trim(v, spec[0]) for v in value]
    return {k: _trim(v, spec.get(k, spec.get("*"))) for k, v in value.items() if k in spec or "*" in spec}


def _fixture() -> dict:
    return json.loads(FIXTURE.read_text())["scene_sets"]


def test_claims_file_gives_the_rows_of_a_quick_reproduction_exactly():
    """Same dicts, strings and order as the reproduction wrote (then the rules were Python code)."""
    sets = _fixture()
    assert set(sets) == {"literature", "calibrated"}
    for name, s in sets.items():
        rows = claims(s["record"])
        assert rows == s["claims"], name
        assert [list(r) for r in rows] == [list(r) for r in s["claims"]]  # key order too (reproduction.json)
        assert claims(s["record"], s["record"]["calibrated_claims"]) == rows
        assert prediction_counts(rows)["predictions"] == len(rows) - len(s["record"]["calibrated_claims"])
    assert FIXTURE.stat().st_size < 60_000


def _write(tmp_path, raw) -> Path:
    path = tmp_path / "claims.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def _raw() -> dict:
    return parse_yaml(STUDY_FILE.read_text(), str(STUDY_FILE))


def _claim(raw, cid) -> dict:
    return next(c for c in raw["claims"] if c["id"] == cid)


def test_a_changed_rule_parameter_changes_the_verdict(tmp_path):
    """The file's parameters drive the verdicts: the double's 0 / 0.05 strain ratio (0.99) agrees
    within 25 %, not within 0.5 %, and then is 'partly' (about equal within 50 %) with its explanation."""
    record = _fixture()["literature"]["record"]
    shipped = claims(record)
    raw = _raw()
    _claim(raw, "strain_double_zero_over_0.05")["rule"]["ratio"]["agree"] = 0.005
    changed = claims(record, study=load_study(_write(tmp_path, raw)))
    i = [r["id"] for r in shipped].index("strain_double_zero_over_0.05")
    assert shipped[i]["verdict"] == "agree" and shipped[i]["explanation"] == ""
    assert changed[i]["verdict"] == "partly" and changed[i]["explanation"].startswith("the two pressures")
    assert changed[:i] + changed[i + 1 :] == shipped[:i] + shipped[i + 1 :]
    assert prediction_counts(changed)["agree"] == prediction_counts(shipped)["agree"] - 1


def _set(path, value):
    def edit(raw):
        *head, last = path
        node = raw
        for k in head:
            node = node[k]
        if value is KeyError:
            del node[last]
        else:
            node[last] = value

    return edit


BROKEN = {
    "unknown rule": (_set(["claims", 5, "rule"], {"ratios": {}}), "claims.5.rule: expected one of bracket, ratio"),
    "parameter not a number": (
        _set(["claims", 5, "rule", "ratio", "study"], "half"),
        "claims.5.rule.ratio.study: expected a finite number, got 'half'",
    ),
    "parameter missing": (
        _set(["claims", 5, "rule", "ratio", "agree"], KeyError),
        "claims.5.rule.ratio.agree: required argument missing",
    ),
    "unknown placeholder": (
        _set(["claims", 5, "ours"], "{valeu:.2f}"),
        "claims.5.ours: unknown placeholder {valeu}; expected one of value",
    ),
    "unknown setup": (
        _set(["claims", 5, "measure", "strain_ratio", "of"], ["triple", 0.0]),
        "claims.5.measure.strain_ratio.of: expected one of the setups single, double, got 'triple'",
    ),
    "no reference state": (
        _set(["claims", 5, "measure", "strain_ratio", "to"], ["double", 0.1]),
        "claims.5.measure.strain_ratio.to: expected a reference state: 0, 0.05 (the study's minimum) or minimum",
    ),
    "unknown calibrated claim": (
        _set(["scene_sets", 1, "calibrated", 0], "force_single"),
        "scene_sets.1.calibrated.0: expected a claim id",
    ),
    "minimum not a study pressure": (
        _set(["setups", 1, "study_minimum"], 0.07),
        "setups.1.study_minimum: expected one of the pressures [0.0, 0.05, 0.1, 0.3, 0.5], got 0.07",
    ),
    "missing top key": (_set(["reference_force"], KeyError), "reference_force: required key missing"),
    "negative force": (_set(["reference_force"], -104.0), "reference_force: expected a positive number, got -104"),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_malformed_claims_file_names_file_key_and_expectation(tmp_path, case):
    edit, expected = BROKEN[case]
    raw = copy.deepcopy(_raw())
    edit(raw)
    path = _write(tmp_path, raw)
    with pytest.raises(SceneError) as err:
        load_study(path)
    msg = str(err.value)
    assert len(msg.splitlines()) == 1 and msg.startswith(f"{path}: ") and expected in msg, msg


def test_claims_file_that_is_not_yaml_names_the_line(tmp_path):
    path = tmp_path / "claims.yaml"
    path.write_text("reference_force: 104.0\nsetups: [\n")
    with pytest.raises(SceneError, match=r"claims\.yaml: not valid YAML \(line \d+\)"):
        load_study(path)


if __name__ == "__main__":  # write the fixture from a reproduction.json (see the module docstring)
    data = json.loads(Path(sys.argv[1]).read_text())
    out = {
        "produced_by": "tisim reproduce --quick -j 1 -o /tmp/claims_ref; python tests/test_claims.py "
        "/tmp/claims_ref/reproduction.json",
        "tisim_version": data["tisim_version"],
        "scene_sets": {n: {"record": _trim(s, NEEDED), "claims": s["claims"]} for n, s in data["scene_sets"].items()},
    }
    FIXTURE.write_text(json.dumps(out, indent=1) + "\n")
    print(f"{FIXTURE}: {FIXTURE.stat().st_size} bytes")
