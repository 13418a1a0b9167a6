"""Scene loading: defaults, overrides, and one-line errors naming file, key and expectation."""

import re

import numpy as np
import pytest

from conftest import SCENES
from tisim.scene import MooneyRivlin, SceneError, load_scene


@pytest.mark.parametrize("name", ["single_bubble", "double_bubble", "bare_finger"])
def test_shipped_scenes_load(name):
    s = load_scene(SCENES / f"{name}.yaml")
    assert s.name == name
    assert s.source.endswith(f"{name}.yaml")


def write(tmp_path, text, name="scene.yaml"):
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return p


@pytest.mark.parametrize(
    "text,path,expect",
    [
        ("bubles: []", "bubles", "did you mean 'bubbles'"),
        ("gas: {gamma: 1.0}", "gas.gamma", "expected > 1"),
        ("gas: {gamma: fast}", "gas.gamma", "expected a number"),
        (
            "fingertip: {layers: {outer_skin: {thickness: -1e-4}}}",
            "fingertip.layers.outer_skin.thickness",
            "expected > 0",
        ),
        (
            "fingertip: {layers: {inner_skin: {material: {model: mooney_rivlin, c01: 1e3}}}}",
            "fingertip.layers.inner_skin.material.c10",
            "required key missing",
        ),
        (
            "fingertip: {layers: {inner_skin: {material: {model: neo_hooke, c10: 1e3}}}}",
            "fingertip.layers.inner_skin.material.model",
            "expected one of mooney_rivlin, linear_elastic",
        ),
        ("fingertip: {bone: {width: 15e-3}}", "fingertip.bone", "inside the subcutaneous tissue"),
        ("fingertip: {nail: {thickness: 2e-3}}", "fingertip.nail.thickness", "expected < outer + inner skin"),
        ("bubbles: [{center_x: 0}, {center_x: 5e-3}]", "bubbles[1]", "overlaps bubbles[0]"),
        ("solver: {precision: f16}", "solver.precision", "expected one of f32, f64"),
        ("solver: {max_steps: 1.5}", "solver.max_steps", "expected an integer"),
        ("loading: {increments: .nan}", "loading.increments", "expected an integer"),
        ("mesh: {element_size: .inf}", "mesh.element_size", "expected a finite number"),
        ("symmetry: half\nfingertip: {center_x: 1e-3}", "fingertip.center_x", "expected 0 with symmetry: half"),
        ("symmetry: half\nbubbles: [{center_x: 5.1e-3}]", "bubbles[0].center_x", "would cross the symmetry line"),
        ("- a\n- b", "<top>", "expected a mapping"),
        ("gas: [1, 2", "", "not valid YAML"),
    ],
)
def test_bad_scenes_give_one_line_errors(tmp_path, text, path, expect):
    p = write(tmp_path, text)
    with pytest.raises(SceneError) as err:
        load_scene(p)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(str(p))
    assert path in msg
    assert expect in msg


def test_empty_and_non_utf8_files(tmp_path):
    with pytest.raises(SceneError, match="empty"):
        load_scene(write(tmp_path, ""))
    with pytest.raises(SceneError, match="not UTF-8"):
        load_scene(write(tmp_path, b"name: \xff\xfe"))


def test_numbers_without_a_dot_are_floats_and_overrides_apply(tmp_path):
    p = write(tmp_path, "bubbles: [{width: 8e-3, height: 3e-3}]\nmesh: {element_size: 5e-4}")
    s = load_scene(
        p,
        [
            "gas.initial_pressure_ratio=0.7",
            "bubbles.0.base=free",
            "bubbles[0].membrane.bending=false",
            "fingertip.layers.subcutaneous.material.c10=6e3",
        ],
    )
    assert s.bubbles[0].width == 8e-3 and s.mesh.element_size == 5e-4
    assert s.gas.initial_pressure_ratio == 0.7
    assert s.bubbles[0].base == "free" and s.bubbles[0].membrane.bending is False
    assert s.fingertip.layers.subcutaneous.material.c10 == 6e3
    with pytest.raises(SceneError, match="bubbles.3: expected a list index below 1"):
        load_scene(p, ["bubbles.3.base=free"])
    with pytest.raises(SceneError, match="did you mean 'initial_pressure_ratio'"):
        load_scene(p, ["gas.initial_presure_ratio=0.3"])


