"""Global sensitivity of a few scalar outputs to a handful of input factors (a thin wrapper around SALib).

Designs and analyses work in the unit cube [0, 1]^D: `Factor.value` maps each unit coordinate to the
factor's value (linear, log-uniform or categorical), so the caller evaluates plain dicts
{factor name: value} (e.g. dotted scene keys) and never sees SALib's problem bounds.

Consequences of the unit-cube coordinates:
- Morris mu_star / mu / sigma are in output units per full factor range (an elementary effect is
  the output change divided by the step in the unit coordinate), so factors of different units
  compare directly; for a log factor the range is the log range.
- a categorical factor's unit coordinate selects one of its k levels (k equal bins), so its index
  measures the effect of switching between levels (in their listed order for Morris). A Morris step
  is still divided by the unit step delta = levels / (2 (levels - 1)): with 2 categories on the default
  4-level grid every step switches the category and mu* = |effect of the switch| / delta (1.5 x).

Failed evaluations are NaN in the output arrays: the analyses drop, per output, every Morris
trajectory (D + 1 consecutive rows) or Saltelli block (D + 2 consecutive rows) that holds one.

Typical use::

    U, points = sobol_design(factors, 64)
    outputs = {"stiffness": np.array([run(p) for p in points])}
    result = sobol_indices(factors, U, outputs)
    print(markdown_table(result, "sobol"))
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .result import draws_figure

MIN_GROUPS = 2  # trajectories (Morris) or base samples (Sobol) needed for a spread and a confidence interval
_LEVEL_EPS = 1e-9  # unit coordinates on a level boundary (Morris grid points k/(levels-1)) must not round down


@dataclass(frozen=True)
class Factor:
    """One input: a float range [lo, hi] (log: sampled uniformly in log space), or categorical `levels`
    (a tuple of values; lo/hi unused). Units are the caller's (SI for scene keys)."""

    name: str  # e.g. a dotted scene key "bubbles.0.width" or any label
    lo: float = 0.0
    hi: float = 1.0
    log: bool = False
    levels: tuple = ()  # non-empty: categorical

    def __post_init__(self):
        if self.levels:
            return
        if not self.lo < self.hi:
            raise ValueError(f"factor {self.name}: need lo < hi, got [{self.lo:g}, {self.hi:g}]")
        if self.log and self.lo <= 0:
            raise ValueError(f"factor {self.name}: a log range needs lo > 0, got {self.lo:g}")

    @property
    def categorical(self) -> bool:
        return bool(self.levels)

    def value(self, u: float):
        """The factor value at unit coordinate u in [0, 1]: lo + u (hi - lo); log: lo (hi / lo)^u;
        categorical: levels[min(int(u k), k - 1)] for k levels (k equal bins of the unit interval)."""
        u = float(u)
        if not 0.0 <= u <= 1.0:
            raise ValueError(f"factor {self.name}: unit coordinate {u:g} outside [0, 1]")
        if self.levels:
            k = len(self.levels)
            return self.levels[min(int(u * k + _LEVEL_EPS), k - 1)]
        if self.log:
            return float(math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo))))
        return float(self.lo + u * (self.hi - self.lo))


def problem(factors) -> dict:
    """SALib's problem dict for `factors` in the unit cube (names, bounds [[0, 1]] * D)."""
    names = [f.name for f in factors]
    if len(set(names)) != len(names):
        raise ValueError(f"factor names must be unique: {names}")
    return {"num_vars": len(names), "names": names, "bounds": [[0.0, 1.0]] * len(names)}


def _points(factors, U: np.ndarray) -> list[dict]:
    """One dict {factor name: value} per row of the unit-cube matrix U."""
    return [{f.name: f.value(u) for f, u in zip(factors, row)} for row in U]


# ----------------------------------------------------------------------------- Morris


def morris_design(factors, trajectories: int, levels: int = 4, seed: int = 0) -> tuple[np.ndarray, list[dict]]:
    """Morris elementary-effects design: (U, points), U the (trajectories (D + 1), D) unit-cube matrix
    (SALib.sample.morris.sample on a `levels`-level grid, `levels` even), points one dict per row."""
    from SALib.sample import morris

    U = morris.sample(problem(factors), trajectories, num_levels=levels, seed=seed)
    return U, _points(factors, U)


