# yaml-language-server: $schema=sweep.schema.json
# Fig. 2a/2c: law (17) as in Fig. 1c (exact dsigma/dt, float), T = 1 ms, C = 15, d11 = 2C, 4C, 8C.
# Paper, section 2: "In Fig. 2a the change of coefficient d11 is selected to be d11 = 2C, 4C and 8C
# respectively and C = 15 ... the reaching stage changes with the change of d11 as it was predicted";
# Fig. 2c: the Lyapunov function v = sigma^2/2, sigma and the error against time.
# Everything else (plant, load, sensors, CAN) is fig1c_eq17.yaml unchanged.
description: "Fig. 2a/2c: law (17), C = 15, d11 = 2C, 4C, 8C"
base: fig1c_eq17.yaml
seed: 0
mode: grid
overrides:
  controller.C: 15.0           # 1/s (paper)
  duration: 1.0                # s; choice: >= 10 manifold time constants 1/C after the step, plus reaching
  # The base's assertions are Fig. 1c's claims for C = 100, d11 = 800. With C = 15 and d11 down to 30
  # the 5 A load sinusoid leaves a late error of ~0.7-2e-4 rad and the load step at 0.2 s an overshoot of
  # up to ~2 % (both reported in sweep.csv): Fig. 2 makes no accuracy claim, so these two are dropped.
  # Smoothness (control TV and HF RMS) and reaching the manifold are kept as they are in the base.
  assertions.late_error_max: null
  assertions.overshoot_max: null
  # That late error is the forced response to the load sinusoid (0.7-2 % of the step, as large in the
  # second half of the late window as in the first): expected here, not a limit cycle, so the
  # sustained-oscillation check of `settled` is set above it (the saturation check stays).
  metrics.settle_oscillation: 0.05
factors:
  k: [2, 4, 8]                 # d11 = k C (paper)
derived:
  controller.d: "k * controller.C"
  # the base's windows scale with C: reach band 1 % of sigma(0) = C * 0.01 rad (as in the base),
  # late window from 10/C (ten manifold time constants) on
  metrics.reach_band: "0.01 * controller.C * reference.position"
  metrics.late_start: "10 / controller.C"
metrics: [reaching_time, v_end_ratio, v_climb, late_error_max, overshoot, control_tv_per_s, control_hf_rms]
lyapunov:
  # v is assessed while the load is the constant 5 A (t < plant.load.t_switch = 0.2 s): the load's step
  # to 5 + 5 sin(25.84 t) at 0.2 s kicks sigma by ~G * 4.5 A * T = 0.018 rad/s, and the sinusoid keeps
  # v at a floor that depends on d11 (see time.png); the Lyapunov claim is about the design, not that.
  start: 0.0
  end: 0.2
  end_fraction: 0.1            # "v at the end": the largest v over 0.18 <= t < 0.2 s
assertions:
  all_ok: true
  reaching_time_decreasing_in: controller.d   # Fig. 2a's claim: reaching speeds up with d11
  v_end_ratio_max: 1.0e-3      # v decays: at the end of the window below 1e-3 of its start
  v_climb_max: 1.0e-9          # v non-increasing (law 17 unsaturated: sigma(k) = (1 - T d) sigma(k-1))
