"""Taichi ndarrays of one model and its mutable state, addressed by kernel argument name.

The kernels in `tisim.kernels` take every array as an argument (no global
fields), so one compiled kernel serves every model of the same precision.

On the CPU the host reads and writes the arrays through NumPy views of their memory
(`host_view`): Taichi's own from_numpy / to_numpy launch a copy kernel, one compiled per
array type (~20 of them, ~1 s of a cold start, and a launch per transfer). Other archs
keep Taichi's copies.
"""

from __future__ import annotations

import ctypes
import inspect
from dataclasses import fields

import numpy as np
import taichi as ti
from taichi.lang import impl
from taichi.lang.util import to_numpy_type

from .kernels import diag as D
from .kernels import arrays as A
from .kernels import relaxation as R
from .kernels import update as U
from .kernels import params as P
from .enums import N_KINDS
from .kernels.contact import n_boxes_of
from .kernels.solid import LANES, law_mask
from .model import Model
from .runtime import register_array_owner

# the table's facts each upload needs (`kernels.arrays`): vector arrays, the always-f64 ones
# (positions, the state's displacements and the diagnostics buffer: material math stays in the
# working precision), and the model arrays that are Model's own fields
_VECTOR = {a.name for a in A.ARRAYS if a.vector}
_ALWAYS_F64 = {a.name for a in A.ARRAYS if a.dtype == "f64"}
_MODEL_ARRAYS = tuple(a.name for a in A.ARRAYS if a.group == "model" and a.name in {f.name for f in fields(Model)})


def host_view(arr: ti.Ndarray) -> np.ndarray | None:
    """A NumPy view of the memory of Taichi ndarray `arr` (shape: its shape and element
    shape) where it lives in host memory, the CPU archs; None elsewhere. Valid while `arr`
    and the Taichi runtime that made it live; CPU kernels have finished when a launch
    returns, so the view then shows their results."""
    if impl.current_cfg().arch not in (ti.x64, ti.arm64):
        return None
    dtype = np.dtype(to_numpy_type(arr.arr.element_data_type()))
    shape = tuple(arr.arr.total_shape())
    ptr = impl.get_runtime().prog.get_ndarray_data_ptr_as_int(arr.arr)
    buf = (ctypes.c_char * (int(np.prod(shape)) * dtype.itemsize)).from_address(ptr)
    return np.frombuffer(buf, dtype=dtype).reshape(shape)


