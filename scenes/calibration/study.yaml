# Calibration of the study's unstated configuration (tisim calibrate; spec format: tisim/studyspec.py).
# Question: which bubble, base condition, cell pitch and subcutaneous stiffness, each within plausible
# bounds, give the study's three numbers at once: the minimum-stiffness pressures dp0/p_at = 0.3 (single)
# and 0.05 (double), and F = 104 N/m at d = 3 mm for the single bubble at dp0 = 0.3 p_at.
# Everything else in the comparison (strain ratios, peak positions, shapes) stays a prediction.
#
#   tisim calibrate scenes/calibration/study.yaml -j 2 -o out/calibrate_study
#
# Runs at the quick resolution of `tisim reproduce --quick` (half models, 0.8 mm elements, 6 increments);
# the best point is rerun at the full resolution (confirm_overrides) and written to best/*.yaml.
name: study
seed: 1
trials: 48
startup_trials: 16
overrides: [symmetry=half, mesh.element_size=0.8e-3, loading.increments=6]
confirm_overrides: [symmetry=half]
scenes:
  single: ../single_bubble.yaml
  double: ../double_bubble.yaml

parameters:
  width:
    range: [4.0e-3, 14.0e-3]
    source: >-
      cell diameter of bubble sheets and air-cushion glove liners: small-cell bubble wrap ~6-10 mm,
      the glove cells of the study's Fig. 1A about a finger pad wide or less (the pad contact is ~10-15 mm);
      4 mm is the smallest cell that still spans several of our 0.8 mm elements
    set:
      single: [bubbles.0.width]
      double: [bubbles.0.width]
  aspect:
    range: [0.2, 0.6]
    source: >-
      height / width of inflated sheet cells: small bubble wrap 4.8 mm on 10 mm (0.48), large 12.7 mm on
      25 mm (0.5); flatter glove-liner cells ~0.25; 0.6 is a cell taller than a half circle
    set:
      single: {bubbles.0.height: "aspect * width"}
      double: {bubbles.0.height: "aspect * width"}
  gap:
    range: [0.5e-3, 4.0e-3]
    source: >-
      weld strip between neighbouring cells of a bubble sheet (~1-3 mm); sets the double configuration's
      cell pitch (width + gap); the study shows two touching cells but gives no pitch
    set:
      double: {bubbles.0.center_x: "width / 2 + gap / 2"}
  base:
    choices: [free, seams]
    mode: search
    source: >-
      how the cell's base film meets the plate is not stated: a cell lying loose (free) or a sheet welded
      to its neighbours, the seams held (seams; bonded behaves like seams, docs/reproduction.md)
    set:
      single: [bubbles.0.base]
      double: [bubbles.0.base]
  subcut_mu:
    range: [0.75e3, 12.0e3]
    scale: log
    source: >-
      initial shear modulus 2 (c10 + c01) of the subcutaneous tissue, Pa (c10 : c01 = 4 : 1, nu = 0.49 kept);
      in-vivo and ex-vivo adipose / fingertip pulp moduli span ~0.5-10 kPa (e.g. Comley and Fleck 2010;
      Samani et al. 2007 fat E ~3 kPa); the shipped scenes' 2.95 kPa lies inside
    set:
      single: {fingertip.layers.subcutaneous.material.c10: "0.4 * subcut_mu", fingertip.layers.subcutaneous.material.c01: "0.1 * subcut_mu"}
      double: {fingertip.layers.subcutaneous.material.c10: "0.4 * subcut_mu", fingertip.layers.subcutaneous.material.c01: "0.1 * subcut_mu"}

  friction:
    range: [0.0, 0.8]
    source: >-
      Coulomb friction of every contact (skin on film, film on plate, film on film), not given in the study;
      dry polymer films on skin or steel ~0.3-1.0; 0 is the shipped scenes' frictionless choice. With a free
      base it holds the cells in place instead of letting the finger push them apart
    set:
      single: [contact.friction]
      double: [contact.friction]

quantities:
  single_min: {kind: min_pressure, scene: single, range: [0.0, 0.7], tol: 0.05, initial: [0.0, 0.1, 0.3, 0.5, 0.7]}
  double_min: {kind: min_pressure, scene: double, range: [0.0, 0.5], tol: 0.025, initial: [0.0, 0.05, 0.1, 0.3, 0.5]}
  single_F: {kind: force, scene: single, pressure: 0.3}

targets:
  # tolerances: half the study's pressure spacing there (0.1 / 2 around 0.3, 0.05 / 2 around 0.05), 2 % of F;
  # the searches' own tolerances match them
  - {quantity: single_min, value: 0.3, tolerance: 0.05}
  - {quantity: double_min, value: 0.05, tolerance: 0.025}
  - {quantity: single_F, value: 104.0, tolerance: 2.08}

pareto: [single_min, double_min]
