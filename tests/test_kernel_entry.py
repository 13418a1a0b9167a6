"""The kernels' array table (`kernels.arrays`): the generated kernel signatures are current and
within Taichi's argument limit, and the host uploads exactly the table's arrays with its types."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tisim.kernels import arrays as A

ROOT = Path(__file__).resolve().parents[1]


def test_entry_module_is_generated_from_the_table():
    text = (ROOT / "tisim" / "kernels" / "entry.py").read_text()
    assert text == A.entry_source(), "tisim/kernels/entry.py is stale: run python tools/gen_kernels.py"
    assert subprocess.run([sys.executable, str(ROOT / "tools" / "gen_kernels.py"), "--check"]).returncode == 0


def test_table_is_consistent_and_within_the_argument_limit():
    names = [a.name for a in A.ARRAYS]
    assert len(names) == len(set(names))
    for a in A.ARRAYS:
        assert a.group in A.GROUPS and a.dtype in ("int", "float", "f64") and a.kernels, a
        assert set(a.kernels) <= {A.STEP, A.BOUND}, a
    for kernel, extra, _, _ in A.KERNELS.values():
        # Taichi 1.7.4 on x64: at most 64 argument elements per kernel; template arguments are none
        scalars = [e for e in extra if "ti.template()" not in e]
        assert len(A.kernel_arrays(kernel)) + len(scalars) <= 64


@pytest.mark.taichi_reinit
def test_device_uploads_the_table_arrays_with_their_types(harness_factory):
    from conftest import block_model
    from tisim.materials import MooneyRivlin

    X = np.array([[0, 0], [1e-3, 0], [1e-3, 1e-3], [0, 1e-3]], float)
    model = block_model(X, [[0, 1, 2, 3]], [MooneyRivlin(c10=1e3, c01=0.0, bulk_modulus=1e5)], 1e-3)
    dev = harness_factory(model, precision="f32").dev
    assert set(dev.arrays) == set(A.BY_NAME)
    for name, arr in dev.arrays.items():
        dtype = str(getattr(arr, "element_type", arr.dtype))
        assert {"int": "i32", "float": "f32", "f64": "f64"}[A.BY_NAME[name].dtype] in dtype, (name, dtype)
    dev.put("node_group", dev.get("node_group"))  # `get` gives float64 copies: integral values go back
    with pytest.raises(TypeError, match="node_group"):
        dev.put("node_group", np.full(model.n_nodes, 0.5))  # fractions for an int array
    with pytest.raises(TypeError, match="node_speed"):
        dev.put("node_speed", np.zeros(model.n_nodes))  # not in the table


def test_a_member_the_kernel_does_not_take_is_none():
    assert A.Work(node_r="r").node_r == "r"
    assert A.Work(node_r="r").node_stiffness is None
