"""The reported maximum volumetric strain is max |J - 1| over the soft tissue (inner skin and
subcutaneous layers) of the saved fields, both in summary.json and in `reproduce.strain_maximum`.

The reference values are computed here with numpy from fields.npz alone. The tolerances (1e-12
relative) are far below the difference between J - 1 and log J at the strains reached (a few
per cent at |J - 1| ~ 0.09), so a measure that switched to log J would fail.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import tisim
from tisim.mesh.fingertip import SOFT_TISSUE
from tisim.reproduce import ReferenceState, strain_maximum
from tisim.result import load_fields
from tisim.runtime import init_taichi
from tisim.sweep import Case, CaseResult

from conftest import SCENES

QUICK = ["symmetry=half", "mesh.element_size=0.8e-3", "loading.increments=3"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """One quick single-bubble run (half model, 0.8 mm elements, 3 increments to 3 mm) written to a folder."""
    out = tmp_path_factory.mktemp("strain_measure")
    result = tisim.simulate(tisim.load_scene(SCENES / "single_bubble.yaml", QUICK))
    init_taichi("cpu", "f64", 2)  # leave the test suite's default runtime in place
    assert result.converged, result.failure
    result.write(out)
    return out


def soft_strain(fields) -> tuple[np.ndarray, np.ndarray]:
    """(J - 1 at the last increment, soft-tissue mask) from the saved fields."""
    return fields.frames_J[-1] - 1.0, np.isin(fields.elem_layer, SOFT_TISSUE)


def test_the_measure_can_tell_j_minus_1_from_log_j(run_dir):
    """The run strains the tissue enough that log J would differ far beyond the tolerances below."""
    ev, soft = soft_strain(load_fields(run_dir))
    peak = np.max(np.abs(ev[soft]))
    assert peak > 0.02
    log_peak = np.max(np.abs(np.log1p(ev[soft])))
    assert abs(log_peak / peak - 1) > 1e-3


def test_summary_reports_max_abs_j_minus_1_over_the_soft_tissue(run_dir):
    summary = json.loads((run_dir / "summary.json").read_text())
    fields = load_fields(run_dir)
    ev, soft = soft_strain(fields)
    assert soft.any() and not soft.all()  # outer skin and nail are left out
    expected = np.max(np.abs(ev[soft]))
    assert summary["max_volumetric_strain_soft_tissue"] == pytest.approx(expected, rel=1e-12)
    where = summary["max_volumetric_strain_location"]
    assert fields.elem_layer[where["element"]] in SOFT_TISSUE
    assert where["value"] == pytest.approx(ev[where["element"]], rel=1e-12)
    assert abs(where["value"]) == pytest.approx(expected, rel=1e-12)
    # the per-increment history column is the same measure (history.csv keeps 10 significant digits)
    hist = np.genfromtxt(run_dir / "history.csv", delimiter=",", names=True)
    assert hist["max_volumetric_strain"][-1] == pytest.approx(expected, rel=1e-9)


def test_strain_maximum_is_max_abs_j_minus_1_with_its_sign(run_dir):
    fields = load_fields(run_dir)
    ev, soft = soft_strain(fields)
    idx = np.flatnonzero(soft)[np.argmax(np.abs(ev[soft]))]
    source = CaseResult(Case("single_bubble", str(SCENES / "single_bubble.yaml"), (), tuple(QUICK)), run_dir, {}, {})
    st = ReferenceState(
        setup="single",
        pressure=0.3,
        role="last increment",
        source=source,
        fields=fields,
        d_ref=float(fields.displacement[-1]),
        u=fields.frames_u[-1],
        J=fields.frames_J[-1],
        rerun=False,
    )
    got = strain_maximum(st, min_bone_distance=0.0)
    assert got["abs"] == pytest.approx(np.abs(ev[idx]), rel=1e-12)
    assert got["value"] == pytest.approx(ev[idx], rel=1e-12)
    assert np.sign(got["value"]) == np.sign(ev[idx]) != 0


def test_calibration_strain_at_force_interpolates_the_fields_linearly_in_the_load(run_dir):
    """`tisim calibrate`'s strain_at_force quantity: max |J - 1| over the soft tissue of the fields
    interpolated between the two increments that bracket the force (here between 1 and 2 mm)."""
    from tisim.calibrate import strain_at_force

    f = load_fields(run_dir)
    force = 0.5 * (f.force[1] + f.force[2])
    J = 0.5 * (f.frames_J[1] + f.frames_J[2])
    soft = np.isin(f.elem_layer, SOFT_TISSUE)
    assert strain_at_force(run_dir, force) == pytest.approx(np.max(np.abs(J[soft] - 1.0)), rel=1e-12)
    with pytest.raises(ValueError, match="not bracketed"):
        strain_at_force(run_dir, 10 * f.force[-1])