def morris_indices(factors, U: np.ndarray, outputs: dict, levels: int = 4, seed: int = 0) -> dict:
    """Morris indices per output: {output: {"trajectories_used": int, "effects_used": {factor: int},
    "rows": [...]}}, rows one per factor {"factor", "mu_star", "mu_star_conf", "sigma", "mu"} sorted by
    mu_star descending (output units per full factor range). With every trajectory complete these are
    SALib's; a NaN output (a failed point) removes only the two elementary effects it enters, and the
    indices come from the effects left (`elementary_effects`; a factor with fewer than 2 gets NaN)."""
    from SALib.analyze import morris

    prob = problem(factors)
    size = len(factors) + 1
    result = {}
    for name, y in outputs.items():
        y = _check_output(name, y, U, size)
        keep = _complete_groups(y, size)
        effects = elementary_effects(U, y, size)
        if keep.all() and keep.sum() >= MIN_GROUPS:
            si = morris.analyze(prob, U, y, num_levels=levels, seed=seed)
            rows = [
                {"factor": f.name, **{k: float(si[k][i]) for k in ("mu_star", "mu_star_conf", "sigma", "mu")}}
                for i, f in enumerate(factors)
            ]
        else:
            rng = np.random.default_rng(seed)
            rows = [_effect_row(f.name, effects[i], rng) for i, f in enumerate(factors)]
        result[name] = {
            "trajectories_used": int(keep.sum()),
            "effects_used": {f.name: len(effects[i]) for i, f in enumerate(factors)},
            "rows": _sorted(rows, "mu_star"),
        }
    return result


