"""Study specs: free scene keys with bounds, quantities computed from runs, and targets.

A spec (YAML) is shared by `tisim calibrate` (fit the keys to the targets) and
`tools/sensitivity.py` (global sensitivity of the quantities to the keys):

    name: study                      # study name (Optuna study, output labels)
    seed: 1                          # every random choice follows from it
    trials: 60                       # calibrate: trials per study
    overrides: [symmetry=half]       # applied to every run (e.g. the resolution)
    confirm_overrides: [...]         # calibrate: the best point rerun with these instead
    pressure_key: gas.initial_pressure_ratio
    scenes: {single: scenes/single_bubble.yaml, double: scenes/double_bubble.yaml}  # relative to the spec
    parameters:
      width:                         # a name usable in the expressions below
        range: [4.0e-3, 14.0e-3]     # or choices: [free, seams] (categorical)
        scale: linear                # or log
        mode: search                 # categorical only: search, or per_value (one study per value)
        source: why these bounds     # required: where the range comes from
        set:                         # scene -> keys set to the value, or {key: expression}
          single: [bubbles.0.width]
          double: {bubbles.0.width: width, bubbles.0.center_x: "width / 2 + gap / 2"}
    quantities:                      # named numbers computed from runs of one point
      single_min: {kind: min_pressure, scene: single, range: [0, 0.7], tol: 0.025, initial: [0, 0.1, 0.3, 0.5, 0.7]}
      single_F:   {kind: force, scene: single, pressure: 0.3, displacement: 3.0e-3}
      eps_s:      {kind: strain_at_force, scene: single, pressure: 0.3, force: 104}
      peak:       {kind: summary, scene: single, pressure: 0.3, key: max_volumetric_strain_soft_tissue}
      ratio:      {kind: ratio, of: [eps_d, eps_s]}
    targets:                         # calibrate: the objective sum w ((q - value) / tolerance)^2
      - {quantity: single_min, value: 0.3, tolerance: 0.05, weight: 1}
    pareto: [single_min, double_min] # calibrate: the trade-off figure between two targets

Expressions are arithmetic (+ - * / **, parentheses, numbers, min, max, sqrt) in the
parameter names; a categorical value is a string and can only be set directly.
This module reads and checks a spec; `tisim.calibrate` runs it.
"""

from __future__ import annotations

import ast
import hashlib
import json
import math
import operator
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from .scene import SceneError, load_scene, parse_yaml

QUANTITY_KINDS = ("min_pressure", "force", "strain_at_force", "summary", "ratio")
TOP_KEYS = (
    "name",
    "seed",
    "trials",
    "startup_trials",
    "overrides",
    "confirm_overrides",
    "pressure_key",
    "scenes",
    "parameters",
    "quantities",
    "targets",
    "pareto",
    "description",
)


@dataclass(frozen=True)
class Parameter:
    """One free input: a float in [lo, hi] (log: searched in log space) or one of `choices`."""

    name: str
    lo: float = 0.0
    hi: float = 1.0
    log: bool = False
    choices: tuple = ()  # non-empty: categorical
    per_value: bool = False  # categorical: one study per value instead of searching it
    sets: tuple = ()  # ((scene name, scene key, expression text), ...)
    source: str = ""

    @property
    def categorical(self) -> bool:
        return bool(self.choices)

    def from_unit(self, u: float):
        """The value at unit coordinate u in [0, 1] (categorical: the choices evenly)."""
        if self.categorical:
            k = len(self.choices)
            return self.choices[min(int(u * k), k - 1)]
        if self.log:
            return math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)


@dataclass(frozen=True)
class Quantity:
    """A number computed from the runs of one point (see the module docstring for the kinds)."""

    name: str
    kind: str
    scene: str = ""
    pressure: float = 0.0  # dp0 / p_at of the run (force, strain_at_force, summary)
    displacement: float | None = None  # m (force; None: the scene's maximum)
    force: float = 0.0  # N/m (strain_at_force)
    key: str = ""  # summary.json key (summary)
    range: tuple = (0.0, 0.7)  # min_pressure: searched dp0 / p_at
    tol: float = 0.025  # min_pressure: tolerance of the search
    initial: tuple = ()  # min_pressure: first-round pressures (default: 5 equally spaced)
    of: tuple = ()  # ratio: (numerator, denominator) quantity names


