# The study's claims and how `tisim reproduce` judges ours against them (read by tisim/claims.py).
# The study: Med. Eng. Phys. 34(3):386-393 (2012); "Results" and "Discussion" are its sections 3 and 4.
# Package data (pyproject.toml), so that an installed tisim finds it; the scenes it names are read
# from the scenes folder (`tisim reproduce --scenes`).
#
# Each claim names a measure (numbers computed from a scene set's reproduction record, tisim/claims.py
# MEASURES) with its arguments, and a rule (the verdict from those numbers, RULES) with its parameters.
# The texts are Python str.format templates filled from the measure's numbers; `also` adds other
# measures' values, `choose` a phrase picked by one of the measure's flags, `lists` one text per item of a
# list the measure gives, joined. The explanation is shown unless the verdict is a plain "agree".
# The rows keep this order in every report. SI units, dp0 / p_at for pressures; names ending _mm are mm.

reference_force: 104.0   # N/m: where the study compares its states, Figs. 5 and 6 (Results)

setups:   # the study's two configurations (Results, Fig. 2A, 2B)
  - name: single
    pressures: [0.0, 0.1, 0.3, 0.5, 0.7]    # its five initial pressures (Results, Fig. 3)
    study_minimum: 0.3                       # its minimum-stiffness pressure (Results, Fig. 4A)
  - name: double
    pressures: [0.0, 0.05, 0.1, 0.3, 0.5]   # (Results, Fig. 3)
    study_minimum: 0.05                      # (Results, Fig. 4B)

scene_sets:   # scene files relative to the scenes folder (tisim reproduce --scenes); the first is the default
  - name: literature
    title: literature default
    scenes: {single: single_bubble.yaml, double: double_bubble.yaml}
    calibrated: [force_single_0.3]   # tools/calibrate.py fits the subcutaneous constants to it
  - name: calibrated
    title: study-calibrated
    scenes: {single: study_single.yaml, double: study_double.yaml}
    calibrated: [force_single_0.3, min_pressure_single, min_pressure_double]   # scenes/calibration/study.yaml

calibrated_note:   # the explanation of a row its scene set was fitted to (its verdict gets " (calibrated)")
  explanation: calibrated against this number (scenes/calibration/study.yaml); not a prediction
  not_reached: >-
    ; no point within the bounds reached it with the other targets (docs/reproduction.md, the Pareto front)

verdict_rules: >-   # the report's summary of the rules below
  Verdict rules: a pressure agrees when the study's value lies in our bracket widened by half the study's own
  pressure spacing there, and partly when our stiffness at the study's pressure is within 2 % of our minimum;
  a ratio agrees within 25 % of the study's value, partly when it points the same way.

