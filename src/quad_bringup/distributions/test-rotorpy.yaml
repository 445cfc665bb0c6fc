# A held-out test set on RotorPy's Multirotor (scenario `rotorpy`: a plant this project did not write, with its
# 5 ms motor lag and rotor drag; docs/plant-models.md): the ranges of test.yaml, another seed, the paper's
# steps + sinusoid (a trajectory entry sets only the reference, so the plant comes from the base scenario).
# `quad compare --distribution` judges every scheme's shipped and distribution-tuned gains on it
# (docs/results.md, "Held-out comparison").
distribution:
  scenario: rotorpy
  seed: 2203
  description: held-out test set on RotorPy (paper steps; the ranges of test.yaml)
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
