# yaml-language-server: $schema=spec.schema.json
# Fig. 1a: the discontinuous law (5), u = 20 sign(sigma), sampled at T = 1 us (1 MHz law, 1 kHz host cycle),
# on the drive's firmware, sigma from encoder samples. Paper: T = 1 ms, C = 100, d11 = 800, u in [-20, 20] A,
# step x1ref = 0.01 rad at t = 0, iL = 5 A then 5 + 5 sin(25.84 t) after 0.2 s.
description: "Fig. 1a, discontinuous law (5) u = 20 sign(sigma) at T = 1 us on the firmware"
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
  law: sign
  runs_on: fixed
  T: 1.0e-6            # s (paper)
  C: 100.0             # 1/s (paper)
  F: 20.0              # A (paper)
  derivative: difference   # (e(k) - e(k-1))/T; at 1 us the held-current correction is negligible
can:
  interface: virtual
  bitrate: 1000000     # choice: 1 Mbit/s
  host_period: 1.0e-3  # choice: 1 kHz host cycle
  heartbeat_period: 0.1
metrics:
  late_start: 0.3      # s; choice: after the load sinusoid has been on for 0.1 s
  reach_band: 0.01     # rad/s; choice: 1 % of sigma(0) = C * 0.01
  hf_cutoff: 50.0      # Hz; choice: the load disturbance is at 4.1 Hz
log:
  decimation: 100      # choice: signals every 100 us (5000 samples); metrics use every tick
assertions:
  reached: true
  late_error_max: 5.0e-6       # rad: the accuracy Fig. 1c is compared with
  control_tv_per_s_min: 1.0e5  # A/s: the control switches (it is a sign law)