claims:
  # Results, Fig. 4: "The contact stiffness reaches a minimum ... 0.3 and 0.05".
  - &min_pressure
    id: min_pressure_single
    claim: "contact stiffness is lowest at dp0/p_at = {study:g} ({setup})"
    study: "{study:g}"
    ours: "{best:.3g} (bracket {lo:.3g}-{hi:.3g}); stiffness at {study:g} is {excess:+.1%} above it"
    explanation: >-
      our secant stiffness {trend}: with the base seams held the dome keeps its shape at dp0 = 0 (wall bending)
      and the finger reaches neither the plate nor a collapsed wall within 3 mm (lowest skin point
      {clearance_zero:.2f} mm above the plate at dp0 = 0), so the gas stiffness gamma p / V, which grows with p,
      governs; the base condition decides this (docs/reproduction.md, sensitivity)
    choose:
      trend: {if: rises, then: rises monotonically with dp0, else: is not minimal there}
    measure: {min_pressure: {setup: single}}
    # widen: half the study's pressure spacing, its own resolution; slack: the bracket ends are sums of floats
    rule: {bracket: {widen: 0.5, slack: 1.0e-9, partly_excess: 0.02}}
  - <<: *min_pressure
    id: min_pressure_double
    measure: {min_pressure: {setup: double}}

  # Results, Fig. 4A: "the lowest force-displacement curve reaches a magnitude of 104 N/m".
  - id: force_single_0.3
    claim: "single bubble, dp0 = 0.3 p_at: F = 104 N/m at d = 3 mm"
    study: 104 N/m
    ours: "{value:.1f} N/m"
    explanation: the subcutaneous constants were calibrated to this number; it is not a prediction
    fitted: true   # in every scene set (see scene_sets): not a prediction
    measure: {force_at_3mm: {setup: single, pressure: 0.3}}
    rule: {relative: {target: 104.0, rel: 0.03}}   # N/m; 3 %: the quick mesh's F(3 mm) is 0.9 % above the fine one's

  # The ratio rule: agree within `agree` of the study's ratio; partly where the study's is below 1 and
  # ours too (its "about 50 %" says "smaller"), or where the study's is 1 and ours within `partly_equal` of 1.
  # Discussion: "the volumetric strain ... for double air bubble contact is approximately 50% of that for
  # the single".
  - id: strain_double_over_single
    claim: at F = 104 N/m the max volumetric tissue strain of double contact is about 50 % of single
    study: "0.5"
    ours: >-
      {value:.2f} at the study's pressures (0.05 / 0.3); {own:.2f} at our minimum-stiffness pressures;
      {zero:.2f} at dp0 = 0
    explanation: >-
      double contact lowers the strain in our model too, but less: the finger sinks between the two cells
      (skin {clearance_double:.2f} mm above the plate at 3 mm against {clearance_single:.2f} mm for the single),
      so the tissue under the bone is still squeezed; the cell pitch the study does not give sets how much
    measure: {strain_ratio: {of: [double, 0.05], to: [single, 0.3]}}
    also:
      own: {strain_ratio: {of: [double, minimum], to: [single, minimum]}}
      zero: {strain_ratio: {of: [double, 0.0], to: [single, 0.0]}}
      clearance_double: {clearance: {setup: double, pressure: 0.05}}
      clearance_single: {clearance: {setup: single, pressure: 0.3}}
    rule: {ratio: {study: 0.5, agree: 0.25, partly_equal: 0.5}}

  # Discussion: "the maximal volumetric strain ... for dp0 = 0 is approximately 50% of that at 0.3".
  - id: strain_single_zero_over_0.3
    claim: "single: max volumetric strain at dp0 = 0 is about 50 % of that at 0.3 p_at (same force)"
    study: "0.5"
    ours: "{value:.2f}"
    explanation: >-
      at equal force the strain follows the contact pressure; our 0.3 mm polyurethane wall (C01 = 3.8 MPa) grows
      only {growth:+.1%} in area when inflated to 0.3 p_at, so the bubble's shape and the contact patch barely
      change with dp0; a halving needs the much larger shape change of the study's Fig. 3
    measure: {strain_ratio: {of: [single, 0.0], to: [single, 0.3]}}
    also:
      growth: {area_growth: {setup: single, pressure: 0.3}}
    rule: {ratio: {study: 0.5, agree: 0.25, partly_equal: 0.5}}

  # Discussion: "for the double ... the maximal volumetric strain for dp0 = 0 is about identical to that at
  # ... 0.05".
  - id: strain_double_zero_over_0.05
    claim: "double: max volumetric strain about the same at dp0 = 0 and 0.05 p_at"
    study: "1"
    ours: "{value:.2f}"
    explanation: the two pressures change the bubble shape and hence the contact patch differently in our model
    measure: {strain_ratio: {of: [double, 0.0], to: [double, 0.05]}}
    rule: {ratio: {study: 1.0, agree: 0.25, partly_equal: 0.5}}

  # Discussion: "two maximums of the volumetric strain in the soft tissues: one is close to the bone-tissue
  # interface and one is within the subcutaneous tissue".
  - id: strain_peak_bone
    claim: one volumetric strain maximum lies close to the bone-tissue interface
    study: at the bone interface
    ours: "the global maximum lies within {zone_mm:g} mm of the bone in {count} of {total} states"
    explanation: the bone-interface peak is not the largest in every state
    measure: peak_near_bone
    rule: all_any

  # Discussion: the maximum "for the single air bubble contact is approximately at the center of the
  # subcutaneous tissues (Fig. 5B), whereas ... for the double ... close to the skin-subcutaneous
  # conjunction (Fig. 6B)". Position: 0 at the skin / subcutaneous junction, 1 at the bone.
  - &strain_location
    id: strain_location_single
    claim: "single: the interior volumetric strain maximum lies near the centre of the subcutaneous tissue"
    study: centre of the subcutaneous tissue
    ours: "{locations} (interior: > {zone_mm:g} mm from the bone; position 0 skin junction, 1 bone)"
    lists:
      locations:
        of: states
        item: "dp0 {p:.3g}: {layer}, depth {depth_mm:.2f} mm, position {position:.2f}"
        sep: "; "
    explanation: >-
      the interior peak sits under the centre of the contact, at a depth set by the contact width against the
      tissue thickness, which depend on the bubble and finger geometry the study does not give
    measure: {interior_peaks: {setup: single, layers: [inner_skin, subcutaneous], position: [0.25, 0.75]}}
    rule: all_any
  - <<: *strain_location
    id: strain_location_double
    claim: "double: the interior volumetric strain maximum lies near the skin / subcutaneous junction"
    study: skin / subcutaneous junction
    measure: {interior_peaks: {setup: double, layers: [inner_skin, subcutaneous], position: [-1.0, 0.25]}}

  # Results: "The maximal displacements were observed at the contact interface between the air bubble and
  # fingertip skin surface".
  - id: displacement_location
    claim: maximal displacements at the bubble-skin contact interface
    study: contact interface
    ours: "the vertical displacement relative to the bone is largest on the skin surface in {count} of {total} states"
    explanation: the bone carries the prescribed displacement; relative to it the skin at the contact moves most
    measure: {states_with: {flag: displacement.relative_max_on_skin_surface}}
    rule: all_any

  # Results, Fig. 3: "When the air bubbles were inflated to the initial air pressure, the volumes of the air
  # bubbles increased".
  - id: inflation_volume
    claim: inflation raises the bubble volume (Fig. 3)
    study: volume grows with dp0
    ours: "{growth}"
    lists:
      growth: {of: items, item: "{setup}: area x{last:.3f} at the highest dp0", sep: "; "}
    explanation: area does not grow monotonically with dp0
    measure: {area_growths: {setups: [single, double]}}
    rule: monotone
