# Fingertip pressed into two neighbouring air bubbles at once (the study's second configuration,
# half model as in the study): the STUDY-CALIBRATED scene.
# The keys marked CALIBRATED were fitted jointly, within plausible bounds (their sources are in
# scenes/calibration/study.yaml), to three numbers of the study: the minimum-stiffness pressures
# dp0/p_at = 0.3 (single) and 0.05 (double) and F = 104 N/m at d = 3 mm for the single bubble at 0.3 p_at:
#   tisim calibrate scenes/calibration/study.yaml -j 2   (docs/reproduction.md, "Calibration").
# No point within the bounds reaches all three: this is the best compromise (single 0.1, double 0.075,
# F 103.2 N/m at full resolution). Every other value is that of double_bubble.yaml (literature defaults).
# SI units: m, Pa; forces per unit depth (full model), N/m.
name: study_double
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
      # CALIBRATED: initial shear modulus 2 (c10 + c01) = 10.42 kPa (c10 : c01 = 4 : 1 and nu = 0.49 kept),
      # inside the 0.75-12 kPa searched (adipose / pulp tissue)
      # calibrated against the study's minimum-stiffness pressures (single 0.3, double 0.05) and
      # F(3 mm) = 104 N/m at 0.3 p_at (scenes/calibration/study.yaml, trial 41 of 48).
      material: {model: mooney_rivlin, c10: 4.1695e3, c01: 1.0424e3, poisson_ratio: 0.49}

bubbles:
  # Same cells as in study_single.yaml. CALIBRATED: width 8.86 mm, height 4.76 mm and a 1.89 mm weld strip
  # between the two cells' seams (pitch 10.75 mm; 0.5-4 mm searched); calibrated against the study's
  # minimum-stiffness pressures (single 0.3, double 0.05) and F(3 mm) = 104 N/m at 0.3 p_at
  # (scenes/calibration/study.yaml, trial 41 of 48).
  # The half model holds the bubble at x > 0; its mirror image is implied.
  - shape: dome
    width: 8.8596e-3
    height: 4.7596e-3
    center_x: 5.3759e-3                 # width / 2 + weld strip / 2
    # CALIBRATED: `free`, the cell lies loose on the plate (contact only; searched: free, seams).
    base: free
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
  # CALIBRATED: Coulomb friction 0.552 on every contact (0-0.8 searched; dry polymer film on skin or steel
  # ~0.3-1.0): it holds the loose cells in place.
  friction: 0.55202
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
