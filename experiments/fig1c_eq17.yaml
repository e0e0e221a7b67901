# yaml-language-server: $schema=spec.schema.json
# Fig. 1c as in the paper: law (17), u(kT) = sat[u(kT-T) + 0.25 (d11 sigma + dsigma/dt)], with the exact
# sigma and dsigma/dt of the plant. Float only: a drive cannot measure dsigma/dt. Paper: T = 1 ms, C = 100, d11 = 800, u in [-20, 20] A,
# step x1ref = 0.01 rad at t = 0, iL = 5 A then 5 + 5 sin(25.84 t) after 0.2 s.
description: "Fig. 1c as simulated in the paper: law (17) with the exact dsigma/dt, float64"
seed: 0
duration: 0.5          # s; choice: the paper's time axis is not printed in the transcript
plant:
  kind: second_order
  gain: 4.0            # rad/s^2 per A (eq. 21)
  load: {kind: paper_fig1, i0: 5.0, amplitude: 5.0, omega: 25.84, t_switch: 0.2}
  integration_step: 1.0e-4   # s; choice: RK4 sub-step (halving it changes x1 by ~1e-7 rad, tests/test_plant.py)
sensors:
  encoder_bits: 23     # choice: 23-bit/rev direct-drive encoder, 7.49e-7 rad per count (0.01 rad = 13351 counts)
  current_adc_bits: 12 # choice: 12-bit phase-current ADC over +-40 A (19.5 mA per count)
  current_adc_range: 40.0
actuator:
  current_limit: 20.0  # A (paper)
reference: {kind: step, position: 0.01, time: 0.0}
controller:
  law: eq17
  runs_on: float       # eq17 needs the exact derivative: float only
  T: 1.0e-3            # s (paper)
  C: 100.0             # 1/s (paper)
  d: 800.0             # 1/s, d11 (paper); 0.25 = 1/B2
can:
  interface: virtual
  bitrate: 1000000     # choice: 1 Mbit/s
  host_period: 1.0e-3  # choice: 1 kHz host cycle
  heartbeat_period: 0.1
metrics:
  late_start: 0.3      # s; choice: after the load sinusoid has been on for 0.1 s
  reach_band: 0.01     # rad/s; choice: 1 % of sigma(0) = C * 0.01
  hf_cutoff: 50.0      # Hz; choice: the load disturbance is at 4.1 Hz
assertions:
  reached: true
  late_error_max: 5.0e-6       # rad: the accuracy of Fig. 1a at a 1000x longer sampling interval
  overshoot_max: 1.0           # %
  control_hf_rms_max: 1.0      # A: smooth (fig1b: ~19 A)
  control_tv_per_s_max: 200.0  # A/s: smooth
