"""tisim: explicit finite elements (Taichi) for a fingertip pressed into air-cushioned glove bubbles.

Python API (everything below is importable from `tisim`; heavy modules load on first use):

    scene = tisim.load_scene("scenes/single_bubble.yaml", ["gas.initial_pressure_ratio=0.3"])
    result = tisim.simulate(scene)                 # quasi-static curve -> Result
    result.history["force_N_per_m"], result.summary["secant_stiffness_N_per_m2"]
    result.write("out/p03")                        # history.csv, summary.json, fields, paraview/

    tisim.run_sweep(path, [("gas.initial_pressure_ratio", [0, 0.3])], "out/sw")   # -> SweepResult
    tisim.minimize_stiffness(path, "gas.initial_pressure_ratio", 0, 0.8, "out/opt")
    tisim.simulate_vibration(tisim.load_scene("scenes/vibration_single.yaml"))  # -> VibrationResult
    tisim.reproduce_study("out/reproduce", quick=True)   # the study's runs, figures and report
    tisim.reproduce_scene_sets("out/reproduce")          # literature and study-calibrated scenes side by side
    tisim.run_calibration("scenes/calibration/study.yaml", "out/cal", jobs=2)  # -> CalibrationResult

Errors: `SceneError` (bad input, one line naming file, key and expectation) and
`NumericalFailure` (a run that cannot go on, with a diagnostic and a hint).
Taichi is initialised by the run functions, never at import.
"""

__version__ = "0.1.0"

from .scene import Scene, SceneError, load_scene  # noqa: E402

# name -> (module, attribute), imported on first access so that `import tisim` stays light
_LAZY = {
    "Result": ("result", "Result"),
    "NumericalFailure": ("solver", "NumericalFailure"),
    "run_sweep": ("sweep", "sweep"),  # not `sweep`: that name is the submodule
    "SweepResult": ("sweep", "SweepResult"),
    "minimize_stiffness": ("optimize", "minimize_stiffness"),
    "OptimizeResult": ("optimize", "OptimizeResult"),
    "simulate_vibration": ("vibration", "simulate_vibration"),
    "VibrationResult": ("vibration", "VibrationResult"),
    "reproduce_study": ("reproduce", "reproduce"),
    "reproduce_scene_sets": ("reproduce", "reproduce_all"),
    "run_calibration": ("calibrate", "calibrate"),  # not `calibrate`: that name is the submodule
    "CalibrationResult": ("calibrate", "CalibrationResult"),
}


def simulate(scene, progress=None):
    """Run a quasi-static scene (a path, a dict or a `Scene`) and return its `Result`:
    inflation, placement touching the bubbles, then `loading.increments` bone
    displacements to `loading.max_displacement`. `progress(k, n, row)` is called
    after each converged increment. A run that stops early returns the converged
    part with `result.converged == False` and `result.failure` saying why."""
    from .quasistatic import simulate as _simulate

    return _simulate(scene, progress)


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(f".{module}", __name__), attr)
    raise AttributeError(f"module 'tisim' has no attribute {name!r}")


__all__ = ["Scene", "SceneError", "load_scene", "simulate", *_LAZY, "__version__"]
