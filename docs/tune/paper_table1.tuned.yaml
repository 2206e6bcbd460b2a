# Tuned gains written by tflm-codegen 0.1.0:
#   tflm-codegen tune examples/paper_table1.yaml -o docs/tune/paper_table1.tuned.yaml
# from examples/paper_table1.yaml (config hash 164a8243c2bbd3c6).
# the Kalman weights minimize J = geometric mean x worst of the normalized RMS error relative to the static estimate (soft limit 0.07),
# t = 0.5..2 s, over 48 scenario(s) against the FE truth plant:
#   J = 3.506541e-01   (conventional observer: J = 3.234665e+06)
# MPGA: 4 populations x 20 individuals, weights in [1e-05, 1000] per element;
#   best run: seed 0, 30 generations (stopped by max_generations), 2240 evaluations.
#   the Kalman weights: force 0.000252167, modes [0.363371, 0.00930047], force_drift 1.27017
#   distance to the bounds (log10 decades; share of the box): [0] 1.4 / 6.6 (18%), [1] 4.56 / 3.44 (43%), [2] 2.97 / 5.03 (37%), [3] 5.1 / 2.9 (36%)
name: tflm
plant:
  length: 0.635
  density: 7850
  area: 2.83e-05
  youngs_modulus: 197000000000.0
  second_moment: 6.3617e-11
  slider_mass: 0.5
  payload_mass: 0.2
  guide_friction: 2.0
  structural_damping: 0.01
  coulomb_friction: 0.0
  fe_elements: 20
model:
  modes: 2
  basis: loaded
  formulation: consistent
  force_disturbance: true
observer:
  sample_time: 0.001
  points: [0.4, 0.5]
  noise:
    slider_position: 1.0e-06
    tip_deflection: 0.0001
  kalman:
    force: 0.00025216741774767285
    modes: [0.3633711695440822, 0.009300470602285692]
    force_drift: 1.2701735030539834
scenario:
  duration: 2.0
  initial_offset: 0.0
  move:
    distance: 0.5
    velocity: 0.5
    acceleration: 2.0
  observer_start: measured
  metrics_start: 0.5
  controller:
    stiffness: 400.0
    damping: 40.0
  noise:
    slider_position: 1.0e-06
    tip_deflection: 5.0e-05
    seed: 0
tuning:
  search: kalman
  bounds: [1.0e-05, 1000.0]
  objective: points
  aggregate: relative
  error_limit: 0.07
  populations: 4
  individuals: 20
  stall_generations: 8
  max_generations: 30
  scenarios:
    payload_mass: [0.1, 0.4]
    youngs_modulus_scale: [0.9, 1.1]
    coulomb_friction: [0.0, 0.6]
    tip_noise: [0.0, 0.0001]
    moves: [{distance: 0.5, velocity: 0.5, acceleration: 2.0}, {distance: 0.5, velocity: 1.0, acceleration: 30.0},
      {distance: 0.5, velocity: 1.0, acceleration: 100.0}]
    fe_elements: 10
