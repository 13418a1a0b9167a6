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
from tisim.mesh.block import block_mesh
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


def test_device_arrays_refuse_use_after_taichi_is_reinitialised():
    script = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {str(__import__("pathlib").Path(__file__).parent)!r})
        import numpy as np
        from conftest import block_model
        from tisim.device import DeviceArrays
        from tisim.mesh.block import block_mesh
        from tisim.runtime import init_taichi
        from tisim.scene import MooneyRivlin
        init_taichi("cpu", "f64", 1)
        X, quads = block_mesh(2e-3, 2e-3, 2, 2)
        dev = DeviceArrays(block_model(X, quads, [MooneyRivlin(c10=2e3, c01=5e2, bulk_modulus=1e5)], 1e-3), "f64")
        init_taichi("cpu", "f32", 1)
        try:
            dev.put("node_u", np.zeros((9, 2)))
        except RuntimeError as e:
            print("refused:", e)
        """
    )
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "refused: DeviceArrays used after Taichi was re-initialised" in p.stdout
