# yaml-language-server: $schema=spec.schema.json
# Fig. 3c (second diagram): the step of fig3_step.yaml while the third joint tracks a sinusoid: the coupling
# acts as a disturbance on joint 2 and the step response barely changes (tests/test_fig3.py compares). Law (42)
# (Table 3, row 3: joint space) on one fixed-point drive per joint, sigma = 15 e + de/dt, d22 = 100.
# The paper's arm (masses, lengths, inertias, KT, encoder) is not given: every plant value below is a
# choice of a plausible three-link direct-drive arm in the vertical plane.
description: "Fig. 3, the joint-2 step while joint 3 tracks a sinusoid (coupling)"
seed: 0
duration: 1.5               # s; choice
plant:
  kind: arm
  links:                    # choice: point masses at the link ends
    - {length: 0.40, mass: 6.0}
    - {length: 0.35, mass: 2.0}
    - {length: 0.25, mass: 0.3}
  rotor_inertia: [0.6, 0.3, 0.1]       # kg m^2, choice: direct-drive rotors outweigh the light distal links
  torque_constant: [4.0, 3.0, 1.0]      # N m/A, choice
  gravity: 9.81
  initial_position: [1.5707963267948966, -1.5707963267948966, 0.0]   # rad: link 1 up, links 2-3 horizontal
  integration_step: 2.5e-4  # s; choice: RK4 sub-step
sensors:
  encoder_bits: 23          # choice: 23-bit/rev direct-drive encoders (7.49e-7 rad per count)
  current_adc_bits: 12
  current_adc_range: 40.0
actuator:
  current_limit: 20.0       # A, choice
axes:
  # base: previous (the paper: "the previous value of the controller output can be used instead"): a pure
  # integrator of the increments, so the steady-state error is zero. With base: measured the ADC's rounding
  # (19.5 mA per count) leaks that integrator and leaves sigma = -bias / (d / G): ~2 counts here.
  - controller: &hold {law: eq42, runs_on: fixed, T: 1.0e-3, C: 15.0, d: 100.0, base: previous, derivative: zoh}
    reference: {kind: hold, offset: 1.5707963267948966}
  - controller: *hold        # C = 15, d22 = 100 (paper); T = 1 ms is a choice
    reference: {kind: step, offset: -1.5707963267948966, position: 0.01, time: 0.5}
    assertions:
      reached: true
      late_error_max: 1.0e-5       # rad: 0.1 % of the step while joint 3 swings 0.6 rad (coupling torques)
      overshoot_max: 2.0           # %
      control_tv_per_s_max: 800.0  # A/s: smooth current (a sign law at 1 ms: ~17000 A/s)
  - controller: *hold
    # choice: 0.3 (1 - cos(2 pi t)) rad, starting at rest where the joint is
    reference: {kind: cosine, offset: 0.3, amplitude: -0.3, frequency: 1.0, time: 0.0}
    assertions:
      late_error_max: 2.0e-4       # rad: joint 3 tracks its swing too
can:
  interface: virtual
  bitrate: 1000000
  host_period: 1.0e-3
  heartbeat_period: 0.1
  telemetry_divider: 3      # three drives at 1 kHz: each answers every 3rd SYNC, staggered, so the
                            # heaviest cycle (SYNC, 3 setpoints, one drive's telemetry, a heartbeat) fits in 1 ms
metrics:
  late_start: 1.2           # s
  reach_band: 0.01          # rad/s
  hf_cutoff: 50.0           # Hz
