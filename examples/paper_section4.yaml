# The paper's own section 4 (Ju et al., JVE 2015), reproduced: the arm of Table 1, the
# cantilever mode basis of eq. 2, one mode, K_e from the Riccati equation (eq. 16-17), K_p
# tuned by the MPGA (eq. 23), a noise-free scenario with the paper's initial disturbance
# (plant at Z = 0.3 m, observer started at 0). docs/report is generated from this file:
#   tflm-codegen report examples/paper_section4.yaml -o docs/report
# For the arm's recommended observer (payload-aware modes, noise-aware gains tuned over an
# envelope of payloads, stiffness, noise and moves) see examples/paper_table1.yaml.
#
# K_p is the tip-feedback gain of eq. 14, tuned by the MPGA (paper section 3) to minimize
# J = integral |w~(L, t)| dt (eq. 23, t_f = 2.5 s) over the scenario below against the FE
# truth plant, K_e fixed, with the default tuning settings (10 populations x 40
# individuals, stall 10 generations, K_p in [-2000, 2000] per element):
#   tflm-codegen tune examples/paper_section4.yaml --runs 5 -o docs/tune/paper_section4.tuned.yaml
# All five seeds end at a corner of the box: the noise-free scenario puts no price on gain.
name: tflm
plant:
  length: 0.635             # L_b m
  density: 7850             # rho_b kg/m^3
  area: 2.83e-5             # A_b m^2
  youngs_modulus: 197e9     # E_b Pa
  second_moment: 6.3617e-11 # I_b m^4 (not in Table 1: A_b = pi*(3 mm)^2, a 6 mm round rod)
  slider_mass: 0.5          # m_b kg
  payload_mass: 0.2         # m_t kg
  guide_friction: 2.0       # v_c N s/m
  structural_damping: 0.01  # mu_s N s/m^2
  coulomb_friction: 0.0     # N, truth plant only
  fe_elements: 20           # truth plant mesh
model:
  modes: 1
  basis: cantilever         # eq. 2: the shapes of the beam without its payload
  formulation: consistent
observer:
  sample_time: 0.001
  points: [0.4, 0.5]
  riccati:
    Q: [1.0e-2, 1.0e-6, 1.0, 1.0e-6]   # diag over [Z, q_1, dZ, dq_1]
    R: 1.0e-6                          # slider position, m^2
  K_p: [-2000.0, 2000.0, 2000.0, 2000.0]
scenario:
  duration: 2.5             # s
  initial_offset: 0.3       # m, plant Z(0); the observer starts at 0
  observer_start: zero      # the paper's initial disturbance
  acceleration: 1.0         # m/s^2 during the uniform-acceleration phase
  acceleration_time: 0.25   # s, then constant velocity
  controller:
    stiffness: 400.0        # N/m
    damping: 40.0           # N s/m
  noise:
    slider_position: 0.0    # m (standard deviation)
    tip_deflection: 0.0     # m
    seed: 0
