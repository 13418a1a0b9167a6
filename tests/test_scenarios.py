"""Scene variants: rigid probe, bubble base conditions, the symmetry wall."""

import numpy as np
import pytest

import tisim
from conftest import SCENES

COARSE = ["mesh.element_size=0.8e-3"]


def probe_scene(**kw):
    scene = {
        "fingertip": None,
        "probe": {"radius": 8e-3, "center_x": 0.0},
        "bubbles": [{"shape": "dome", "width": 10e-3, "height": 4e-3}],
        "gas": {"initial_pressure_ratio": 0.3},
        "mesh": {"element_size": 0.8e-3},
        "loading": {"max_displacement": 1.5e-3, "increments": 3},
    }
    scene.update(kw)
    return tisim.load_scene(scene)


def test_probe_presses_a_bubble_and_the_plate_carries_the_force():
    r = tisim.simulate(probe_scene())
    assert r.converged, r.failure
    h = r.history
    assert abs(h["force_N_per_m"][0]) < 0.1
    assert np.all(np.diff(h["force_N_per_m"]) > 0)
    np.testing.assert_allclose(h["plate_force_N_per_m"][1:], h["force_N_per_m"][1:], rtol=2e-3)
    # the gas carries the load: its pressure times the contact width is of the order of the force
    assert h["pressure_Pa_0"][-1] > h["pressure_Pa_0"][0]


def test_base_conditions_change_the_inflated_shape():
    """A free base film lifts off and rounds under pressure (more volume); seams hold its ends
    on the plate, bonded holds all of it: those two inflate alike because the gas presses the
    base flat on the plate anyway."""
    area = {}
    for base in ("free", "seams", "bonded"):
        r = tisim.simulate(
            tisim.load_scene(
                SCENES / "single_bubble.yaml",
                COARSE
                + [
                    f"bubbles.0.base={base}",
                    "loading.increments=1",
                    "loading.max_displacement=0.3e-3",
                    "gas.initial_pressure_ratio=0.5",
                ],
            )
        )
        assert r.converged, (base, r.failure)
        area[base] = r.summary["cells"][0]["inflated_area_m2"]
    assert area["free"] > 1.1 * area["seams"]
    assert area["bonded"] == pytest.approx(area["seams"], rel=0.01)


def test_membranes_do_not_cross_the_symmetry_line():
    """Half model: a loop whose outer face starts 0.05 mm from x = 0 is inflated until its
    radius has grown ~0.15 mm. The symmetry wall (its mirror image) stops it: the outer face
    ends on the wall, not across it (without the wall contact it crosses by ~0.1 mm)."""
    t0, r0 = 0.3e-3, 5e-3
    scene = tisim.load_scene(
        {
            "fingertip": None,
            "symmetry": "half",
            "gas": {"initial_pressure_ratio": 0.5},
            "bubbles": [
                {
                    "shape": "circle",
                    "radius": r0,
                    "center": [r0 + t0 / 2 + 0.05e-3, 20e-3],
                    "membrane": {"bending": False},
                }
            ],
            "mesh": {"element_size": 0.5e-3},
        }
    )
    r = tisim.simulate(scene)
    assert r.converged, r.failure
    m = r.model
    x = r.node_positions()[m.bubble_nodes(0)]
    assert x[:, 0].min() > t0 / 2 - 0.02 * m.element_size
    assert x[:, 0].min() < t0 / 2 + 0.02 * m.element_size  # it does lean on the wall


@pytest.mark.parametrize("h", [0.2e-3, 0.1e-3])
def test_fine_membranes_inflate_without_spurious_self_contact(h):
    """Segments shorter than the wall: near a seam dome and base film are closer than the wall
    thickness by construction; they must not be taken for a fold (that left the inflation in a
    limit cycle at 0.2 mm before the exclusion scaled with the wall thickness)."""
    r = tisim.simulate(
        tisim.load_scene(
            {
                "fingertip": None,
                "bubbles": [{"shape": "dome"}],
                "mesh": {"element_size": h},
                "solver": {"max_steps": 20000},
            }
        )
    )
    assert r.converged, r.failure
    assert r.summary["cells"][0]["inflated_area_m2"] > r.summary["cells"][0]["initial_area_m2"]


def test_neighbouring_bubbles_do_not_overlap():
    """Two loops whose walls start 0.05 mm apart are inflated until each radius has grown
    ~0.15 mm: membrane-membrane contact keeps the outer faces apart (about one wall
    thickness between the mid-lines) instead of letting the loops overlap."""
    t0, r0 = 0.3e-3, 5e-3
    gap = 2 * r0 + t0 + 0.05e-3
    loops = [
        {"shape": "circle", "radius": r0, "center": [x, 20e-3], "membrane": {"bending": False}} for x in (0.0, gap)
    ]
    r = tisim.simulate(
        tisim.load_scene(
            {
                "fingertip": None,
                "bubbles": loops,
                "gas": {"initial_pressure_ratio": 0.5},
                "mesh": {"element_size": 0.5e-3},
            }
        )
    )
    assert r.converged, r.failure
    m = r.model
    a, b = (r.node_positions()[m.bubble_nodes(i)] for i in (0, 1))
    d = np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2))
    assert d > t0 - 0.02 * m.element_size
    assert d < t0 + 0.1 * m.element_size  # they do touch
