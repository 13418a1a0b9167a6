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

from .mesh.fingertip import SOFT_TISSUE
from .result import Fields, draws_figure, load_fields, save_figure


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


@draws_figure
def plot_shapes(path, family: dict, titles: dict) -> None:
    """Top row: bubbles and fingertip at touch for every dp0; bottom row: the bubbles
    enlarged, where the inflation shows."""
    plt = _plt()
    n = len(family)
    fig, axes = plt.subplots(2, n, figsize=(6.0 * n, 8.0), dpi=120, squeeze=False, height_ratios=(1.6, 1.0))
    cmap = plt.get_cmap("viridis")
    for col_axes, (name, cases) in zip(axes.T, family.items()):
        fields = [load_fields(c.outdir) for c in cases]
        xmax = 1e3 * max(np.max(np.abs(f.node_X[:, 0])) for f in fields)
        top = 1e3 * max(np.max((f.node_X + f.u_touch)[f.n_finger_nodes :, 1]) for f in fields)
        for ax, zoom in zip(col_axes, (False, True)):
            for i, (c, f) in enumerate(zip(cases, fields)):
                nf, mir = f.n_finger_nodes, _mirrored(f)
                col = cmap(i / max(len(cases) - 1, 1))
                p = dict(c.case.params)["gas.initial_pressure_ratio"]
                if i == 0:
                    _draw_lines(
                        ax,
                        f.node_X,
                        f.seg_nodes,
                        mir,
                        colors="r",
                        linestyles="--",
                        lw=1.2,
                        zorder=5,
                        label="undeformed",
                    )
                _draw_lines(ax, f.node_X + f.u_touch, f.seg_nodes, mir, colors=[col], lw=1.4, label=f"dp0/p_at = {p}")
                _draw_lines(ax, f.node_X[:nf] + f.u_touch[:nf], _boundary_edges(f), mir, colors=[col], lw=0.6)
            _plate(ax, (-xmax, xmax))
            ax.set_xlim(-xmax, xmax)
            if zoom:
                ax.set_ylim(-0.6, top * 1.25)
            else:
                ax.autoscale(axis="y")
                ax.set_ylim(-0.6, None)
                ax.set_title(titles.get(name, name))
                ax.legend(fontsize=7, loc="upper right")
            ax.set_aspect("equal")
            ax.set_xlabel("x [mm]")
            ax.set_ylabel("y [mm]")
    fig.suptitle("Bubbles inflated to dp0 and the fingertip placed touching (lines coloured by dp0; below: enlarged)")
    fig.tight_layout()
    save_figure(fig, path)


@draws_figure
def plot_families(path, family: dict, titles: dict, reference_force: float) -> None:
    """Fig. 4: force (N/m) against bone displacement (mm), one panel per setup and one curve per initial
    pressure, with the reference force (N/m) drawn as a dotted line."""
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


@draws_figure
def plot_stiffness(path, optimum: dict, study_min: dict) -> None:
    """Secant stiffness (N/m^2) against initial pressure dp0/p_at for each setup's search (`OptimizeResult`):
    the study's pressures, the search points and the minimum, beside the study's minimum (dashed)."""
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


@draws_figure
def plot_maps(path, states: list, peaks_of: list, force: float, title: str) -> None:
    """One row per state: vertical displacement relative to the bone (nodes) and J - 1
    (elements) on the deformed mesh; `peaks_of[i]` holds state i's strain maxima."""
    import matplotlib.tri as mtri

    plt = _plt()
    fig, axes = plt.subplots(len(states), 2, figsize=(11.0, 4.2 * len(states)), dpi=110, squeeze=False)

    def bone_frame_uy(st):  # mm: as if the plate rose into a held finger
        uy = (st.u - st.fields.u_touch)[:, 1] * 1e3
        return uy - uy[st.fields.bone_nodes].mean()

    # one colour scale per column, so the rows compare directly
    vmax_u = max(np.max(np.abs(bone_frame_uy(st)[: st.fields.n_finger_nodes])) for st in states)
    vmax_e = max(np.max(np.abs(st.J - 1.0)[np.isin(st.fields.elem_layer, SOFT_TISSUE)]) for st in states)
    for row, st, peaks in zip(axes, states, peaks_of):
        f = st.fields
        nf, mir = f.n_finger_nodes, _mirrored(f)
        x = (f.node_X + st.u) * 1e3
        uy = bone_frame_uy(st)
        quads = f.elem_nodes
        tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
        # soft tissue only (the study's maps); skin and nail are drawn grey
        ev = np.ma.masked_where(~np.isin(f.elem_layer, SOFT_TISSUE), st.J - 1.0)
        ev = np.ma.concatenate([ev, ev])
        copies = [(x, tris)]
        if mir:
            copies.append((x * np.array([-1.0, 1.0]), tris[:, ::-1]))
        for ax, what in zip(row, ("u", "e")):
            for xc, t in copies:
                tri = mtri.Triangulation(xc[:, 0], xc[:, 1], t)
                if what == "u":
                    pc = ax.tripcolor(tri, uy, shading="gouraud", cmap="viridis", vmin=0.0, vmax=vmax_u)
                else:
                    ax.tripcolor(tri, facecolors=np.zeros(len(t)), cmap="Greys", vmin=-1, vmax=3, edgecolors="none")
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
                f"dp0/p_at = {st.pressure:.3g} ({st.role}): d = {st.d_ref * 1e3:.3f} mm at {force:g} N/m",
                fontsize=9,
            )
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)


def write_all(out, data, family, optimum, states, reference_force) -> None:
    """Write every figure of `tisim reproduce` (listed in the module docstring) into the folder `out`."""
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