@dataclass(frozen=True)
class Target:
    quantity: str
    value: float
    tolerance: float
    weight: float = 1.0


@dataclass(frozen=True)
class Spec:
    """A checked spec; `path` is the spec file, scene paths are absolute."""

    path: Path
    name: str
    seed: int
    trials: int
    startup_trials: int
    overrides: tuple
    confirm_overrides: tuple
    pressure_key: str
    scenes: dict  # name -> Path
    parameters: tuple  # Parameter
    quantities: dict  # name -> Quantity, in dependency order (ratios last)
    targets: tuple  # Target
    pareto: tuple  # () or two target quantity names
    raw: dict = field(default_factory=dict, compare=False)

    def digest(self) -> str:
        """Hash of everything that decides the trials' results (not the trial count): a resumed
        calibration must have the same digest."""
        keep = {k: v for k, v in self.raw.items() if k not in ("trials", "description", "confirm_overrides")}
        keep["scene_texts"] = {n: p.read_text() for n, p in sorted(self.scenes.items())}
        return hashlib.sha256(json.dumps(keep, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def parameter(self, name: str) -> Parameter:
        return next(p for p in self.parameters if p.name == name)


# ----------------------------------------------------------------------------- expressions

_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}
_BINOPS[ast.Pow] = operator.pow
_FUNCS = {"min": min, "max": max, "sqrt": math.sqrt}


def parse_expression(text: str, names, where: str) -> ast.Expression:
    """Parse and check an arithmetic expression in `names` (SceneError naming `where`)."""
    try:
        tree = ast.parse(str(text), mode="eval")
    except SyntaxError:
        raise SceneError(f"{where}: {text!r}: expected an arithmetic expression in the parameter names") from None
    for node in ast.walk(tree):
        ok = (
            isinstance(
                node,
                (
                    ast.Expression,
                    ast.BinOp,
                    ast.UnaryOp,
                    ast.USub,
                    ast.UAdd,
                    ast.Constant,
                    ast.Name,
                    ast.Call,
                    ast.Load,
                ),
            )
            or type(node) in _BINOPS
        )
        if isinstance(node, ast.Constant) and not isinstance(node.value, (int, float)):
            ok = False
        if isinstance(node, ast.Name) and node.id not in names and node.id not in _FUNCS:
            raise SceneError(f"{where}: {text!r}: unknown name {node.id!r}; expected one of {sorted(names)}")
        if isinstance(node, ast.Call) and not (isinstance(node.func, ast.Name) and node.func.id in _FUNCS):
            ok = False
        if not ok:
            raise SceneError(f"{where}: {text!r}: only numbers, parameter names, + - * / ** and min/max/sqrt allowed")
    return tree


def evaluate_expression(text: str, values: dict):
    """The value of a checked expression for the parameter `values` (a bare name may be categorical)."""
    tree = ast.parse(str(text), mode="eval").body

    def ev(n):
        if isinstance(n, ast.Constant):
            return n.value
        if isinstance(n, ast.Name):
            return values[n.id]
        if isinstance(n, ast.UnaryOp):
            return -ev(n.operand) if isinstance(n.op, ast.USub) else ev(n.operand)
        if isinstance(n, ast.BinOp):
            return _BINOPS[type(n.op)](ev(n.left), ev(n.right))
        return _FUNCS[n.func.id](*[ev(a) for a in n.args])

    return ev(tree)


# ----------------------------------------------------------------------------- loading


def _num(v, where: str, positive=False, integer=False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SceneError(f"{where}: {v!r}: expected a finite number")
    if integer and int(v) != v:
        raise SceneError(f"{where}: {v!r}: expected a whole number")
    if positive and not v > 0:
        raise SceneError(f"{where}: {v!r}: expected a positive number")
    return int(v) if integer else float(v)


def _mapping(v, where: str, allowed=None) -> dict:
    if not isinstance(v, dict):
        raise SceneError(f"{where}: expected a mapping, got {type(v).__name__}")
    if allowed is not None:
        for k in v:
            if k not in allowed:
                raise SceneError(f"{where}.{k}: unknown key; expected one of {', '.join(allowed)}")
    return v


def _strings(v, where: str) -> tuple:
    if v is None:
        return ()
    if not isinstance(v, list) or not all(isinstance(s, str) for s in v):
        raise SceneError(f"{where}: expected a list of key=value strings")
    return tuple(v)


def _require(d: dict, key: str, where: str):
    if key not in d:
        raise SceneError(f"{where}.{key}: missing; expected it")
    return d[key]


def load_spec(path, only_targets=None) -> Spec:
    """Read and check a spec file; SceneError `file: key: problem` on anything wrong.
    `only_targets`: keep only these targets (quantity names) and the quantities they need
    (a calibration of part of the spec: recorded in its digest).
    Every scene is loaded with the spec's overrides and each parameter's keys, so a wrong key
    fails here, before any run."""
    path = Path(path)
    ctx = str(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise SceneError(f"{ctx}: cannot read file: {exc.strerror}") from None
    raw = parse_yaml(text, ctx)
    top = _mapping(raw, f"{ctx}: <top>", TOP_KEYS)
    name = str(top.get("name", path.stem))
    seed = _num(top.get("seed", 0), f"{ctx}: seed", integer=True)
    trials = _num(top.get("trials", 50), f"{ctx}: trials", positive=True, integer=True)
    startup = _num(top.get("startup_trials", 10), f"{ctx}: startup_trials", positive=True, integer=True)
    pkey = str(top.get("pressure_key", "gas.initial_pressure_ratio"))
    overrides = _strings(top.get("overrides"), f"{ctx}: overrides")
    confirm = _strings(top.get("confirm_overrides"), f"{ctx}: confirm_overrides")

    scenes = {}
    for sname, sp in _mapping(_require(top, "scenes", f"{ctx}: <top>"), f"{ctx}: scenes").items():
        p = Path(str(sp))
        p = p if p.is_absolute() else (path.parent / p).resolve()
        if not p.is_file():
            raise SceneError(f"{ctx}: scenes.{sname}: {sp}: expected a scene file (relative to the spec)")
        scenes[str(sname)] = p
    if not scenes:
        raise SceneError(f"{ctx}: scenes: expected at least one scene")

    params_raw = _mapping(_require(top, "parameters", f"{ctx}: <top>"), f"{ctx}: parameters")
    names = set(params_raw)
    parameters = []
    for pname, pr in params_raw.items():
        w = f"{ctx}: parameters.{pname}"
        if not str(pname).isidentifier():
            raise SceneError(f"{w}: expected a name usable in expressions (letters, digits, _)")
        pr = _mapping(pr, w, ("range", "scale", "choices", "mode", "set", "source"))
        if not str(pr.get("source", "")).strip():
            raise SceneError(f"{w}.source: missing; expected the source or reason of the bounds")
        sets = []
        for sname, keys in _mapping(_require(pr, "set", w), f"{w}.set").items():
            if sname not in scenes:
                raise SceneError(f"{w}.set.{sname}: unknown scene; expected one of {', '.join(scenes)}")
            pairs = [(k, pname) for k in keys] if isinstance(keys, list) else list(_mapping(keys, f"{w}.set").items())
            for k, expr in pairs:
                parse_expression(expr, names, f"{w}.set.{sname}.{k}")
                sets.append((str(sname), str(k), str(expr)))
        if "choices" in pr:
            ch = pr["choices"]
            if not isinstance(ch, list) or len(ch) < 2 or len(set(map(str, ch))) != len(ch):
                raise SceneError(f"{w}.choices: expected a list of at least two different values")
            mode = pr.get("mode", "search")
            if mode not in ("search", "per_value"):
                raise SceneError(f"{w}.mode: {mode!r}: expected search or per_value")
            if "range" in pr:
                raise SceneError(f"{w}.range: a parameter has either range or choices, not both")
            parameters.append(Parameter(str(pname), choices=tuple(ch), per_value=mode == "per_value", sets=tuple(sets)))
        else:
            rng = _require(pr, "range", w)
            if not isinstance(rng, list) or len(rng) != 2:
                raise SceneError(f"{w}.range: expected [lo, hi]")
            lo, hi = (_num(v, f"{w}.range") for v in rng)
            scale = pr.get("scale", "linear")
            if scale not in ("linear", "log"):
                raise SceneError(f"{w}.scale: {scale!r}: expected linear or log")
            if not hi > lo or (scale == "log" and not lo > 0):
                raise SceneError(f"{w}.range: [{lo:g}, {hi:g}]: expected lo < hi" + (" and lo > 0" * (scale == "log")))
            if "mode" in pr:
                raise SceneError(f"{w}.mode: only for a categorical parameter (choices)")
            parameters.append(Parameter(str(pname), lo, hi, scale == "log", sets=tuple(sets)))
        parameters[-1] = Parameter(**{**parameters[-1].__dict__, "source": str(pr["source"]).strip()})
    for p in parameters:  # a categorical value is a string: it cannot enter arithmetic
        for other in parameters:
            for _, k, expr in other.sets:
                if (
                    p.categorical
                    and expr.strip() != p.name
                    and p.name in {n.id for n in ast.walk(ast.parse(expr, mode="eval")) if isinstance(n, ast.Name)}
                ):
                    raise SceneError(
                        f"{ctx}: parameters.{other.name}.set: {k}: categorical {p.name} used in arithmetic"
                    )

    quantities = {}
    qraw = _mapping(_require(top, "quantities", f"{ctx}: <top>"), f"{ctx}: quantities")
    for qname, qr in qraw.items():
        quantities[str(qname)] = _quantity(str(qname), qr, f"{ctx}: quantities.{qname}", scenes, qraw)
    order = [q for q in quantities.values() if q.kind != "ratio"]
    ratios = [q for q in quantities.values() if q.kind == "ratio"]
    while ratios:  # ratios of ratios: after what they divide
        ready = [q for q in ratios if all(o in {x.name for x in order} for o in q.of)]
        if not ready:
            raise SceneError(f"{ctx}: quantities.{ratios[0].name}.of: the ratios refer to each other in a cycle")
        order += ready
        ratios = [q for q in ratios if q not in ready]
    quantities = {q.name: q for q in order}

    targets = []
    for i, tr in enumerate(top.get("targets") or []):
        w = f"{ctx}: targets.{i}"
        tr = _mapping(tr, w, ("quantity", "value", "tolerance", "weight"))
        q = str(_require(tr, "quantity", w))
        if q not in quantities:
            raise SceneError(f"{w}.quantity: {q!r}: unknown; expected one of {', '.join(quantities)}")
        targets.append(
            Target(
                q,
                _num(_require(tr, "value", w), f"{w}.value"),
                _num(_require(tr, "tolerance", w), f"{w}.tolerance", positive=True),
                _num(tr.get("weight", 1.0), f"{w}.weight", positive=True),
            )
        )
    pareto = tuple(top.get("pareto") or ())
    if pareto and (len(pareto) != 2 or not all(q in {t.quantity for t in targets} for q in pareto)):
        raise SceneError(f"{ctx}: pareto: {list(pareto)}: expected two quantities that have targets")

    spec = Spec(
        path, name, seed, trials, startup, overrides, confirm, pkey, scenes, tuple(parameters), quantities,
        tuple(targets), pareto, raw,
    )  # fmt: skip
    _check_scenes(spec, ctx)
    return spec if only_targets is None else _restrict(spec, list(only_targets), ctx)


def _restrict(spec: Spec, names: list, ctx: str) -> Spec:
    have = {t.quantity for t in spec.targets}
    for n in names:
        if n not in have:
            raise SceneError(f"{ctx}: --targets: {n!r}: expected one of the targets {', '.join(sorted(have))}")
    keep, todo = set(), list(names)
    while todo:  # the targets' quantities and what their ratios divide
        q = spec.quantities[todo.pop()]
        keep.add(q.name)
        todo += [o for o in q.of if o not in keep]
    quantities = {n: q for n, q in spec.quantities.items() if n in keep}
    scenes = {q.scene for q in quantities.values() if q.scene}
    parameters = tuple(p for p in spec.parameters if any(s in scenes for s, _, _ in p.sets))
    raw = dict(spec.raw, only_targets=names)
    pareto = spec.pareto if all(q in names for q in spec.pareto) else ()
    return dataclasses.replace(
        spec, name=f"{spec.name}[{','.join(names)}]", parameters=parameters, quantities=quantities,
        scenes={n: p for n, p in spec.scenes.items() if n in scenes},
        targets=tuple(t for t in spec.targets if t.quantity in names), pareto=pareto, raw=raw,
    )  # fmt: skip


def _quantity(name: str, qr, where: str, scenes: dict, all_q: dict) -> Quantity:
    qr = _mapping(qr, where)
    kind = _require(qr, "kind", where)
    if kind not in QUANTITY_KINDS:
        raise SceneError(f"{where}.kind: {kind!r}: expected one of {', '.join(QUANTITY_KINDS)}")
    allowed = {
        "min_pressure": ("kind", "scene", "range", "tol", "initial"),
        "force": ("kind", "scene", "pressure", "displacement"),
        "strain_at_force": ("kind", "scene", "pressure", "force"),
        "summary": ("kind", "scene", "pressure", "key"),
        "ratio": ("kind", "of"),
    }[kind]
    _mapping(qr, where, allowed)
    if kind == "ratio":
        of = qr.get("of")
        if not isinstance(of, list) or len(of) != 2 or not all(o in all_q and o != name for o in of):
            raise SceneError(f"{where}.of: expected [numerator, denominator], two other quantity names")
        return Quantity(name, kind, of=tuple(of))
    scene = _require(qr, "scene", where)
    if scene not in scenes:
        raise SceneError(f"{where}.scene: {scene!r}: unknown; expected one of {', '.join(scenes)}")
    kw = {}
    if kind == "min_pressure":
        rng = qr.get("range", [0.0, 0.7])
        if not isinstance(rng, list) or len(rng) != 2 or not _num(rng[1], f"{where}.range") > _num(rng[0], where):
            raise SceneError(f"{where}.range: expected [lo, hi] with lo < hi")
        kw["range"] = (float(rng[0]), float(rng[1]))
        kw["tol"] = _num(qr.get("tol", 0.025), f"{where}.tol", positive=True)
        init = qr.get("initial", [])
        if not isinstance(init, list):
            raise SceneError(f"{where}.initial: expected a list of pressures")
        kw["initial"] = tuple(_num(v, f"{where}.initial") for v in init)
    else:
        kw["pressure"] = _num(_require(qr, "pressure", where), f"{where}.pressure")
    if kind == "force" and qr.get("displacement") is not None:
        kw["displacement"] = _num(qr["displacement"], f"{where}.displacement", positive=True)
    if kind == "strain_at_force":
        kw["force"] = _num(_require(qr, "force", where), f"{where}.force", positive=True)
    if kind == "summary":
        kw["key"] = str(_require(qr, "key", where))
    return Quantity(name, kind, str(scene), **kw)


def assignments(spec: Spec, values: dict) -> dict:
    """scene name -> `key=value` strings for the point `values` (parameter name -> value)."""
    out = {s: [] for s in spec.scenes}
    for p in spec.parameters:
        for sname, key, expr in p.sets:
            if sname not in out:  # a scene that a restricted spec does not run
                continue
            v = evaluate_expression(expr, values)
            out[sname].append(f"{key}={v!r}" if isinstance(v, float) else f"{key}={v}")
    return out


def _check_scenes(spec: Spec, ctx: str) -> None:
    """Each parameter's keys alone at the middle of its range (a wrong key fails here, naming the
    parameter and key). Points whose keys together make an invalid scene are failed trials,
    not a bad spec: bounds are boxes, valid geometry need not be."""
    mid = {p.name: p.from_unit(0.5) for p in spec.parameters}
    for p in spec.parameters:
        for sname, key, expr in p.sets:
            v = evaluate_expression(expr, mid)
            a = f"{key}={v!r}" if isinstance(v, float) else f"{key}={v}"
            try:
                load_scene(spec.scenes[sname], list(spec.overrides) + [a])
            except SceneError as exc:
                raise SceneError(f"{ctx}: parameters.{p.name}.set.{sname}.{key}: {exc}") from None
