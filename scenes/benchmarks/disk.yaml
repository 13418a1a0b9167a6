# Benchmark, not a fingertip: a homogeneous Mooney-Rivlin disk (R 8 mm) on a rigid core (R 3 mm)
# pressed 2 mm onto the rigid plate in 10 increments; the same continuum problem that
# tools/felupe_disk.py solves with FElupe (implicit Newton, mixed u/p/J quads), run side by side by
# `python tools/bench.py --only felupe`. SI units: m, Pa; forces per unit depth, N/m.
name: disk
symmetry: none

fingertip:
  width: 16.0e-3
  height: 16.0e-3
  center_x: 0.0
  bone: {width: 6.0e-3, height: 6.0e-3, offset_y: 0.0}   # the rigid core, carries the displacement
  nail: {thickness: 0.0}
  # one material in every layer: c10 2 kPa, c01 0.5 kPa, K 250 kPa (poisson_ratio 0.490066:
  # K = 2 mu (1 + nu) / (3 (1 - 2 nu)) with mu = 2 (c10 + c01) = 5 kPa)
  layers:
    outer_skin:
      thickness: 0.4e-3
      material: {model: mooney_rivlin, c10: 2.0e3, c01: 0.5e3, poisson_ratio: 0.490066}
    inner_skin:
      thickness: 0.8e-3
      material: {model: mooney_rivlin, c10: 2.0e3, c01: 0.5e3, poisson_ratio: 0.490066}
    subcutaneous:
      material: {model: mooney_rivlin, c10: 2.0e3, c01: 0.5e3, poisson_ratio: 0.490066}

bubbles: []

contact: {friction: 0.0}

loading:
  type: quasi_static
  max_displacement: 2.0e-3
  increments: 10

mesh:
  element_size: 0.4e-3
