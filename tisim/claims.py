"""The study's claims as data: `tisim/studies/wu2012_claims.yaml`, its measures and its rules.

The claims file says what the study reports and how ours is judged against it; this module
holds only the generic parts it names:

- a *measure* computes numbers from the reproduction record (`reproduction.json`'s data of one
  scene set), e.g. the minimum-stiffness pressure with its bracket, or the ratio of the peak
  volumetric strains of two states;
- a *rule* turns a measure's numbers into a verdict (agree, partly, disagree) with the
  parameters the file gives it;
- the texts are `str.format` templates filled from the measure's numbers.

`load_study` reads and checks a claims file (one-line `SceneError`: file, key, expectation);
`claims` evaluates one record against it.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import string
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .mesh.fingertip import LAYER_NAMES
from .scene import SceneError, _fail, parse_yaml

STUDY_FILE = Path(__file__).resolve().parent / "studies" / "wu2012_claims.yaml"  # package data
BONE_ZONE = 1.0e-3  # m: the study reports a strain peak at the bone interface and one inside the tissue
CALIBRATED = " (calibrated)"  # verdict suffix of a row a scene set was fitted to (prediction_counts skips it)
VERDICTS = ("agree", "partly", "disagree")


@dataclass(frozen=True)
class Setup:
    name: str
    scene_file: str
    pressures: tuple  # the study's dp0 / p_at
    study_min: float  # the study's minimum-stiffness dp0 / p_at


@dataclass(frozen=True)
class SceneSet:
    """The pair of scenes (single, double) the study is compared with, and the claims fitted
    in it (calibrated: not predictions)."""

    name: str
    title: str
    scene_files: tuple  # in the order of `study_setups`
    calibrated: frozenset  # claim ids
    study_setups: tuple = dataclasses.field(default=(), repr=False)  # Setup, scene_file unset

    def setups(self) -> tuple:
        """The study's setups with this set's scene files."""
        return tuple(dataclasses.replace(s, scene_file=f) for s, f in zip(self.study_setups, self.scene_files))


@dataclass(frozen=True)
class Claim:
    id: str
    texts: dict  # claim, study, ours, explanation: templates
    measure: str
    args: dict
    rule: str
    params: dict
    also: dict  # placeholder -> (measure, args): that measure's value
    choose: dict  # placeholder -> (flag, text if true, text if false)
    lists: dict  # placeholder -> (measure output, item template, separator)
    fitted: bool  # fitted in every scene set: an agreeing verdict says so and keeps its explanation


@dataclass(frozen=True)
class Study:
    """A checked claims file."""

    path: Path
    reference_force: float  # N/m
    setups: tuple  # Setup, with the first scene set's scene files
    scene_sets: tuple  # SceneSet
    claims: tuple  # Claim
    calibrated_explanation: str
    calibrated_not_reached: str
    verdict_rules: str  # the report's sentence on the rules


# ----------------------------------------------------------------------------- measures

MEASURES: dict = {}  # name -> (function, outputs: name -> None or the item fields of a list of mappings)


def _measure(**outputs):
    def register(f):
        MEASURES[f.__name__] = (f, outputs)
        return f

    return register


def _curve(setup: dict, p: float) -> dict:
    return next(c for c in setup["curves"] if abs(c["initial_pressure_ratio"] - p) < 1e-9)


def _pressure(data, setup: str, p) -> float:
    return data["setups"][setup]["optimize"]["best_value"] if p == "minimum" else p


def _eps(data, setup: str, p) -> float:
    p = _pressure(data, setup, p)
    for st in data["reference_states"]:
        if st["setup"] == setup and abs(st["initial_pressure_ratio"] - p) < 1e-9:
            return st["volumetric_strain_max"]["abs"]
    raise KeyError((setup, p))


@_measure(
    setup=None, study=None, best=None, lo=None, hi=None, spacing=None, excess=None, rises=None, clearance_zero=None
)
def min_pressure(data, setup):
    """Our minimum-stiffness pressure `best` with its bracket [lo, hi], the study's `study`, the
    study's pressure spacing next to it, our stiffness there over our minimum - 1 (`excess`),
    whether the stiffness rises from dp0 = 0 (`rises`) and the skin-plate clearance at 3 mm, dp0 = 0 (mm)."""
    s = data["setups"][setup]
    o, study, ps = s["optimize"], s["study_minimum"], s["study_pressures"]
    i = ps.index(study)
    k_study = next(e["stiffness_N_per_m2"] for e in o["evaluations"] if abs(e["value"] - study) < 1e-9)
    lo, hi = o["bracket"]
    return {
        "setup": setup,
        "study": study,
        "best": o["best_value"],
        "lo": lo,
        "hi": hi,
        "spacing": min(abs(ps[j] - study) for j in (i - 1, i + 1) if 0 <= j < len(ps)),
        "excess": k_study / o["best_stiffness_N_per_m2"] - 1,
        "rises": bool(o["unimodal"] and o["best_value"] == 0.0),
        "clearance_zero": _curve(s, 0.0)["skin_plate_clearance_at_3mm_mm"],
    }


@_measure(value=None)
def force_at_3mm(data, setup, pressure):
    """F (N/m) at the end of the curve (3 mm) of `setup` at dp0 / p_at = `pressure`."""
    return {"value": _curve(data["setups"][setup], pressure)["force_at_3mm_N_per_m"]}


@_measure(value=None)
def strain_ratio(data, of, to):
    """Peak |J - 1| of the state `of` over that of `to` at the reference force; a state is
    [setup, dp0 / p_at or `minimum` (ours)]."""
    return {"value": _eps(data, *of) / _eps(data, *to)}


@_measure(value=None)
def clearance(data, setup, pressure):
    """mm: the lowest skin point above the plate at 3 mm."""
    return {"value": _curve(data["setups"][setup], pressure)["skin_plate_clearance_at_3mm_mm"]}


@_measure(value=None)
def area_growth(data, setup, pressure):
    """Inflated over initial area of the first bubble, - 1."""
    c = _curve(data["setups"][setup], pressure)
    return {"value": c["inflated_area_m2"][0] / c["initial_area_m2"][0] - 1.0}


@_measure(series=None, items=("setup", "last"))
def area_growths(data, setups):
    """Per setup the first bubble's inflated over initial area at each study pressure (`series`)
    and at the highest (`items`: setup, last)."""
    series, items = [], []
    for name in setups:
        a = [c["inflated_area_m2"][0] / c["initial_area_m2"][0] for c in data["setups"][name]["curves"]]
        series.append(a)
        items.append({"setup": name, "last": a[-1]})
    return {"series": series, "items": items}


def _counted(flags: list) -> dict:
    return {"flags": flags, "count": sum(flags), "total": len(flags)}


@_measure(flags=None, count=None, total=None, zone_mm=None)
def peak_near_bone(data):
    """Per reference state: the global strain peak lies within BONE_ZONE of the bone."""
    near = [st["volumetric_strain_max"]["distance_to_bone_mm"] * 1e-3 < BONE_ZONE for st in data["reference_states"]]
    return _counted(near) | {"zone_mm": BONE_ZONE * 1e3}


@_measure(flags=None, count=None, total=None)
def states_with(data, flag):
    """Per reference state: the boolean at the dotted key `flag`."""
    out = []
    for st in data["reference_states"]:
        for k in flag.split("."):
            st = st[k]
        out.append(bool(st))
    return _counted(out)


@_measure(setup=None, flags=None, states=("p", "layer", "depth_mm", "position"), zone_mm=None)
def interior_peaks(data, setup, layers, position):
    """Per reference state of `setup`: the interior strain peak (beyond BONE_ZONE from the bone)
    lies in one of `layers` at a position [lo, hi] between the skin junction (0) and the bone (1)."""
    lo, hi = position
    states = [
        {
            "p": st["initial_pressure_ratio"],
            "layer": st["volumetric_strain_interior_max"]["layer"],
            "depth_mm": st["volumetric_strain_interior_max"]["depth_mm"],
            "position": st["volumetric_strain_interior_max"]["position_skin0_bone1"],
        }
        for st in data["reference_states"]
        if st["setup"] == setup
    ]
    flags = [e["layer"] in layers and lo <= e["position"] <= hi for e in states]
    return {"setup": setup, "flags": flags, "states": states, "zone_mm": BONE_ZONE * 1e3}


# ----------------------------------------------------------------------------- rules

RULES: dict = {}  # name -> (function, measure outputs it reads)


def _rule(*reads):
    def register(f):
        RULES[f.__name__] = (f, reads)
        return f

    return register


@_rule("study", "lo", "hi", "spacing", "excess")
def bracket(m, widen, slack, partly_excess):
    """agree: the study's value lies in our bracket widened by `widen` times the study's pressure
    spacing there (+ `slack`: the ends are sums of floats); partly: our stiffness at the study's
    value is at most `partly_excess` above our minimum."""
    grid = m["spacing"] * widen
    if m["lo"] - grid - slack <= m["study"] <= m["hi"] + grid + slack:
        return "agree"
    return "partly" if m["excess"] <= partly_excess else "disagree"


@_rule("value")
def ratio(m, study, agree, partly_equal):
    """agree: within `agree` (relative) of the study's ratio; partly: on the same side of 1 where the
    study's is below 1 (its 'about 50 %' says 'smaller'), or within `partly_equal` of 1 where it is 1
    ('about equal')."""
    ours = m["value"]
    if abs(ours / study - 1) <= agree:
        return "agree"
    if study < 1 and ours < 1:
        return "partly"
    if study == 1 and abs(ours - 1) <= partly_equal:
        return "partly"
    return "disagree"


@_rule("value")
def relative(m, target, rel):
    """agree: within `rel` (relative) of `target`."""
    return "agree" if abs(m["value"] / target - 1) <= rel else "disagree"


@_rule("flags")
def all_any(m):
    """agree: every state; partly: some."""
    return "agree" if all(m["flags"]) else ("partly" if any(m["flags"]) else "disagree")


@_rule("series")
def monotone(m):
    """agree: every series rises strictly."""
    return "agree" if all(np.all(np.diff(a) > 0) for a in m["series"]) else "disagree"


# ----------------------------------------------------------------------------- evaluation


def claims(data, calibrated=None, study: Study | None = None) -> list[dict]:
    """One row per claim of `study` (default: the shipped claims file) for the reproduction record
    `data`; the rows in `calibrated` (default: the record's `calibrated_claims`) are marked: the
    scene set was fitted to them, they are not predictions."""
    study = study or default_study()
    calibrated = frozenset(data.get("calibrated_claims", ()) if calibrated is None else calibrated)
    rows = [_row(study, i, c, data) for i, c in enumerate(study.claims)]
    for r in rows:
        if r["id"] in calibrated and "calibrated" not in r["verdict"]:
            r["verdict"] += CALIBRATED
            r["explanation"] = study.calibrated_explanation + (
                "" if r["verdict"].startswith("agree") else study.calibrated_not_reached
            )
    return rows


def prediction_counts(rows: list[dict]) -> dict:
    """agree / partly / disagree among the rows that are predictions (not calibrated)."""
    pred = [r["verdict"] for r in rows if "calibrated" not in r["verdict"]]
    return {v: pred.count(v) for v in VERDICTS} | {"predictions": len(pred)}


def _row(study: Study, i: int, c: Claim, data) -> dict:
    m = MEASURES[c.measure][0](data, **c.args)
    verdict = RULES[c.rule][0](m, **c.params)
    if c.fitted and verdict == "agree":
        verdict += CALIBRATED
    ns = dict(m)
    for name, (mname, args) in c.also.items():
        ns[name] = MEASURES[mname][0](data, **args)["value"]
    for name, (flag, yes, no) in c.choose.items():
        ns[name] = yes if m[flag] else no
    ctx = f"{study.path}: claims.{i}"
    for name, (of, item, sep) in c.lists.items():
        ns[name] = sep.join(_format(item, e, f"{ctx}.lists.{name}.item") for e in m[of])
    text = {k: _format(t, ns, f"{ctx}.{k}") for k, t in c.texts.items()}
    return {
        "id": c.id,
        "claim": text["claim"],
        "study": text["study"],
        "ours": text["ours"],
        "verdict": verdict,
        "explanation": "" if verdict == "agree" else text["explanation"],
    }


def _format(template: str, ns: dict, where: str) -> str:
    try:
        return template.format(**ns)
    except (KeyError, IndexError, ValueError, TypeError, AttributeError) as exc:
        raise SceneError(f"{where}: {template!r}: cannot be filled ({type(exc).__name__}: {exc})") from None


# ----------------------------------------------------------------------------- loading

TOP_KEYS = ("reference_force", "setups", "scene_sets", "calibrated_note", "verdict_rules", "claims")
TEXT_KEYS = ("claim", "study", "ours", "explanation")
CLAIM_KEYS = ("id", *TEXT_KEYS, "measure", "rule", "also", "choose", "lists", "fitted")


@functools.cache
def default_study() -> Study:
    """The shipped claims file, read once."""
    return load_study(STUDY_FILE)


def load_study(path=STUDY_FILE) -> Study:
    """Read and check a claims file; SceneError `file: key: problem` on anything wrong, before any run."""
    path = Path(path)
    ctx = str(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise SceneError(f"{ctx}: cannot read file: {exc.strerror}") from None
    top = _mapping(parse_yaml(text, ctx), ctx, "", TOP_KEYS, required=TOP_KEYS)
    force = _number(top["reference_force"], ctx, "reference_force", positive=True)

    setups = []
    for i, s in enumerate(_list(top["setups"], ctx, "setups")):
        w = f"setups.{i}"
        s = _mapping(s, ctx, w, ("name", "pressures", "study_minimum"), required=("name", "pressures", "study_minimum"))
        ps = tuple(_number(p, ctx, f"{w}.pressures") for p in _list(s["pressures"], ctx, f"{w}.pressures"))
        if len(ps) < 2 or any(b <= a for a, b in zip(ps, ps[1:])):
            _fail(ctx, f"{w}.pressures", f"expected at least two rising dp0 / p_at, got {list(ps)}")
        smin = _number(s["study_minimum"], ctx, f"{w}.study_minimum")
        if smin not in ps:
            _fail(ctx, f"{w}.study_minimum", f"expected one of the pressures {list(ps)}, got {smin:g}")
        setups.append(Setup(_name(s["name"], ctx, f"{w}.name"), "", ps, smin))
    names = [s.name for s in setups]
    if len(set(names)) != len(names):
        _fail(ctx, "setups", f"expected different names, got {names}")
    by_name = {s.name: s for s in setups}

    note = ("explanation", "not_reached")
    cal = _mapping(top["calibrated_note"], ctx, "calibrated_note", note, required=note)
    ids, claims_ = set(), []
    for i, c in enumerate(_list(top["claims"], ctx, "claims")):
        claims_.append(_claim(c, ctx, f"claims.{i}", by_name))
        if claims_[-1].id in ids:
            _fail(ctx, f"claims.{i}.id", f"expected a new id, got {claims_[-1].id!r} again")
        ids.add(claims_[-1].id)

    sets = []
    for i, c in enumerate(_list(top["scene_sets"], ctx, "scene_sets")):
        w = f"scene_sets.{i}"
        keys = ("name", "title", "scenes", "calibrated")
        c = _mapping(c, ctx, w, keys, required=keys)
        scenes = _mapping(c["scenes"], ctx, f"{w}.scenes", names, required=names)
        files = tuple(_text(scenes[n], ctx, f"{w}.scenes.{n}") for n in names)
        fitted = _list(c["calibrated"], ctx, f"{w}.calibrated")
        for k, cid in enumerate(fitted):
            if not isinstance(cid, str) or cid not in ids:
                _fail(ctx, f"{w}.calibrated.{k}", f"expected a claim id ({', '.join(sorted(ids))}), got {_show(cid)}")
        title = _text(c["title"], ctx, f"{w}.title")
        sets.append(SceneSet(_name(c["name"], ctx, f"{w}.name"), title, files, frozenset(fitted), tuple(setups)))
    if not sets or len({s.name for s in sets}) != len(sets):
        _fail(ctx, "scene_sets", "expected at least one scene set, with different names")
    return Study(
        path, force, sets[0].setups(), tuple(sets), tuple(claims_),
        _text(cal["explanation"], ctx, "calibrated_note.explanation"),
        _text(cal["not_reached"], ctx, "calibrated_note.not_reached"),
        _text(top["verdict_rules"], ctx, "verdict_rules"),
    )  # fmt: skip


def _claim(c, ctx: str, w: str, setups: dict) -> Claim:
    c = _mapping(c, ctx, w, CLAIM_KEYS, required=("id", *TEXT_KEYS, "measure", "rule"))
    cid = _name(c["id"], ctx, f"{w}.id")
    measure, args = _measure_args(c["measure"], ctx, f"{w}.measure", setups)
    outputs = MEASURES[measure][1]
    rule, params = _call(c["rule"], ctx, f"{w}.rule", RULES)
    _check_args(RULES[rule][0], params, ctx, f"{w}.rule.{rule}")
    for p, v in params.items():  # the study's ratio and a target divide
        _number(v, ctx, f"{w}.rule.{rule}.{p}", positive=p in ("study", "target"))
    missing = [k for k in RULES[rule][1] if k not in outputs]
    if missing:
        _fail(
            ctx, f"{w}.rule", f"{rule} needs {', '.join(missing)}, which {measure} does not give ({', '.join(outputs)})"
        )

    also = {}
    for name, spec in _mapping(c.get("also") or {}, ctx, f"{w}.also").items():
        mname, margs = _measure_args(spec, ctx, f"{w}.also.{name}", setups)
        if "value" not in MEASURES[mname][1]:
            _fail(ctx, f"{w}.also.{name}", f"expected a measure that gives a value, got {mname}")
        also[str(name)] = (mname, margs)
    choose = {}
    for name, spec in _mapping(c.get("choose") or {}, ctx, f"{w}.choose").items():
        keys = ("if", "then", "else")
        spec = _mapping(spec, ctx, f"{w}.choose.{name}", keys, required=keys)
        if _text(spec["if"], ctx, f"{w}.choose.{name}.if") not in outputs:
            _fail(ctx, f"{w}.choose.{name}.if", f"expected one of {measure}'s outputs ({', '.join(outputs)})")
        texts = (_text(spec[k], ctx, f"{w}.choose.{name}.{k}") for k in ("then", "else"))
        choose[str(name)] = (spec["if"], *texts)
    lists = {}
    for name, spec in _mapping(c.get("lists") or {}, ctx, f"{w}.lists").items():
        keys = ("of", "item", "sep")
        spec = _mapping(spec, ctx, f"{w}.lists.{name}", keys, required=keys)
        fields = outputs.get(_text(spec["of"], ctx, f"{w}.lists.{name}.of"))
        if not isinstance(fields, tuple):
            items = [k for k, v in outputs.items() if isinstance(v, tuple)]
            _fail(ctx, f"{w}.lists.{name}.of", f"expected a list output of {measure} ({', '.join(items) or 'none'})")
        item = _text(spec["item"], ctx, f"{w}.lists.{name}.item")
        _check_template(item, fields, ctx, f"{w}.lists.{name}.item")
        lists[str(name)] = (spec["of"], item, _text(spec["sep"], ctx, f"{w}.lists.{name}.sep"))

    names = list(outputs)
    for extra in (also, choose, lists):
        for n in extra:
            if n in names:
                _fail(ctx, f"{w}", f"placeholder {n!r} is defined twice (also, choose, lists or {measure})")
            names.append(n)
    texts = {}
    for k in TEXT_KEYS:
        texts[k] = _text(c[k], ctx, f"{w}.{k}")
        _check_template(texts[k], names, ctx, f"{w}.{k}")
    fitted = c.get("fitted", False)
    if not isinstance(fitted, bool):
        _fail(ctx, f"{w}.fitted", f"expected true or false, got {_show(fitted)}")
    return Claim(cid, texts, measure, args, rule, params, also, choose, lists, fitted)


def _call(spec, ctx: str, w: str, table: dict) -> tuple:
    """`name` or {name: {arg: value}} -> (name, args)."""
    if isinstance(spec, str):
        spec = {spec: {}}
    if not isinstance(spec, dict) or len(spec) != 1:
        _fail(ctx, w, f"expected one of {', '.join(table)}, or a mapping of one of them to its arguments")
    ((name, args),) = spec.items()
    if name not in table:
        _fail(ctx, w, f"expected one of {', '.join(table)}, got {name!r}")
    return name, dict(_mapping(args if args is not None else {}, ctx, f"{w}.{name}"))


def _check_args(f, args: dict, ctx: str, w: str) -> None:
    """The arguments are exactly the function's, after its first (the record or the measure's numbers)."""
    params = list(inspect.signature(f).parameters)[1:]
    for k in args:
        if k not in params:
            _fail(ctx, f"{w}.{k}", f"unknown argument; expected {', '.join(params) or 'none'}")
    for k in params:
        if k not in args:
            _fail(ctx, f"{w}.{k}", "required argument missing")


def _measure_args(spec, ctx: str, w: str, setups: dict) -> tuple:
    """(measure name, checked arguments); the arguments are checked by their names."""
    name, args = _call(spec, ctx, w, MEASURES)
    w = f"{w}.{name}"
    _check_args(MEASURES[name][0], args, ctx, w)
    for k, v in args.items():
        where = f"{w}.{k}"
        if k == "setup":
            _setup(v, ctx, where, setups)
        elif k == "setups":
            for j, s in enumerate(_list(v, ctx, where)):
                _setup(s, ctx, f"{where}.{j}", setups)
        elif k == "pressure":  # a study pressure of the setup: the record has its curve
            ps = _setup(args["setup"], ctx, f"{w}.setup", setups).pressures
            if _number(v, ctx, where) not in ps:
                _fail(ctx, where, f"expected one of {args['setup']}'s pressures {list(ps)} (its curves), got {v!r}")
        elif k in ("of", "to"):  # a reference state
            st = _list(v, ctx, where)
            if len(st) != 2:
                _fail(ctx, where, f"expected [setup, dp0 / p_at or minimum], got {_show(v)}")
            s = _setup(st[0], ctx, where, setups)
            if st[1] != "minimum" and _number(st[1], ctx, where) not in (0.0, s.study_min):
                _fail(ctx, where, f"expected a reference state: 0, {s.study_min:g} (the study's minimum) or minimum")
        elif k == "layers":
            for j, layer in enumerate(_list(v, ctx, where)):
                if layer not in LAYER_NAMES:
                    _fail(ctx, f"{where}.{j}", f"expected one of {', '.join(LAYER_NAMES)}, got {_show(layer)}")
        elif k == "position":
            rng = _list(v, ctx, where)
            if len(rng) != 2 or _number(rng[0], ctx, where) > _number(rng[1], ctx, where):
                _fail(ctx, where, f"expected [lo, hi] with lo <= hi, got {_show(v)}")
        elif k == "flag":
            _text(v, ctx, where)
    return name, args


def _setup(v, ctx: str, w: str, setups: dict) -> Setup:
    if v not in setups:
        _fail(ctx, w, f"expected one of the setups {', '.join(setups)}, got {v!r}")
    return setups[v]


def _check_template(t: str, names, ctx: str, w: str) -> None:
    try:
        fields = [f for _, f, _, _ in string.Formatter().parse(t) if f is not None]
    except ValueError as exc:
        _fail(ctx, w, f"expected a str.format template ({exc}), got {t!r}")
    for f in fields:
        root = f.split(".")[0].split("[")[0]
        if root not in names:
            _fail(ctx, w, f"unknown placeholder {{{root}}}; expected one of {', '.join(names)}")


def _mapping(v, ctx: str, w: str, allowed=None, required=()) -> dict:
    if not isinstance(v, dict):
        _fail(ctx, w, f"expected a mapping, got {_show(v)}")
    for k in v:
        if allowed is not None and k not in allowed:
            _fail(ctx, f"{w}.{k}" if w else str(k), f"unknown key; allowed: {', '.join(allowed)}")
    for k in required:
        if k not in v:
            _fail(ctx, f"{w}.{k}" if w else k, "required key missing")
    return v


def _list(v, ctx: str, w: str) -> list:
    if not isinstance(v, list):
        _fail(ctx, w, f"expected a list, got {_show(v)}")
    return v


def _number(v, ctx: str, w: str, positive=False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        _fail(ctx, w, f"expected a finite number, got {_show(v)}")
    if positive and not v > 0:
        _fail(ctx, w, f"expected a positive number, got {v:g}")
    return v


def _text(v, ctx: str, w: str) -> str:
    if not isinstance(v, str):
        _fail(ctx, w, f"expected a string, got {_show(v)}")
    return v


def _name(v, ctx: str, w: str) -> str:
    if not isinstance(v, str) or not v or any(ch.isspace() for ch in v):
        _fail(ctx, w, f"expected a name without spaces, got {_show(v)}")
    return v


def _show(v) -> str:
    s = repr(v)
    return s if len(s) <= 40 else s[:37] + "..."
