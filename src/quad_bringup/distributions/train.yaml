# The tuner's training distribution (docs/tuning.md): `quad tune SCHEME --distribution` this file.
# Disjoint from test.yaml: another seed, and test.yaml adds a trajectory this one never flies (the tour)
# and wider disturbance, mismatch and offset ranges. No sensor noise or gusts here: members that draw
# their own noise or gust realisation cannot share a batch (docs/tuning.md, "Evaluation").
distribution:
  scenario: paper
  seed: 1101
  description: training set of quad tune (paper steps and figure-8; disturbances, mismatch, offsets)
  disturbance:
    amplitude: [1.0, 2.5]
    frequency_rad_s: [0.4, 1.6]
    phase_rad: [0.0, 6.283185307179586]
  mass_scale: [0.8, 1.2]
  inertia_scale: [0.8, 1.2]
  initial_offset:
    position_m: [-0.1, 0.1]
    attitude_rad: [-0.03, 0.03]
  trajectories:
    - {name: paper, weight: 1}
    - {name: figure8, weight: 1, scenario: figure8}
