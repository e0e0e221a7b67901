# yaml-language-server: $schema=spec.schema.json
# A single task: force control (46)-(47) against a static floor with the work-space controller, the other
# direction tracking. Shows that the force reference is achieved. The arm and contact model are those of
# fig4_compliance.yaml (paper values); the scenario is a choice: the tip starts resting on the floor
# (penetration 2.15 mm, ~1 N) at x = 0.5 m, and is asked for 10 N.
description: "Force control (47) against a floor: the force reference is achieved"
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
    contact_damping: 0.1
    base: measured
  directions:
    - {mode: tracking, reference: {kind: hold, offset: 0.5}}
    - {mode: force, wall: -1, force: 10.0}
  force_settle: 0.5
  assertions:
    force_error_settled_max: 0.2       # N: the force reference is achieved (2 %)
    fixed_float_max_lsb: 256
can: {interface: virtual, bitrate: 1000000, host_period: 1.0e-3, heartbeat_period: 0.1}
