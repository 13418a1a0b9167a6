# Fingertip pressed into two neighbouring air bubbles at once (the study's second
# configuration), half model as in the study. SI units: m, Pa; forces per unit depth (full model), N/m.
# Sources: "study" = Med. Eng. Phys. 34(3):386-393 (2012); every other value says where it comes from.
name: double_bubble
symmetry: half                            # study: half model, horizontal displacement fixed on x = 0

fingertip:
  # Section dimensions are not given in the study ("average male index finger"). Chosen from
  # anthropometry of the adult male index finger at mid distal segment: breadth ~16-18 mm,
  # depth ~13-15 mm (e.g. Garrett 1971; Greiner 1991 ANSUR). Inference, not calibrated.
  width: 16.0e-3
  height: 14.0e-3
  center_x: 0.0
  bone:
    # Distal phalanx shaft ~6 mm wide, ~3.5 mm thick, lying dorsal of the section centre
    # (typical radiographic proportions). Inference, not calibrated. Rigid; carries the displacement.
    width: 6.0e-3
    height: 3.5e-3
    offset_y: 1.5e-3
  nail:
    thickness: 0.6e-3                     # study
    arc_deg: 100.0                        # chosen: the nail plate spans about the dorsal third
    material: {model: linear_elastic, youngs_modulus: 170.0e6, poisson_ratio: 0.30}   # study
  layers:
    outer_skin:
      thickness: 0.1e-3                   # study
      material: {model: linear_elastic, youngs_modulus: 2.0e6, poisson_ratio: 0.30}   # study
    inner_skin:
      thickness: 1.26e-3                  # study
      # Two-term Mooney-Rivlin as in the study; its constants are not given there. Chosen: initial
      # shear modulus 2 (c10 + c01) = 50 kPa, the order of in-vivo dermis moduli (tens of kPa,
      # e.g. Hendriks et al. 2006 suction tests); nu = 0.49 (K/mu ~ 50) because fingertip
      # tissue changes volume by at most ~5 % under indentation. Not calibrated.
      material: {model: mooney_rivlin, c10: 20.0e3, c01: 5.0e3, poisson_ratio: 0.49}
    subcutaneous:
      # CALIBRATED (the only calibrated number): constants not given in the study. c10 and c01
      # (ratio 4:1, nu = 0.49 kept) were scaled together until scenes/single_bubble.yaml gives
      # the study's F = 104 N/m at d = 3 mm for dp0 = 0.3 p_at (tools/calibrate.py: scale 0.2946
      # of 4 kPa / 1 kPa, F = 104.1 N/m at mesh.element_size 0.4 mm). Initial shear modulus
      # 2.95 kPa (E ~ 9 kPa) lies in the range reported for adipose tissue (~1-10 kPa).
      material: {model: mooney_rivlin, c10: 1.18e3, c01: 0.295e3, poisson_ratio: 0.49}

bubbles:
  # Same cells as in single_bubble.yaml; the two bubbles sit symmetrically about the finger with
  # a 2 mm weld strip between their seams (bubble-sheet pitch 12 mm). Inference, not calibrated.
  # The half model holds the bubble at x > 0; its mirror image is implied.
  - shape: dome
    width: 10.0e-3
    height: 4.0e-3
    center_x: 6.0e-3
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
  initial_pressure_ratio: 0.05            # study: 0, 0.05, 0.1, 0.3, 0.5 (0.05 = reported minimum stiffness)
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
