# yaml-language-server: $schema=sweep.schema.json
# Monte-Carlo robustness of Fig. 1c's implementable law (42) on the fixed-point firmware: the law keeps
# its nominal design (G*Bi = 4 rad/s^2 per A, C = 100, d11 = 800) while the plant's true gain and the
# load current vary around the nominal. For the incremental law with a true gain r times the nominal one,
# sigma(k+1) = (2 - r(1 + T d)) sigma(k) - (1 - r) sigma(k-1): stable for 0 < r < 4/(2 + T d) = 1.43;
# the full sampled loop (plant under ZOH, the derivative estimate) gives 0.1096 < r < 1.546
# (docs/paper.md, section 8; `smctl validate`); a 10 % std puts the upper bound 4.3 std (sigma-only) to
# 5.5 std (full loop) away from the nominal, and the lower one 8.9 std.
description: "Monte-Carlo: plant gain and load around the nominal, law (42) on the firmware"
base: fig1c_eq42.yaml
seed: 2024
mode: random
samples: 24                    # choice: enough for a min/median/max spread at ~0.3 s per point
overrides:
  controller.nominal_gain: 4.0 # the law is designed for the nominal gain (default would be the true one)
parameters:
  plant.gain: {distribution: normal, mean: 4.0, std: 0.4}             # rad/s^2 per A: 10 % std (choice)
  plant.load.i0: {distribution: uniform, low: 4.0, high: 6.0}         # A: nominal 5 A +- 20 % (choice)
  plant.load.amplitude: {distribution: uniform, low: 4.0, high: 6.0}  # A: nominal 5 A +- 20 % (choice)
metrics: [late_error_max, fixed_float_max_lsb, reaching_time, overshoot, control_tv_per_s, control_hf_rms]
plots:
  histogram: [late_error_max, fixed_float_max_lsb]
assertions:
  all_ok: true                 # every point meets fig1c_eq42's own assertions (late error 2e-5 rad, 1 LSB, ...)
  max:                         # the same limits, reported with the worst point
    late_error_max: 2.0e-5     # rad (fig1c_eq42)
    fixed_float_max_lsb: 1.0   # iref LSB (fig1c_eq42)
