"""Host access to the device arrays (`tisim.device`): on the CPU, NumPy views of the memory of
Taichi's ndarrays instead of Taichi's copy kernels. The views must be that memory, element by
element, for every array type the kernels take, and DeviceArrays must give back what was put."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import taichi as ti

from conftest import block_model
from tisim.device import _ALWAYS_F64, DeviceArrays, host_view
from block_mesh import block_mesh
from tisim.scene import MooneyRivlin

TYPES = [
    (ti.f64, (7,), ()),
    (ti.f32, (3, 5), ()),
    (ti.i32, (4, 2, 3), ()),
    (ti.types.vector(2, ti.f64), (6,), (2,)),
    (ti.types.vector(4, ti.f32), (3, 2), (4,)),
    (ti.types.vector(3, ti.f64), (2, 4, 3), (3,)),
]


@ti.kernel
def _add_index(a: ti.types.ndarray()):
    for i in range(a.shape[0]):
        a[i] += i


@pytest.mark.parametrize("dtype, shape, element", TYPES)
def test_host_view_is_the_arrays_memory(dtype, shape, element):
    rng = np.random.default_rng(1)
    arr = ti.ndarray(dtype, shape)
    value = rng.integers(-1000, 1000, shape + element)
    value = value if dtype == ti.i32 else value / 7.0
    arr.from_numpy(value.astype(arr.to_numpy().dtype))  # Taichi's own copy kernel
    view = host_view(arr)
    assert view.shape == shape + element and view.dtype == arr.to_numpy().dtype
    np.testing.assert_array_equal(view, arr.to_numpy())
    view[...] = 2 * view + 1  # written through the view, read back by Taichi's copy kernel
    np.testing.assert_array_equal(arr.to_numpy(), 2 * value.astype(view.dtype) + 1)


def test_a_kernels_writes_show_in_the_view_when_it_returns():
    arr = ti.ndarray(ti.f64, 1000)
    view = host_view(arr)
    view[...] = 0.5
    _add_index(arr)
    np.testing.assert_array_equal(view, 0.5 + np.arange(1000))


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_device_arrays_give_back_what_was_put(precision):
    X, quads = block_mesh(3e-3, 2e-3, 3, 2)
    dev = DeviceArrays(block_model(X, quads, [MooneyRivlin(c10=2e3, c01=5e2, bulk_modulus=1e5)], 1e-3), precision)
    rng = np.random.default_rng(2)
    for name, arr in dev.arrays.items():
        shape = tuple(arr.arr.total_shape())
        value = rng.normal(size=shape) if arr.to_numpy().dtype != np.int32 else rng.integers(-9, 9, shape)
        dev.put(name, value)
        exact = precision == "f64" or name in _ALWAYS_F64 or value.dtype.kind == "i"
        expect = value if exact else value.astype(np.float32).astype(np.float64)
        np.testing.assert_array_equal(dev.get(name), expect, err_msg=name)
        np.testing.assert_array_equal(arr.to_numpy().astype(np.float64), expect, err_msg=name)


def test_reinitialising_taichi_releases_live_device_arrays_first():
    """Taichi 1.7.4 frees an ndarray through the program current when its Python object dies,
    and destroying a program object after the next ti.init crashes the process. So init_taichi
    releases the arrays of every live DeviceArrays first: an old one kept past the re-init and
    dropped under the new program must leave the new one intact, and refuse to be used (in a
    fresh process: a failure here is a crash). Holding the old program in DeviceArrays
    (a78deb1) segfaulted CI at the first such drop."""
    script = textwrap.dedent(
        f"""
        import gc
        import sys
        sys.path.insert(0, {str(__import__("pathlib").Path(__file__).parent)!r})
        import numpy as np
        from conftest import block_model
        from test_device import _add_index
        from tisim.device import DeviceArrays
        from block_mesh import block_mesh
        from tisim.runtime import init_taichi
        from tisim.scene import MooneyRivlin
        X, quads = block_mesh(2e-3, 2e-3, 4, 4)
        model = block_model(X, quads, [MooneyRivlin(c10=2e3, c01=5e2, bulk_modulus=1e5)], 1e-3)
        rng = np.random.default_rng(3)
        init_taichi("cpu", "f64", 1)
        old = DeviceArrays(model, "f64")
        left = 0
        for precision, threads in [("f32", 1), ("f64", 2), ("f32", 2), ("f64", 1)]:
            init_taichi("cpu", precision, threads)
            try:
                old.get("node_u")
            except RuntimeError as e:
                refused = str(e)
            left = max(left, len(old.arrays))  # Taichi arrays the old one still holds
            new = DeviceArrays(model, precision)
            value = rng.integers(-9, 9, model.n_nodes).astype(float)
            new.put("node_stiffness", value)
            old = None
            gc.collect()  # the old arrays and runtime die under the new program
            _add_index(new.arrays["node_stiffness"])
            assert np.array_equal(new.get("node_stiffness"), value + np.arange(model.n_nodes))
            old = new
        print("refused:", refused)
        print("arrays left:", left)
        """
    )
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "refused: DeviceArrays used after Taichi was re-initialised" in p.stdout
    assert "arrays left: 0" in p.stdout
