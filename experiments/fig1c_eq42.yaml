# yaml-language-server: $schema=spec.schema.json
# Fig. 1c with the implementable law: eq. (42) with T^-1 (= eq. 20, B2 = G*Bi = 4) on the drive's
# fixed-point firmware, sigma from encoder samples. Paper: T = 1 ms, C = 100, d11 = 800, u in [-20, 20] A,
# step x1ref = 0.01 rad at t = 0, iL = 5 A then 5 + 5 sin(25.84 t) after 0.2 s.
description: "Fig. 1c, law (42) with T^-1 on the fixed-point firmware (base: measured current)"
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
  law: eq42
  runs_on: fixed
  T: 1.0e-3            # s (paper)
  C: 100.0             # 1/s (paper)
  d: 800.0             # 1/s, d11 (paper)
  base: measured       # as printed in (42)
  derivative: zoh      # choice: de/dt at the sample instant; "difference" makes this loop unstable (|z| = 1.12)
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
  late_error_max: 2.0e-5     # rad
  overshoot_max: 1.0         # %
  control_hf_rms_max: 3.0        # A: smooth next to fig1b (~14 A); what remains is encoder quantisation
                             # (7.5e-7 rad) amplified by (1 + T d)/(G T) = 450 A per rad/s
  control_tv_per_s_max: 2000.0   # A/s: fig1b switches at ~16000 A/s
  fixed_float_max_lsb: 1.0   # one LSB of the current reference (2**-16 A) with base: measured
