# The single-bubble scene of scenes/single_bubble.yaml with the fingertip section read from a
# mesh file (gmsh .msh via meshio) instead of the built-in O-grid. Everything but the fingertip
# block is as there. SI units: m, Pa; forces per unit depth, N/m.
name: own_mesh
symmetry: none

fingertip:
  # The section comes from a gmsh file instead of the built-in ellipses: the geometry of
  # scenes/single_bubble.yaml (16 x 14 mm, bone 6 x 3.5 mm 1.5 mm up, skin 0.1 + 1.26 mm, nail
  # 0.6 mm over 100 deg), meshed unstructured by tools/make_fingertip_mesh.py (3164 quads and 8
  # triangles; 0.2 mm along the skin curves, 0.4 mm at the bone; coordinates in mm). Its physical
  # groups name the layers and the bone; the width, height, bone, thickness and nail-arc keys are
  # not allowed beside mesh_file.
  mesh_file: meshes/fingertip.msh         # relative to this file
  mesh_scale: 1.0e-3                      # the file is in mm
  center_x: 0.0
  nail:
    material: {model: linear_elastic, youngs_modulus: 170.0e6, poisson_ratio: 0.30}   # study
  layers:
    outer_skin:
      material: {model: linear_elastic, youngs_modulus: 2.0e6, poisson_ratio: 0.30}   # study
    inner_skin:
      material: {model: mooney_rivlin, c10: 20.0e3, c01: 5.0e3, poisson_ratio: 0.49}  # as single_bubble.yaml
    subcutaneous:
      # CALIBRATED in scenes/single_bubble.yaml (built-in mesh) to F = 104 N/m at 3 mm; reused unchanged.
      material: {model: mooney_rivlin, c10: 1.18e3, c01: 0.295e3, poisson_ratio: 0.49}

bubbles:
  # Bubble size and shape are not given in the study. Chosen: a 10 mm wide, 4 mm high
  # circular-arc dome on a flat base film, the size of common glove-liner / bubble-sheet
  # cells (~10 mm diameter, 3-5 mm high). Inference, not calibrated.
  - shape: dome
    width: 10.0e-3
    height: 4.0e-3
    center_x: 0.0
    # How the base film meets the plate is not stated in the study. Default `seams`: the two
    # seams are held on the plate, as where a bubble sheet is welded between cells; the base
    # film between them lies free on the plate (contact only). See docs/model.md.
    base: seams
    membrane:
      thickness: 0.3e-3                   # study
      material: {model: mooney_rivlin, c10: 0.1e6, c01: 3.8e6}   # study (fit to tensile tests)
      bending: true                       # the study's wall is a solid: carry D = E t^3 / 12(1 - nu^2)

gas:
  gamma: 1.4                              # study (isentropic air)
  atmospheric_pressure: 1.01e5            # study
  initial_pressure_ratio: 0.3             # study: 0, 0.1, 0.3, 0.5, 0.7 (0.3 = reported minimum stiffness)
  connected: false

contact:
  friction: 0.0                           # not given in the study: frictionless
  penalty_scale: 10.0                     # chosen: penetration < 1 % of the element size; penalty = scale x (stiffer surface's plane-strain modulus) / element size
  search_interval: 10

probe: null

loading:
  type: quasi_static
  max_displacement: 3.0e-3                # study
  increments: 15

mesh:
  element_size: 0.4e-3

solver:
  precision: f64
  threads: 2
  arch: cpu
  tolerance: 1.0e-4
  kinetic_tolerance: 1.0e-6
  force_tolerance: 1.0e-3                 # reported force must balance the contact force to 0.1 %
  max_steps: 200000
  check_interval: 50
  mass_safety: 1.25                      # fictitious masses = 1.25 x the stiffness bound (1 = stability limit)
  coarse_spacing: 4.0e-3                 # coarse modes of the relaxation: bilinear hats on a 4 mm grid (0: none)
  parallel: auto
  extrapolate: true
  extrapolation_order: 2                  # quadratic start guess through the last three converged states
  kernel_optimization: true               # false: compile ~7x faster on an empty kernel cache, step ~4 % slower
