# yaml-language-server: $schema=sweep.schema.json
# Fig. 2b/2d: law (17) as in Fig. 1c (exact dsigma/dt, float), T = 1 ms, d11 = 8C, C = 5, 10, 15.
# Paper, section 2: "In Fig. 2b the value d11 = 8C is kept while C is changed to be C = 5, 10 and 15";
# Fig. 2d: the Lyapunov function v = sigma^2/2, sigma and the error against time.
# Everything else (plant, load, sensors, CAN) is fig1c_eq17.yaml unchanged.
description: "Fig. 2b/2d: law (17), d11 = 8C, C = 5, 10, 15"
base: fig1c_eq17.yaml
seed: 0
mode: grid
overrides:
  # C = 5 is a slow manifold: on it the error decays as exp(-C t), time constant 0.2 s. The base's
  # 0.5 s with its late window from 0.3 s would judge the transient, not the steady state.
  duration: 2.5                # s; choice: reaching + 10/C = 2 s for C = 5, plus a 0.5 s late window
  # The base's assertions are Fig. 1c's claims for C = 100, d11 = 800. With C = 5..15 the 5 A load
  # sinusoid leaves a late error of ~0.7-2e-4 rad and the load step at 0.2 s an overshoot of up to ~2 %
  # (both reported in sweep.csv): Fig. 2 makes no accuracy claim, so these two are dropped. Smoothness
  # (control TV and HF RMS) and reaching the manifold are kept as they are in the base.
  assertions.late_error_max: null
  assertions.overshoot_max: null
parameters:
  controller.C: [5.0, 10.0, 15.0]   # 1/s (paper)
derived:
  controller.d: "8 * controller.C"  # d11 = 8C (paper)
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
  # d11 = 8C grows with C, so reaching speeds up with C too (the paper: "by its change [the slope of
  # the Lyapunov function] the transients for both systems become very close")
  reaching_time_decreasing_in: controller.C
  v_end_ratio_max: 1.0e-3      # v decays: at the end of the window below 1e-3 of its start
  v_climb_max: 1.0e-9          # v non-increasing (law 17 unsaturated: sigma(k) = (1 - T d) sigma(k-1))
