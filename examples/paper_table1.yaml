# The arm of the paper's Table 1 (Ju et al., JVE 2015, section 4: a 6 mm round steel rod on
# a linear guide, 0.2 kg payload) with the recommended observer for it. SI units.
#
# Paths named below (examples/, benchmarks/, docs/) are in the tflm-codegen source
# repository, not in an installed package.
# Envelope (the design is tuned over it, tuning.scenarios below, and checked on other
# cases inside it by the tests and benchmarks/accuracy.py):
#   slider encoder sigma 1 um; tip-deflection sensor sigma up to 1e-4 m;
#   payload 0.1-0.4 kg; Young's modulus +-10 %; Coulomb guide friction up to 0.6 N;
#   point-to-point moves up to a = 100 m/s^2, v = 1 m/s;
#   the observer started at the measured slider position (<name>_init(s, Z measured)).
#   Checked on the motions a drive makes besides (python3 benchmarks/accuracy.py:
#   S-curves, reversing moves, scans of 0.05-3 mm and tip taps, with Coulomb friction;
#   the slow gain of observer.schedule was tuned with one of each kind, the moving gain
#   without): every case beats the static estimate (worst 0.97x, a tap); reversing moves
#   hold like point-to-point ones (<= 0.8 %, <= 4.4 %); scans and taps are the weakest
#   class: scans of 0.15 mm and less, their vibration near the encoder's error bar, keep
#   67-73 % errors, a tap under a 1e-4 m tip sensor 15 % (docs/benchmarks.md).
#   Every estimate's error bar (check; the header tflm.h) is its noise floor: the 1 um
#   encoder alone gives 7.2 / 5.4 um at 0.4 / 0.5 m with the moving gain (2.7 / 1.9 um
#   with the slow one), the tip sensor 0.30 / 0.44 of its sigma (0.28 / 0.41); a motion whose deflection is not well above that floor is not estimated to a
#   small normalized error (nor by the static estimate when sigma_w is large).
# Design: the modes of the beam carrying its payload (model.basis: loaded), 2 of them, a
# force-disturbance state for friction, and the steady-state discrete Kalman gains of the
# two measurements, blended by the estimated slider speed between a moving gain
# (observer.kalman) and a slow one (observer.schedule); the moving gain's process-noise
# weights were tuned by the MPGA:
#   tflm-codegen tune THIS.yaml -o THIS.tuned.yaml
# writes a copy with the tuned observer.kalman (comments kept; the schedule's slow weights
# are kept, and a tuned gain without a certificate with them is refused); the weights below
# are its result on the machine that tuned them (J 0.3507). The search follows the last
# digits of the BLAS build, so elsewhere it can end at other weights of about the same J
# (0.3466-0.3471 on four CPU kernels of another machine).
# The paper's own section 4 (cantilever basis, noise-free, 0.3 m offset):
# examples/paper_section4.yaml.
name: tflm
plant:
  length: 0.635             # L_b m
  density: 7850             # rho_b kg/m^3
  area: 2.83e-5             # A_b m^2
  youngs_modulus: 197e9     # E_b Pa
  second_moment: 6.3617e-11 # I_b m^4 (not in Table 1: A_b = pi*(3 mm)^2, a 6 mm round rod)
  slider_mass: 0.5          # m_b kg
  payload_mass: 0.2         # m_t kg, nominal
  guide_friction: 2.0       # v_c N s/m
  structural_damping: 0.01  # mu_s N s/m^2
  coulomb_friction: 0.0     # N, truth plant only (the scenario set varies it)
  fe_elements: 20           # truth plant mesh
model:
  modes: 2
  basis: loaded             # modes of the clamped beam with its payload
  formulation: consistent
  force_disturbance: true   # state d (N): an unknown slider force, tracked from Z
observer:
  sample_time: 0.001        # s
  points: [0.4, 0.5]        # m from the clamp
  noise:                    # sensor specs: standard deviation of one sample, m
    slider_position: 1.0e-6
    tip_deflection: 1.0e-4
  kalman:                   # process noise, tuned (tflm-codegen tune, see the top)
    force: 0.00025216741774767285                    # white force on the slider, N/sqrt(Hz)
    modes: [0.3633711695440822, 0.009300470602285692]  # white tip accel. per mode, m/s^2/sqrt(Hz)
    force_drift: 1.2701735030539834                 # random walk of d, N/s/sqrt(Hz)
  schedule:                 # a second gain for a slow slider (stick-slip, reversals, holds)
    slow:                   # its process noise: tflm-codegen tune's result on the widened
                            # set of benchmarks/stick_slip_designs.py (a reversing S-curve,
                            # 0.1 and 1 mm scans and a tap added; J 0.510)
      force: 0.006498283936654323
      modes: [0.28778095539915344, 0.004919769869301236]
      force_drift: 2.4633542839702867
    speeds: [0.01, 0.03]    # m/s: the slow gain at |dZ/dt| <= 0.01, observer.kalman's at
                            # >= 0.03, blended linearly between (a certificate: check)
scenario:
  duration: 2.0             # s
  initial_offset: 0.0       # m, plant Z(0)
  move: {distance: 0.5, velocity: 0.5, acceleration: 2.0}
  observer_start: measured  # xhat(0) = [measured Z, 0, ...], as the firmware starts
  metrics_start: 0.5        # s, errors are scored from here on
  controller:
    stiffness: 400.0        # N/m
    damping: 40.0           # N s/m
  noise:
    slider_position: 1.0e-6 # m (standard deviation)
    tip_deflection: 5.0e-5  # m
    seed: 0
tuning:
  search: kalman            # the MPGA searches observer.kalman's weights (log10)
  bounds: [1.0e-5, 1.0e+3]  # every weight, in its unit
  objective: points
  aggregate: relative       # vs the static mode-shape estimate: geometric mean x worst
  error_limit: 0.07         # soft limit of the normalized RMS error
  populations: 4
  individuals: 20
  stall_generations: 8
  max_generations: 30
  scenarios:                # the envelope: every combination of these levels
    payload_mass: [0.1, 0.4]
    youngs_modulus_scale: [0.9, 1.1]
    coulomb_friction: [0.0, 0.6]
    tip_noise: [0.0, 1.0e-4]
    moves:
      - {distance: 0.5, velocity: 0.5, acceleration: 2.0}
      - {distance: 0.5, velocity: 1.0, acceleration: 30.0}
      - {distance: 0.5, velocity: 1.0, acceleration: 100.0}
    fe_elements: 10
# Optional sections, all defaults here (every key: docs/configuration.md):
#   can:  identifiers, E2E data IDs, signal ranges and resolutions, timeouts, fault bounds
#         (the frames: docs/can.md; the DBC comes out as OUT/<name>.dbc)
#   pil:  cpu_hz and load_warning of the processor-in-the-loop profile (hil --lane pil)