def lane_layout(model: Model, material_params: np.ndarray | None = None) -> dict:
    """The solid elements as the kernels take them (`kernels.solid`): grouped by law into blocks
    of LANES, lane_elem[b, l] the element in lane l of block b (-1 - e in a block's spare lanes,
    which repeat its last element), block_model[b] the block's law, and each per-element array
    with the lanes as its last axis (lane_grad[b, g, a, j, l] = elem_grad[e, g, a, j], ...;
    lane_params: the material's first three parameters, from `material_params` (M, 4) when given,
    else the model's)."""
    law = model.material_model[model.elem_material]
    lane_elem, block_model = [np.zeros((0, LANES), np.int64)], [np.zeros(0, np.int64)]
    for m in np.unique(law):
        elems = np.flatnonzero(law == m)
        n_blocks = -(-len(elems) // LANES)
        spare = np.full(n_blocks * LANES - len(elems), -1 - elems[-1])
        lane_elem.append(np.concatenate([elems, spare]).reshape(n_blocks, LANES))
        block_model.append(np.full(n_blocks, m))
    lane_elem = np.concatenate(lane_elem)
    src = np.where(lane_elem >= 0, lane_elem, -1 - lane_elem)

    def lanes(a: np.ndarray) -> np.ndarray:  # (E, ...) -> (blocks, ..., LANES)
        return np.moveaxis(a[src], 1, -1)

    return {
        "lane_elem": lane_elem,
        "block_model": np.concatenate(block_model),
        "lane_grad": lanes(model.elem_grad),
        "lane_weight": lanes(model.elem_weight),
        "lane_dX": lanes(model.elem_dX),
        "lane_area0": lanes(model.elem_area0),
        "lane_params": lanes(
            (model.material_params if material_params is None else material_params)[model.elem_material][:, :3]
        ),
    }


def node_mode_tables(n_nodes: int, start: np.ndarray, dof: np.ndarray, weight: np.ndarray) -> dict:
    """The coarse modes' CSR entries (mode j moves dof[k] by weight[k], k in [start[j], start[j + 1]))
    as the step kernel reads them. Node-major: node_mode[(2 i + c) NODE_MODES + s]
    the s-th mode (ascending) that moves component c of node i (-1 past the last) and
    node_mode_weight its weight. By mode group, for Phi^T r: the dofs moved by the same modes
    (a grid cell's four hats, per component), mode_group_dof[k] for k from mode_group[g, 0] to
    mode_group[g + 1, 0], ascending, and mode_group[g, 1:] their modes (the node-major order,
    -1 where unused; a last row closes the ranges); node_mode_group[2 i + c] the group of that
    dof (-1: no mode moves it), through which the node update finds the modes' steps
    (node_mode, host only, lists them per dof). At most NODE_MODES modes per dof (one level of
    hats)."""
    width = U.NODE_MODES
    dof, weight = np.asarray(dof, np.int64), np.asarray(weight, float)
    mode = np.repeat(np.arange(len(start) - 1), np.diff(start))
    order = np.argsort(dof, kind="stable")  # by dof; within a dof the modes stay ascending
    dof_sorted = dof[order]
    rank = np.arange(len(order)) - np.searchsorted(dof_sorted, dof_sorted, side="left")
    if len(rank) and rank.max() >= width:
        d = int(dof_sorted[np.argmax(rank)])
        raise ValueError(f"coarse modes: node {d // 2} component {d % 2} is in more than {width} modes")
    slot = dof_sorted * width + rank
    node_mode = -np.ones(2 * n_nodes * width, np.int64)
    node_weight = np.zeros(2 * n_nodes * width)
    node_mode[slot] = mode[order]
    node_weight[slot] = weight[order]
    rows = node_mode.reshape(-1, width)
    moved = np.flatnonzero(rows[:, 0] >= 0)
    group_modes, group_of = np.unique(rows[moved], axis=0, return_inverse=True)
    group_of = group_of.ravel()
    group_dof = moved[np.argsort(group_of, kind="stable")]  # by group, ascending within one
    group_start = np.concatenate([[0], np.cumsum(np.bincount(group_of, minlength=len(group_modes)))])
    table = -np.ones((len(group_modes) + 1, 1 + width), np.int64)
    table[:, 0] = group_start
    table[:-1, 1:] = group_modes
    dof_group = -np.ones(2 * n_nodes, np.int64)
    dof_group[moved] = group_of
    return {
        "node_mode": node_mode,
        "node_mode_group": dof_group,
        "node_mode_weight": node_weight,
        "mode_group": table,
        "mode_group_dof": group_dof,
    }


class DeviceArrays:
    """The Taichi ndarrays of one model: its mesh arrays and zeroed solver state, keyed by kernel argument
    name; float arrays in the run's precision (`f64` or `f32`; positions and a few others always f64)."""

    def __init__(self, model: Model, precision: str):
        self.model = model
        self.precision = precision
        self.np_fp = np.float64 if precision == "f64" else np.float32
        self.ti_fp = ti.f64 if precision == "f64" else ti.f32
        self.arrays: dict[str, ti.Ndarray] = {}
        self._views: dict[str, np.ndarray | None] = {}  # host_view of each array (None: not host memory)
        self._runtime = impl.get_runtime()  # Taichi's Python runtime, new at each ti.init (not its program:
        # holding that past a re-init crashes the process when it is destroyed)
        self._released = False
        register_array_owner(self)
        self._signatures: dict = {}
        for name in _MODEL_ARRAYS:
            self.put(name, getattr(model, name))
        layout = lane_layout(model)
        for name, value in layout.items():
            self.put(name, value)
        self.n_blocks = len(layout["lane_elem"])  # blocks of LANES elements
        # the laws whose code the solid kernels compile in (`kernels.solid.law_mask`)
        self.laws = law_mask(np.unique(self.get("block_model")) if model.n_elems else [])
        n, e, c, p = model.n_nodes, model.n_elems, model.n_cells, len(model.slave_node)
        for name in ("node_u", "node_v", "node_r", "node_r_prev", "node_inv_mass"):
            self.put(name, np.zeros((n, 2)))
        self.put("node_stiffness", np.zeros(n))
        self.put("node_contact_k", np.zeros(n))  # contact stiffness row sums of the latest step
        self.put("node_contact_mass", np.zeros(n))  # relaxation: the contact share in node_inv_mass
        self.put("node_normal", np.zeros((n, 2)))
        self.put("elem_tangent", np.zeros((e, 8, 8)))  # element tangents of the latest stiffness bound
        self.put_modes(np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0))
        self.put("slot_force", np.zeros((model.n_slots, 2)))
        self.put("elem_J", np.ones(e))
        self.put("cell_area", np.zeros(c))
        self.put("cell_pressure", np.zeros(c))
        self.put("group_params", np.zeros((c, 4)))
        self.put("slave_geometry", np.column_stack([model.slave_length, model.slave_offset]).reshape(p, 2))
        self.put("slave_candidate", -np.ones((p, 2), np.int64))
        n_box = n_boxes_of(model.n_skin_seg) + n_boxes_of(len(model.surf_seg_nodes) - model.n_skin_seg)
        self.put("surf_box", np.zeros((n_box, 4)))  # bounding boxes of the contact search (kernels.contact)
        self.put("slave_friction", np.zeros((p, N_KINDS)))
        self.put("slave_friction_start", np.zeros((p, N_KINDS)))
        self.put("slave_slip", np.zeros((p, N_KINDS)))
        self.put("plate_motion", np.zeros(2))  # replaced by the vibration driver
        self.put_viscous_terms(np.zeros((0, 2)))
        self.put("fparams", np.zeros(P.N_FPARAMS))
        self.put("iparams", np.zeros(P.N_IPARAMS, np.int64))
        self.put("diag", np.zeros(D.DIAG_SIZE))
        self.iparams = np.zeros(P.N_IPARAMS, np.int32)
        self.iparams[P.I_THREADS] = 1  # until `solver.configure_device` says otherwise
        self.fparams = np.zeros(P.N_FPARAMS)

    def put(self, name: str, value: np.ndarray) -> None:
        """Upload (allocating on first use); empty arrays get one dummy row (loops use counts)."""
        value = np.asarray(value)
        spec = A.BY_NAME.get(name)
        if spec is None:
            raise TypeError(f"DeviceArrays.put: {name!r} is not in the array table (kernels/arrays.py)")
        is_float = spec.dtype != "int"
        if not is_float and np.issubdtype(value.dtype, np.floating) and not np.array_equal(value, np.round(value)):
            # `get` returns float64 copies, so integral floats come back; fractions are a mistake
            raise TypeError(f"DeviceArrays.put: {name!r} is an int array; got fractional {value.dtype} values")
        vec = name in _VECTOR
        shape = value.shape
        if shape and shape[0] == 0:
            value = np.zeros((1,) + shape[1:], value.dtype)
        fp = ti.f64 if name in _ALWAYS_F64 else self.ti_fp
        np_fp = np.float64 if name in _ALWAYS_F64 else self.np_fp
        self._check_runtime()
        arr = self.arrays.get(name)
        if arr is None or tuple(arr.shape) != (value.shape[:-1] if vec else value.shape):
            if is_float:
                dt = ti.types.vector(value.shape[-1], fp) if vec else fp
            else:
                dt = ti.i32
            arr = ti.ndarray(dt, value.shape[:-1] if vec else value.shape)
            self.arrays[name] = arr
            self._views[name] = host_view(arr)
        view = self._views[name]
        if view is not None:
            view[...] = value  # cast to the array's type as NumPy's astype would
        else:
            arr.from_numpy(value.astype(np_fp if is_float else np.int32))

    def put_viscous_terms(self, coeff: np.ndarray) -> None:
        """Prony coefficients (T, 2) = [a_i, b_i] and a zero viscous history for them."""
        t, blocks = max(len(coeff), 1), max(self.n_blocks, 1)
        self.put("visc_coeff", np.asarray(coeff).reshape(-1, 2))
        self.put("lane_visc_S", np.zeros((blocks, 4, 3, LANES)))
        self.put("lane_visc_Q", np.zeros((blocks, 4, t, 3, LANES)))

    def put_material_params(self, material_params: np.ndarray) -> None:
        """Material rows (M, 4) for the kernels (their lanes' `lane_params`): e.g. the instantaneous
        moduli of viscoelastic laws for the stable step; the model's rows again to go back."""
        self.put("lane_params", lane_layout(self.model, material_params)["lane_params"])

    def put_modes(self, start: np.ndarray, dof: np.ndarray, weight: np.ndarray) -> None:
        """Coarse modes of the relaxation (`tisim.coarse`) as CSR entries: mode j moves dof
        dof[k] (2 node + component) by weight[k] for k in [start[j], start[j + 1]); their state
        (mode_state columns relaxation.MODE_*: velocity, residuals, inverse mass, contact share) zeroed. The
        solver switches them on with the MODES parameter."""
        tables = node_mode_tables(self.model.n_nodes, start, dof, weight)
        for name, value in tables.items():
            if name != "node_mode":  # the kernels read a dof's modes through its group
                self.put(name, value)
        # per group: its dofs' sums into the Phi^T r and contact rows of its modes, and its modes'
        # latest coordinate change (kernels.update, GROUP_*)
        self.put("mode_group_state", np.zeros((len(tables["mode_group"]) - 1, U.N_GROUP_STATE)))
        self.put("mode_state", np.zeros((len(start) - 1, R.N_MODE_STATE)))

    def get(self, name: str) -> np.ndarray:
        """A float64 copy of array `name` (the `diag` buffer as stored, f64)."""
        self._check_runtime()
        view = self._views[name]
        host = view if view is not None else self.arrays[name].to_numpy()
        return np.array(host, dtype=np.float64)

    def release(self) -> None:
        """Drop the Taichi arrays (init_taichi does before it re-initialises Taichi); any later
        use raises."""
        self.arrays.clear()
        self._views.clear()
        self._released = True

    def _check_runtime(self) -> None:
        if self._released or impl.get_runtime() is not self._runtime:
            raise RuntimeError("DeviceArrays used after Taichi was re-initialised: its arrays are released")

    def set_params(self, **kw) -> None:
        """Set scalars of fparams / iparams by name (`kernels.params`, without the F_ / I_ prefix) and
        upload both."""
        for key, value in kw.items():
            if key in P.FLOAT_SLOTS:
                self.fparams[P.FLOAT_SLOTS[key]] = value
            elif key in P.INT_SLOTS:
                self.iparams[P.INT_SLOTS[key]] = int(value)
            else:
                raise KeyError(f"set_params: no step parameter {key!r} (kernels/params.py)")
        self.put("fparams", self.fparams)
        self.put("iparams", self.iparams)

    def call(self, kernel, **extra):
        """Launch `kernel`, passing every argument it names from these arrays."""
        self._check_runtime()
        names = self._signatures.get(kernel)
        if names is None:
            names = [p for p in inspect.signature(kernel).parameters]
            self._signatures[kernel] = names
        args = {n: self.arrays[n] for n in names if n not in extra}
        return kernel(**args, **extra)
