# yaml-language-server: $schema=spec.schema.json
# A single task: impedance control (43)-(44), first-order target (M_d = 0) as Table 2's reduced-order
# manifold: sigma = (D e + K de/dt + F) / K. The tip's reference in y is 2 cm below a floor it rests on;
# with a target stiffness D = 500 N/m the tip must settle where D (y_ref - y) balances the contact force:
# the contact force F = D * (y - y_ref) is the target impedance at work (tests/test_workspace.py checks it
# against an independent solution of the wall law (45)). Arm and contact model as fig4_compliance.yaml;
# the scenario, D and K are choices.
description: "Impedance control: the tip behaves as the target spring D against a floor"
seed: 0
duration: 2.0
plant:
  kind: arm
  links:
    - {length: 1.0, mass: 0.5}
    - {length: 1.0, mass: 1.0}
  rotor_inertia: [0.02, 0.02]
  torque_constant: [5.0, 5.0]
  gravity: 9.81
  initial_position: [1.9842914153851114, -1.5374403304503603]   # tip at (0.5, 1.34785) m
  integration_step: 2.5e-4
  walls:
    - {direction: y, side: -1, position: 1.35, stiffness: 10000.0, damping: 0.1}
sensors: {encoder_bits: 23, current_adc_bits: 12, current_adc_range: 40.0}
actuator: {current_limit: 20.0}
workspace:
  controller:
    runs_on: fixed
    T: 1.0e-3
    C: [20.0, 20.0]
    d: [100.0, 100.0]
    d_force: [100.0, 100.0]
    base: measured
  directions:
    - {mode: tracking, reference: {kind: hold, offset: 0.5}}
    - {mode: impedance, stiffness: 500.0, damping: 50.0, reference: {kind: hold, offset: 1.32785}}
  force_settle: 0.5
  assertions:
    impedance_residual_max: 0.1        # N: the tip is the target spring D at rest (1 % of the force)
    fixed_float_max_lsb: 256
can: {interface: virtual, bitrate: 1000000, host_period: 1.0e-3, heartbeat_period: 0.1}