def elementary_effects(U: np.ndarray, y: np.ndarray, size: int) -> list[np.ndarray]:
    """Per factor, the elementary effects (y_b - y_a) / (u_b - u_a) of every step of every trajectory
    (`size` = D + 1 rows each) whose two points have finite outputs: Morris's definition, as SALib's."""
    D = U.shape[1]
    out = [[] for _ in range(D)]
    for g in range(len(y) // size):
        for t in range(g * size, (g + 1) * size - 1):
            du = U[t + 1] - U[t]
            i = int(np.argmax(np.abs(du)))
            if np.isfinite(y[t]) and np.isfinite(y[t + 1]) and du[i] != 0:
                out[i].append((y[t + 1] - y[t]) / du[i])
    return [np.array(e, dtype=float) for e in out]


def _effect_row(name: str, ee: np.ndarray, rng, resamples: int = 1000) -> dict:
    """mu*, its 95 % bootstrap half-width (as SALib computes it), sigma and mu of the effects `ee`."""
    if len(ee) < MIN_GROUPS:
        return _nan_row(name, ("mu_star", "mu_star_conf", "sigma", "mu"))
    boot = np.abs(ee[rng.integers(0, len(ee), size=(resamples, len(ee)))]).mean(axis=1)
    return {
        "factor": name,
        "mu_star": float(np.abs(ee).mean()),
        "mu_star_conf": float(1.96 * boot.std(ddof=1)),
        "sigma": float(ee.std(ddof=1)),
        "mu": float(ee.mean()),
    }


# ----------------------------------------------------------------------------- Sobol


def sobol_design(factors, n: int, seed: int = 0) -> tuple[np.ndarray, list[dict]]:
    """Saltelli design for first- and total-order Sobol indices: (U, points), U the (n (D + 2), D)
    unit-cube matrix (scrambled Sobol' sequence seeded with `seed`), n base samples, a power of 2."""
    from SALib.sample import sobol

    if n < 1 or n & (n - 1):
        raise ValueError(f"sobol_design: n must be a power of 2 (Sobol' sequence balance), got {n}")
    U = sobol.sample(problem(factors), n, calc_second_order=False, scramble=True, seed=seed)
    return U, _points(factors, U)


def sobol_indices(factors, U: np.ndarray, outputs: dict, seed: int = 0) -> dict:
    """First- and total-order Sobol indices per output: {output: {"samples_used": int, "rows": [...]}}, rows
    one per factor {"factor", "S1", "S1_conf", "ST", "ST_conf"} sorted by ST descending. Saltelli blocks
    with a NaN output are dropped (samples_used: base samples kept); under 2 left, the indices are NaN."""
    from SALib.analyze import sobol

    prob = problem(factors)
    size = len(factors) + 2
    result = {}
    for name, y in outputs.items():
        y = _check_output(name, y, U, size)
        keep = _complete_groups(y, size)
        rows = [_nan_row(f.name, ("S1", "S1_conf", "ST", "ST_conf")) for f in factors]
        if keep.sum() >= MIN_GROUPS:
            with warnings.catch_warnings():
                # dropped blocks leave a count that is not a power of 2: the estimators stay valid
                warnings.filterwarnings("ignore", message=".*power of 2.*")
                # SALib's sobol.analyze treats seed 0 as unseeded (`if seed:`); a Generator keeps it reproducible
                si = sobol.analyze(
                    prob, y[np.repeat(keep, size)], calc_second_order=False, seed=np.random.default_rng(seed)
                )
            rows = [
                {"factor": f.name, **{k: float(si[k][i]) for k in ("S1", "S1_conf", "ST", "ST_conf")}}
                for i, f in enumerate(factors)
            ]
        result[name] = {"samples_used": int(keep.sum()), "rows": _sorted(rows, "ST")}
    return result


# ----------------------------------------------------------------------------- shared


def _check_output(name: str, y, U: np.ndarray, size: int) -> np.ndarray:
    """The output as a float vector with one value per design row (ValueError otherwise)."""
    y = np.asarray(y, dtype=float).ravel()
    if len(y) != len(U) or len(U) % size:
        raise ValueError(f"output {name}: {len(y)} values for a design of {len(U)} rows in groups of {size}")
    return y


def _complete_groups(y: np.ndarray, size: int) -> np.ndarray:
    """(G,) bool: groups of `size` consecutive rows (trajectories, Saltelli blocks) with no NaN."""
    return ~np.isnan(y.reshape(-1, size)).any(axis=1)


def _nan_row(factor: str, keys) -> dict:
    return {"factor": factor, **{k: float("nan") for k in keys}}


def _sorted(rows: list[dict], key: str) -> list[dict]:
    """Rows by `key` descending; NaN rows (nothing to rank) keep the factor order, after the others."""
    return sorted(rows, key=lambda r: (math.isnan(r[key]), -r[key] if not math.isnan(r[key]) else 0.0))


def _used(entry: dict) -> str:
    """'T complete trajectories, e-E effects per factor' or 'n samples' of one output's result."""
    if "trajectories_used" in entry:
        e = entry.get("effects_used", {}).values()
        per = f", {min(e)}-{max(e)} effects per factor" if e else ""
        return f"{entry['trajectories_used']} complete trajectories{per}"
    return f"{entry['samples_used']} samples"


def _check_method(method: str) -> None:
    if method not in ("morris", "sobol"):
        raise ValueError(f"method must be 'morris' or 'sobol', got {method!r}")


# ----------------------------------------------------------------------------- reporting


@draws_figure
def plot_indices(result: dict, path, method: str, title: str = "") -> None:
    """One horizontal bar chart per output into the PNG `path`: mu_star with its confidence interval
    (Morris), or S1 and ST side by side with theirs (Sobol); the most influential factor on top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .result import save_figure

    _check_method(method)
    names = list(result)
    ncols = min(len(names), 3)
    nrows = math.ceil(len(names) / ncols)
    n_factors = max(len(result[n]["rows"]) for n in names)
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(4.2 * ncols, (0.35 * n_factors + 1.3) * nrows), dpi=120, squeeze=False
    )
    for ax, name in zip(axes.flat, names):
        (_bars_morris if method == "morris" else _bars_sobol)(ax, result[name]["rows"])
        ax.set_title(f"{name} ({_used(result[name])})", fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    for ax in list(axes.flat)[len(names) :]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)


def _bars_morris(ax, rows: list[dict]) -> None:
    y = np.arange(len(rows))
    ax.barh(y, [r["mu_star"] for r in rows], xerr=[r["mu_star_conf"] for r in rows], color="C0", capsize=2)
    ax.set_yticks(y, [r["factor"] for r in rows], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("mu* [output units per factor range]")


def _bars_sobol(ax, rows: list[dict]) -> None:
    y = np.arange(len(rows))
    h = 0.4
    for off, key, colour in ((-h / 2, "S1", "C0"), (h / 2, "ST", "C1")):
        vals = [r[key] for r in rows]
        ax.barh(y + off, vals, h, xerr=[r[f"{key}_conf"] for r in rows], color=colour, capsize=2, label=key)
    ax.set_yticks(y, [r["factor"] for r in rows], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("Sobol index")
    ax.legend(fontsize=8)


def markdown_table(result: dict, method: str, top: int = 3) -> str:
    """A markdown table, one row per output, with its `top` most influential factors (by mu_star for
    Morris, ST for Sobol) and their indices, most influential first."""
    _check_method(method)
    head = "| output | evaluations used | " + " | ".join(f"#{i + 1}" for i in range(top)) + " |"
    lines = [head, "|" + "---|" * (top + 2)]
    for name, entry in result.items():
        cells = [_cell(r, method) for r in entry["rows"][:top]]
        cells += [""] * (top - len(cells))
        lines.append(f"| {name} | {_used(entry)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _cell(row: dict, method: str) -> str:
    """'`factor` 0.61 (ST), 0.55 (S1)' or '`factor` 10 (mu*), 0 (sigma)'."""
    if method == "morris":
        return f"`{row['factor']}` {row['mu_star']:.3g} (mu*), {row['sigma']:.3g} (sigma)"
    return f"`{row['factor']}` {row['ST']:.3g} (ST), {row['S1']:.3g} (S1)"
