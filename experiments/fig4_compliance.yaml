# yaml-language-server: $schema=spec.schema.json
# Fig. 4: compliance control of a 2-DOF arm in the vertical plane with one law, eq. (48): tracking in free
# space, force control on contact in x, then in y, then both, a mass change at 3 s. Parameters from the
# paper: m1 = 0.5 kg, m2 = 1 kg -> 4 kg at 3 s, l1 = l2 = 1 m, Hx = 5000, Hy = 10000 (controller designed
# with H = 10000; for (45) the nominal force gain H1 = H k dz^1.5 ~ k F_ref does not depend on H),
# k = 0.1, T = 1 ms, Ci = 20, dii = 100, xa = 0.4 + 0.1 t, ya = 1.35 then 0.9 at 2 s, constant force
# references. Every other value is a choice (the paper does not give it) and says so.
description: "Fig. 4, compliance control (48) of a 2-DOF arm: tracking, force control on contact, mass change"
seed: 0
duration: 6.0
plant:
  kind: arm
  links:
    - {length: 1.0, mass: 0.5}   # paper
    - {length: 1.0, mass: 1.0}   # paper (4 kg from 3 s, below)
  rotor_inertia: [0.02, 0.02]    # kg m^2, choice
  torque_constant: [5.0, 5.0]    # N m/A, choice: 20 A gives 100 N m, enough to hold 4 kg at 1 m
  gravity: 9.81
  initial_position: [2.0794931686378844, -1.2661036727794988]   # choice: tip at (0.2, 1.6) m, elbow right
  integration_step: 1.0e-3   # s; choice: one RK4 step per control tick; against 1.25e-4 the tip moves < 1e-4 m
                             # and the contact force < 0.01 N differently, as with 2.5e-4 (tests/test_workspace.py)
  mass_changes:
    - {time: 3.0, link: 1, mass: 4.0}   # paper
  walls:
    # choice: the x-wall is to the right of the tip and recedes (the tip pushes +x: inward sign +1)
    - {direction: x, side: 1, position: 0.4, rate: 0.1, stiffness: 5000.0, damping: 0.1}
    # choice: the y-obstacle is a floor under the tip (pushes -y: inward sign -1); it drops at 2 s
    - {direction: y, side: -1, position: 1.35, steps: [[2.0, 0.9]], stiffness: 10000.0, damping: 0.1}
# the tip's force sensor is 16 bits over +-32 N (2**-10 N, firmware_model/registers.py): the force law's gain
# (1 + T d)/(T H1) turns each LSB into an acceleration step, so a coarser sensor (2**-7 N was tried) makes
# the currents chatter by several amperes under force control
sensors:
  encoder_bits: 23
  current_adc_bits: 12
  current_adc_range: 40.0
actuator:
  current_limit: 20.0
workspace:
  controller:
    runs_on: fixed
    T: 1.0e-3                  # paper
    C: [20.0, 20.0]            # paper
    d: [100.0, 100.0]          # paper
    # choice: 30 1/s for the force manifold, not the paper's 100: with 100 the mass step to 4 kg drops the
    # true force-loop gain to ~0.3 of nominal, below the stable ratio of the increments, and the joint
    # currents oscillate at ~80 Hz, joint 2 up to its limit (docs/paper.md, section 10.6; control_tv_settled ~1500-2600 A/s)
    d_force: [30.0, 30.0]
    contact_damping: 0.1       # paper's k: nominal H1 = 0.1 * 10 N = 1 N per m/s^2
    base: measured
    nominal_masses: [0.5, 1.0] # the nominal model keeps m2 = 1 kg through the mass change (as the paper)
  directions:
    # choice: the references run into both walls at 0.3 m/s, so that tracking ends on contact
    - {mode: compliance, wall: 1, force: 10.0, reference: {kind: ramp, offset: 0.2, position: 1.0, rate: 0.3}}
    - {mode: compliance, wall: -1, force: 10.0, reference: {kind: ramp, offset: 1.6, position: -0.8, rate: 0.3}}
  force_settle: 0.3            # s
  assertions:
    force_overshoot_max: 1.0           # %: no overshoot in force at the contact onsets
    force_error_settled_max: 0.5       # N (5 %) once settled (force_settle after a contact or a scheduled event)
    wall_step_force_dev_max: 2.0       # N (20 %): the floor's drop at 2 s frees y; x, still pressed, is disturbed briefly
    mass_change_force_dev_max: 0.5     # N: small effect of the mass change
    position_overshoot_max: 1.0e-3     # m: no overshoot in position while tracking
    branch_episodes_max: 5             # transitions: start, contacts and the floor's drop, nothing more
    control_tv_settled_max: 500.0      # A/s: smooth, chattering-free currents under force control
    fixed_float_max_lsb: 256           # iref LSB (3.9 mA): Q32 m kinematics and Q16 accelerations vs float64
can:
  interface: virtual
  bitrate: 1000000
  host_period: 1.0e-3
  heartbeat_period: 0.1
log:
  decimation: 1
