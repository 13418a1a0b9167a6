"""Figures of `tisim reproduce` (PNG, SI axes in mm for readability).

fig3_shapes.png            undeformed and inflated bubbles with the fingertip outline at touch
fig4_force_displacement.png force-displacement families, single and double
stiffness_vs_pressure.png  secant stiffness against the initial pressure, with the searched points
fig5_single_maps.png       vertical displacement and volumetric strain at the reference force
fig6_double_maps.png       the same for the double bubble
Half models are mirrored about x = 0 for display.
"""

from __future__ import annotations

import numpy as np

from .result import Fields, load_fields, save_figure


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _mirrored(fields: Fields) -> bool:
    return fields.force_factor == 2.0


def _boundary_edges(fields: Fields) -> np.ndarray:
    """(B, 2) solid-mesh edges that belong to one element only (outer skin and bone hole),
    without the symmetry line of a half model."""
    e = fields.elem_nodes
    edges = np.concatenate([e[:, [0, 1]], e[:, [1, 2]], e[:, [2, 3]], e[:, [3, 0]]])
    key = np.sort(edges, axis=1)
    uniq, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    b = uniq[cnt == 1]
    if _mirrored(fields):
        X = fields.node_X
        b = b[~((np.abs(X[b[:, 0], 0]) < 1e-12) & (np.abs(X[b[:, 1], 0]) < 1e-12))]
    return b


def _segments(x: np.ndarray, pairs: np.ndarray, mirror: bool) -> list:
    segs = [x[pairs].tolist()]
    if mirror:
        m = x * np.array([-1.0, 1.0])
        segs.append(m[pairs].tolist())
    return [s for group in segs for s in group]


def _draw_lines(ax, x, pairs, mirror, **kw):
    from matplotlib.collections import LineCollection

    ax.add_collection(LineCollection(np.array(_segments(x * 1e3, pairs, mirror)), **kw))


def _plate(ax, xlim):
    ax.axhline(0.0, color="0.3", lw=2)
    ax.fill_between(xlim, -0.6, 0.0, color="0.85", zorder=0)


def plot_shapes(path, family: dict, titles: dict) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, len(family), figsize=(6.0 * len(family), 4.6), dpi=120)
    for ax, (name, cases) in zip(np.atleast_1d(axes), family.items()):
        cmap = plt.get_cmap("viridis")
        for i, c in enumerate(cases):
            f = load_fields(c.outdir)
            nf, mir = f.n_finger_nodes, _mirrored(f)
            col = cmap(i / max(len(cases) - 1, 1))
            p = dict(c.case.params)["gas.initial_pressure_ratio"]
            if i == 0:
                _draw_lines(ax, f.node_X, f.seg_nodes, mir, colors="k", linestyles="--", lw=1.0, label="undeformed")
            _draw_lines(ax, f.node_X + f.u_touch, f.seg_nodes, mir, colors=[col], lw=1.6, label=f"dp0/p_at = {p}")
            x = f.node_X[:nf] + f.u_touch[:nf]
            _draw_lines(ax, x, _boundary_edges(f), mir, colors=[col], lw=0.6)
        xmax = 1e3 * max(np.max(np.abs(load_fields(c.outdir).node_X[:, 0])) for c in cases)
        _plate(ax, (-xmax, xmax))
        ax.set_xlim(-xmax, xmax)
        ax.autoscale(axis="y")
        ax.set_ylim(-0.6, None)
        ax.set_aspect("equal")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_title(titles.get(name, name))
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle("Bubbles inflated to dp0 and the fingertip placed touching (membranes coloured by dp0)")
    fig.tight_layout()
    save_figure(fig, path)


