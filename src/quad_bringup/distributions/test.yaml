# The held-out test distribution of `quad compare --distribution` (docs/results.md): disjoint from
# train.yaml (another seed; the waypoint tour, which the tuner never flew; wider ranges).
distribution:
  scenario: paper
  seed: 2202
  description: held-out test set (paper steps, figure-8 and the unseen waypoint tour; wider ranges)
  disturbance:
    amplitude: [0.5, 3.0]
    frequency_rad_s: [0.3, 2.0]
    phase_rad: [0.0, 6.283185307179586]
  mass_scale: [0.75, 1.25]
  inertia_scale: [0.75, 1.25]
  initial_offset:
    position_m: [-0.15, 0.15]
    attitude_rad: [-0.05, 0.05]
  trajectories:
    - {name: paper, weight: 1}
    - {name: figure8, weight: 1, scenario: figure8}
    - {name: tour, weight: 1, scenario: tour}
