"""ParaView output: a `.pvd` time series of `.vtu` files (written with meshio).

One `.vtu` per converged increment of a quasi-static run (the pvd "time" is the bone or
probe displacement in m), or per output sample over the last cycle of each frequency of a
vibration run (paraview/<f>Hz/, time in s), holding the deformed mesh (points at the
current positions, z = 0) with

  point data  displacement_m (3 components, z = 0); velocity_m_per_s in vibration runs
  cell data   quads (solid elements) and lines (membrane segments) in two blocks; a field
              that does not apply to a block is NaN there:
              volumetric_strain (Jbar - 1), von_mises_Pa, hydrostatic_pressure_Pa
              (-tr sigma / 3, compression positive; plane strain with sigma_zz),
              layer (LAYER_NAMES index; -1 on membranes), bubble (index; -1 on solids),
              membrane_tension_N_per_m, membrane_stretch
  field data  gas_pressure_Pa (gauge, per cell), displacement_m, force_N_per_m (the
              full section's, as in history.csv); vibration: time_s, plate and bone
              displacement_m

A half model is written as modelled (not mirrored): in ParaView, Reflect about x = 0.
Every file is written under a temporary name and renamed; the .pvd comes last.
"""

from __future__ import annotations

import os
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .stress import element_stresses, membrane_state

PVD_NAME = "fields.pvd"


def _cell_blocks(model) -> list:
    blocks = []
    if model.n_elems:
        blocks.append(("quad", model.elem_nodes.astype(np.int64)))
    if len(model.seg_nodes):
        blocks.append(("line", model.seg_nodes.astype(np.int64)))
    return blocks


def frame_mesh(model, u: np.ndarray, field_data: dict | None = None, v: np.ndarray | None = None):
    """meshio.Mesh of one state: node displacements u (N, 2) and, in dynamics, velocities v."""
    import meshio

    E, S = model.n_elems, len(model.seg_nodes)
    st = element_stresses(model, u)
    lam, tension = membrane_state(model, u)
    seg_bubble = np.searchsorted(np.asarray(model.bubble_node_start), model.seg_nodes[:, 0], side="right") - 1
    per_block = {
        "volumetric_strain": (st["jbar"] - 1.0, None),
        "von_mises_Pa": (st["von_mises"], None),
        "hydrostatic_pressure_Pa": (st["pressure"], None),
        "layer": (model.elem_layer.astype(float), np.full(S, -1.0)),
        "bubble": (np.full(E, -1.0), seg_bubble.astype(float)),
        "membrane_tension_N_per_m": (None, tension),
        "membrane_stretch": (None, lam),
    }
    cell_data = {}
    for name, (solid, line) in per_block.items():
        data = []
        if E:
            data.append(np.asarray(solid if solid is not None else np.full(E, np.nan), float))
        if S:
            data.append(np.asarray(line if line is not None else np.full(S, np.nan), float))
        cell_data[name] = data
    x = model.node_X + u
    points = np.column_stack([x, np.zeros(len(x))])
    disp = np.column_stack([u, np.zeros(len(u))])
    return meshio.Mesh(
        points,
        _cell_blocks(model),
        point_data={"displacement_m": disp}
        | ({"velocity_m_per_s": np.column_stack([v, np.zeros(len(v))])} if v is not None else {}),
        cell_data=cell_data,
        field_data={k: np.atleast_1d(np.asarray(v, float)) for k, v in (field_data or {}).items()},
    )


def _add_field_data(path: Path, field_data: dict) -> None:
    """Insert a <FieldData> block (ASCII arrays) into a .vtu; meshio 5 reads but does not write it."""
    if not field_data:
        return
    arrays = "".join(
        f'<DataArray type="Float64" Name={quoteattr(k)} NumberOfTuples="{np.size(v)}" format="ascii">'
        + " ".join(f"{x:.17g}" for x in np.atleast_1d(np.asarray(v, float)))
        + "</DataArray>\n"
        for k, v in field_data.items()
    )
    text = path.read_text()
    tag = "<UnstructuredGrid>"
    if tag not in text:
        raise RuntimeError(f"{path}: no {tag} element to hold the field data")
    path.write_text(text.replace(tag, f"{tag}\n<FieldData>\n{arrays}</FieldData>", 1))


def write_series(
    model, frames_u: np.ndarray, times: np.ndarray, field_data: list[dict], folder, velocities=None
) -> Path:
    """Write folder/fields_KKKK.vtu per frame and folder/fields.pvd; returns the pvd path."""
    import meshio

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)

    def frame(k):
        name = f"fields_{k:04d}.vtu"
        tmp = folder / f".{name}.tmp{os.getpid()}.k{k}.vtu"
        v = velocities[k] if velocities is not None else None
        meshio.write(tmp, frame_mesh(model, frames_u[k], None, v), file_format="vtu", binary=True)
        _add_field_data(tmp, field_data[k])
        os.replace(tmp, folder / name)
        return float(times[k]), name

    # two threads: zlib and most of NumPy's work release the GIL (the default curve's 16 frames
    # and files: 0.41 -> 0.25 s, the files byte for byte the same)
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(2) as pool:
        entries = list(pool.map(frame, range(len(frames_u))))
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "  <Collection>",
    ]
    lines += [f'    <DataSet timestep="{t:.9g}" group="" part="0" file={quoteattr(n)}/>' for t, n in entries]
    lines += ["  </Collection>", "</VTKFile>", ""]
    pvd = folder / PVD_NAME
    tmp = folder / f".{PVD_NAME}.tmp{os.getpid()}"
    tmp.write_text("\n".join(lines))
    os.replace(tmp, pvd)
    return pvd


def write_result(result, folder) -> Path:
    """The converged increments of a quasi-static `Result`."""
    h = result.history
    m = result.model
    pressure_cols = [f"pressure_Pa_{c}" for c in range(m.n_cells)]
    fd = []
    for k in range(len(result.displacement)):
        d = {"displacement_m": h["displacement_m"][k], "force_N_per_m": h["force_N_per_m"][k]}
        if pressure_cols:
            d["gas_pressure_Pa"] = [h[c][k] for c in pressure_cols]
        fd.append(d)
    return write_series(m, result.frames_u, h["displacement_m"], fd, folder)
