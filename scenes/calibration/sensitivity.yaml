# Global sensitivity of the study's claims to the configuration the study does not state
# (tools/sensitivity.py; spec format: tisim/studyspec.py). Question: which unstated inputs decide the
# minimum-stiffness pressures, the force at 3 mm and the strain numbers the comparison with the study
# rests on, and which hardly matter. Morris screening of every parameter goes first; Sobol indices
# follow on the few factors that matter:
#
#   python tools/sensitivity.py scenes/calibration/sensitivity.yaml --method morris --trajectories 4 -j 2
#   python tools/sensitivity.py scenes/calibration/sensitivity.yaml --method sobol --factors A,B,C --n 8 -j 2 \
#       [--base out/calibrate_study/calibrate.json]
#
# The scenes, overrides and the first six parameters (ranges and sources) are those of study.yaml; the
# fingertip's section, bone, inner-skin stiffness and the wall's bending are added. Runs at the quick
# resolution of `tisim reproduce --quick` (half models, 0.8 mm elements, 6 increments). No targets:
# nothing is fitted here.
name: sensitivity
seed: 1
# max_steps: an increment that has not converged in 100,000 steps (20x a typical one) is cut in halves
# sooner than with the scenes' 200,000, which bounds the cost of the points that chatter.
overrides: [symmetry=half, mesh.element_size=0.8e-3, loading.increments=6, solver.max_steps=100000]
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
    range: [0.1, 0.8]
    source: >-
      Coulomb friction of every contact (skin on film, film on plate, film on film), not given in the study;
      dry polymer films on skin or steel ~0.3-1.0. With a free base it holds the cells in place instead of
      letting the finger push them apart. The screening starts at 0.1, not at the calibration's 0: a free
      double configuration without friction is ill-posed (the cells slide apart, the force at 3 mm falls
      towards zero) and its relaxation takes minutes per point
    set:
      single: [contact.friction]
      double: [contact.friction]

  bending:
    choices: [true, false]
    source: >-
      whether the bubble wall carries bending stiffness D = E t^3 / 12 (1 - nu^2) (the shipped scenes: true,
      the study models the wall as a solid) or is a pure membrane (the usual idealisation of a 0.3 mm film);
      the switch measures how much the claims rest on that modelling choice
    set:
      single: [bubbles.0.membrane.bending]
      double: [bubbles.0.membrane.bending]
  inner_mu:
    range: [20.0e3, 100.0e3]
    scale: log
    source: >-
      initial shear modulus 2 (c10 + c01) of the inner skin (dermis), Pa (c10 : c01 = 4 : 1, nu = 0.49 kept);
      in-vivo dermis moduli are tens of kPa (e.g. Hendriks et al. 2006 suction tests); 20-100 kPa spans
      that order around the shipped 20 kPa / 5 kPa, which is inner_mu = 50 kPa
    set:
      single: {fingertip.layers.inner_skin.material.c10: "0.8 * inner_mu / 2", fingertip.layers.inner_skin.material.c01: "0.2 * inner_mu / 2"}
      double: {fingertip.layers.inner_skin.material.c10: "0.8 * inner_mu / 2", fingertip.layers.inner_skin.material.c01: "0.2 * inner_mu / 2"}
  section_w:
    range: [14.0e-3, 19.0e-3]
    source: >-
      fingertip section breadth, m: adult index finger distal-segment breadth ~14-19 mm over female and male
      adults (anthropometry, e.g. Garrett 1971; Greiner 1991 ANSUR); the study's "average male index finger"
      is not dimensioned; the shipped 16 mm lies inside
    set:
      single: [fingertip.width]
      double: [fingertip.width]
  section_h:
    range: [11.0e-3, 16.0e-3]
    source: >-
      fingertip section depth (palmar-dorsal), m: adult index finger distal-segment depth ~11-16 mm (same
      anthropometric sources as section_w); the shipped 14 mm lies inside
    set:
      single: [fingertip.height]
      double: [fingertip.height]
  bone_scale:
    range: [0.8, 1.2]
    source: >-
      factor on the distal phalanx ellipse (6 mm wide, 3.5 mm thick in the shipped scenes), both axes
      together: radiographic distal phalanx shaft sizes vary by about +-20 % between adults
    set:
      single: {fingertip.bone.width: "6.0e-3 * bone_scale", fingertip.bone.height: "3.5e-3 * bone_scale"}
      double: {fingertip.bone.width: "6.0e-3 * bone_scale", fingertip.bone.height: "3.5e-3 * bone_scale"}
  bone_offset:
    range: [0.5e-3, 2.5e-3]
    source: >-
      dorsal offset of the bone centre above the section centre, m: the distal phalanx lies nearer the nail
      than the pulp surface (typical radiographic proportions); 0.5-2.5 mm spans a nearly central to a clearly
      dorsal bone; the shipped 1.5 mm lies in the middle. Large offsets with a large bone in a thin section
      put the bone into the skin: such points do not load (tools/sensitivity.py skips their trajectories)
    set:
      single: [fingertip.bone.offset_y]
      double: [fingertip.bone.offset_y]

quantities:
  single_min: {kind: min_pressure, scene: single, range: [0.0, 0.7], tol: 0.05, initial: [0.0, 0.1, 0.3, 0.5, 0.7]}
  double_min: {kind: min_pressure, scene: double, range: [0.0, 0.5], tol: 0.025, initial: [0.0, 0.05, 0.1, 0.3, 0.5]}
  single_F: {kind: force, scene: single, pressure: 0.3}
  eps_single_03: {kind: strain_at_force, scene: single, pressure: 0.3, force: 104}
  eps_double_005: {kind: strain_at_force, scene: double, pressure: 0.05, force: 104}
  eps_single_0: {kind: strain_at_force, scene: single, pressure: 0.0, force: 104}
  ratio_double_single: {kind: ratio, of: [eps_double_005, eps_single_03]}
  ratio_single_0_03: {kind: ratio, of: [eps_single_0, eps_single_03]}