def plot_families(path, family: dict, titles: dict, reference_force: float) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, len(family), figsize=(5.5 * len(family), 4.2), dpi=120, sharey=True)
    for ax, (name, cases) in zip(np.atleast_1d(axes), family.items()):
        for c in cases:
            p = dict(c.case.params)["gas.initial_pressure_ratio"]
            ax.plot(c.displacement * 1e3, c.force, "o-", ms=3, label=f"dp0/p_at = {p}")
        ax.axhline(reference_force, color="0.5", ls=":", label=f"{reference_force:g} N/m (reference)")
        ax.set_xlabel("bone displacement d [mm]")
        ax.set_ylabel("contact force F [N/m]")
        ax.set_title(titles.get(name, name))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def plot_stiffness(path, optimum: dict, study_min: dict) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 4.4), dpi=120)
    for i, (name, o) in enumerate(optimum.items()):
        col = f"C{i}"
        ev = [e for e in o.evaluations if np.isfinite(e.stiffness)]
        grid = [e for e in ev if e.round == 0]
        ax.plot([e.x for e in ev], [e.stiffness for e in ev], "-", color=col, lw=1)
        ax.plot([e.x for e in grid], [e.stiffness for e in grid], "o", color=col, label=f"{name}: study's pressures")
        ax.plot(
            [e.x for e in ev if e.round], [e.stiffness for e in ev if e.round], ".", color=col, label=f"{name}: search"
        )
        ax.plot([o.best.x], [o.best.stiffness], "*", color=col, ms=14, mec="k", label=f"{name}: minimum {o.best.x:.3g}")
        ax.axvline(study_min[name], color=col, ls="--", lw=1, label=f"{name}: study's minimum {study_min[name]:g}")
    ax.set_xlabel("initial pressure dp0 / p_at [-]")
    ax.set_ylabel("secant stiffness F(3 mm) / 3 mm [N/m$^2$]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


def plot_maps(path, states: list, peaks_of: list, force: float, title: str) -> None:
    """One row per state: vertical displacement relative to the bone (nodes) and J - 1
    (elements) on the deformed mesh; `peaks_of[i]` holds state i's strain maxima."""
    import matplotlib.tri as mtri

    plt = _plt()
    fig, axes = plt.subplots(len(states), 2, figsize=(11.0, 4.2 * len(states)), dpi=110, squeeze=False)
    for row, st, peaks in zip(axes, states, peaks_of):
        f = st.fields
        nf, mir = f.n_finger_nodes, _mirrored(f)
        x = (f.node_X + st.u) * 1e3
        uy = (st.u - f.u_touch)[:, 1] * 1e3
        uy = uy - uy[f.bone_nodes].mean()  # the bone's frame: as if the plate rose into a held finger
        quads = f.elem_nodes
        tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
        ev = np.concatenate([st.J - 1.0, st.J - 1.0])
        copies = [(x, tris)]
        if mir:
            copies.append((x * np.array([-1.0, 1.0]), tris[:, ::-1]))
        vmax_u = np.max(np.abs(uy[:nf]))
        vmax_e = np.max(np.abs(st.J - 1.0))
        for ax, what in zip(row, ("u", "e")):
            for xc, t in copies:
                tri = mtri.Triangulation(xc[:, 0], xc[:, 1], t)
                if what == "u":
                    pc = ax.tripcolor(tri, uy, shading="gouraud", cmap="viridis", vmin=0.0, vmax=vmax_u)
                else:
                    pc = ax.tripcolor(tri, facecolors=ev, cmap="RdBu_r", vmin=-vmax_e, vmax=vmax_e, edgecolors="none")
            _draw_lines(ax, f.node_X + st.u, f.seg_nodes, mir, colors="k", lw=1.2)
            _draw_lines(ax, f.node_X[:nf] + st.u[:nf], _boundary_edges(f), mir, colors="0.2", lw=0.5)
            label = "vertical displacement relative to the bone [mm]" if what == "u" else "volumetric strain J - 1 [-]"
            fig.colorbar(pc, ax=ax, label=label, shrink=0.8)
            if what == "e":
                for key, mark, peak in (
                    ("volumetric_strain_max", "kx", "global"),
                    ("volumetric_strain_interior_max", "k+", "interior"),
                ):
                    e = peaks[key]
                    ax.plot(
                        [e["x_mm"]],
                        [e["y_mm"]],
                        mark,
                        ms=11,
                        mew=2,
                        label=f"{peak} max |J-1| = {e['abs']:.3f}",
                    )
                ax.legend(fontsize=7, loc="upper right")
            xm = np.max(np.abs(x[:, 0]))
            _plate(ax, (-xm, xm))
            ax.set_xlim(-xm, xm)
            ax.set_ylim(-0.6, np.max(x[:nf, 1]) + 0.5)
            ax.set_aspect("equal")
            ax.set_xlabel("x [mm]")
            ax.set_ylabel("y [mm]")
            ax.set_title(
                f"dp0/p_at = {st.pressure:.3g} ({st.role}), F = {force:g} N/m at d = {st.d_ref * 1e3:.3f} mm",
                fontsize=9,
            )
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)


def write_all(out, data, family, optimum, states, reference_force) -> None:
    titles = {"single": "single bubble", "double": "double bubble (half model, mirrored)"}
    plot_shapes(out / "fig3_shapes.png", family, titles)
    plot_families(out / "fig4_force_displacement.png", family, titles, reference_force)
    plot_stiffness(
        out / "stiffness_vs_pressure.png", optimum, {k: v["study_minimum"] for k, v in data["setups"].items()}
    )
    for fig_name, setup in (("fig5_single_maps.png", "single"), ("fig6_double_maps.png", "double")):
        pick = [i for i, s in enumerate(states) if s.setup == setup]
        plot_maps(
            out / fig_name,
            [states[i] for i in pick],
            [data["reference_states"][i] for i in pick],
            reference_force,
            f"{titles[setup]} at F = {reference_force:g} N/m",
        )
