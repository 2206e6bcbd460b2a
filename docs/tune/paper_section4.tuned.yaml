# Tuned gains written by tflm-codegen 0.1.0:
#   tflm-codegen tune examples/paper_section4.yaml -o docs/tune/paper_section4.tuned.yaml --runs 5
# from examples/paper_section4.yaml (config hash 37a47fc497cb2047).
# K_p minimize J = mean over the scenarios of integral |w~(L, t)| dt (objective tip, eq. 23),
# t = 0..2.5 s, over 1 scenario(s) against the FE truth plant:
#   J = 6.608243e-05 m s   (conventional observer: J = 1.507550e-03 m s)
# MPGA: 10 populations x 40 individuals, K_p in [-2000, 2000] per element;
#   best run: seed 0, 20 generations (stopped by stall), 7600 evaluations.
#   K_p: [-2000, 2000, 2000, 2000]
#   distance to the bounds (1/s per m; share of the box): [0] 0 / 4e+03 (0%), [1] 4e+03 / 0 (0%), [2] 4e+03 / 0 (0%), [3] 4e+03 / 0 (0%)
#   warning: the optimum lies on (within 1% of) a bound in element 0 (lower), element 1 (upper), element 2 (upper), element 3 (upper): the box, not the fitness, decides these elements
# Best J over seeds 0, 1, 2, 3, 4:
#   min 6.608243e-05, median 6.608243e-05, max 6.608243e-05 m s (relative spread 0).
# K_e: the values the tuning used (from observer.riccati of the input), explicit;
#   riccati is left out (exactly one of K_e and riccati is allowed).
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
  modes: 1
  basis: cantilever
  formulation: consistent
observer:
  sample_time: 0.001
  points: [0.4, 0.5]
  K_e: [107.43573975471311, 1.2582143671466424, 771.219088318968, 1.563381863557835]
  K_p: [-2000.0, 2000.0, 2000.0, 2000.0]
scenario:
  duration: 2.5
  initial_offset: 0.3
  observer_start: zero
  acceleration: 1.0
  acceleration_time: 0.25
  controller:
    stiffness: 400.0
    damping: 40.0
  noise:
    slider_position: 0.0
    tip_deflection: 0.0
    seed: 0