def test_material_bulk_from_poisson_ratio():
    m = MooneyRivlin(c10=4e3, c01=1e3, poisson_ratio=0.49)
    assert m.shear_modulus == 10e3
    assert m.bulk == pytest.approx(2 * 10e3 * 1.49 / (3 * 0.02))
    assert m.youngs_modulus == pytest.approx(2 * 10e3 * 1.49)
    with pytest.raises(SceneError, match="not both"):
        load_scene(
            {
                "fingertip": {
                    "layers": {
                        "inner_skin": {
                            "material": {
                                "model": "mooney_rivlin",
                                "c10": 1e3,
                                "bulk_modulus": 1e5,
                                "poisson_ratio": 0.45,
                            }
                        }
                    }
                }
            }
        )


def test_control_characters_from_the_input_stay_on_one_line(tmp_path):
    """Found by tests/test_fuzz.py: a mesh_file name holding a carriage return was echoed
    raw, splitting the error over two lines. Control and line-break characters are escaped."""
    path = tmp_path / "s.yaml"
    path.write_text('fingertip: {mesh_file: "a\\r0\\u2028b"}\n')
    with pytest.raises(SceneError) as info:
        load_scene(path)
    msg = str(info.value)
    assert len(msg.splitlines()) == 1 and msg.startswith(f"{path}: fingertip.mesh_file: ")
    assert "a\\r0\\u2028b" in msg


FIGURE_EIGHT = [[-5e-3, 0.15e-3], [5e-3, 4e-3], [5e-3, 0.15e-3], [-5e-3, 4e-3]]


@pytest.mark.parametrize(
    "points, half, where",
    [
        (FIGURE_EIGHT, False, "points[0]-points[1] .* and points[2]-points[3]"),
        # a vertex on another segment: the outline touches itself
        ([[-4e-3, 0.15e-3], [4e-3, 0.15e-3], [4e-3, 3e-3], [0.0, 0.15e-3], [-4e-3, 3e-3]], False, "points"),
        # a spike: the outline runs back along itself
        ([[-4e-3, 0.15e-3], [4e-3, 0.15e-3], [4e-3, 3e-3], [4e-3, 1e-3], [-4e-3, 3e-3]], False, "points[1]-points[2]"),
        # half model: the chain touches the symmetry line between its ends, so it meets its mirror image
        ([[0.0, 0.15e-3], [4e-3, 0.15e-3], [0.0, 2e-3], [3e-3, 3e-3], [0.0, 4e-3]], True, "mirror image"),
        # a repeated point: a zero-length segment, which the crossing test does not see between neighbours
        ([[-4e-3, 0.15e-3], [4e-3, 0.15e-3], [4e-3, 0.15e-3], [0.0, 3e-3]], False, "points[1] and points[2] coincide"),
        ([[0.0, 1e-3]] * 4, False, "points[0] and points[1] coincide"),
    ],
)
def test_an_outline_that_crosses_itself_is_bad_input(tmp_path, points, half, where):
    """Exit 2 with one line naming the bubble and the two segments, before anything runs."""
    scene = {
        "symmetry": "half" if half else "none",
        "bubbles": [{"shape": "polyline", "base": "free", "points": points}],
    }
    pattern = ".*".join(re.escape(part) for part in where.split(" .* "))
    with pytest.raises(SceneError, match=r"bubbles\[0\]: the outline crosses or touches itself: .*" + pattern) as err:
        load_scene(scene)
    assert "\n" not in str(err.value)


def test_valid_outlines_pass_the_crossing_check():
    from tisim.mesh.bubble import outline_crossing

    concave = [[-4e-3, 0.15e-3], [4e-3, 0.15e-3], [4e-3, 3e-3], [0.0, 1.5e-3], [-4e-3, 3e-3]]
    load_scene({"bubbles": [{"shape": "polyline", "base": "free", "points": concave}]})
    ring = np.array(concave + concave[:1])
    assert outline_crossing(ring) is None
    assert outline_crossing(np.array(FIGURE_EIGHT + FIGURE_EIGHT[:1])) == (0, 2)


def test_unbounded_work_is_refused_with_an_estimate_and_can_be_allowed_on_purpose():
    """loading.increments 1e9 (or a stepped sine down to 0.01 Hz) asks for years of run time:
    exit 2 naming the key and the estimate, unless solver.max_estimated_hours allows it."""
    with pytest.raises(
        SceneError, match=r"loading\.increments: 1000000000 increments ask for about .* h .*max_estimated"
    ):
        load_scene(SCENES / "single_bubble.yaml", ["loading.increments=1000000000"])
    load_scene(SCENES / "single_bubble.yaml", ["loading.increments=1000000000", "solver.max_estimated_hours=1e9"])
    with pytest.raises(SceneError, match=r"vibration\.excitation\.frequencies: 2 frequencies of .* ask for about"):
        load_scene(SCENES / "vibration_single.yaml", ["vibration.excitation.frequencies=[0.01, 100]"])
    load_scene(SCENES / "vibration_single.yaml")  # the shipped 18-band spectrum: minutes, accepted
