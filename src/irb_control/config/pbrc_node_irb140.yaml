# pbrc_node for the whole IRB 140 (ros2 run irb_control pbrc_node --ros-args --params-file config/pbrc_node_irb140.yaml),
# with sim_node --params-file config/sim_node_irb140.yaml. The n-joint law of irb_control/pbrc.py, one value per
# joint in the model's order (joint_1 .. joint_6); the gains measured in test_pbrc_arm.py (max |q~| 2e-4 rad on a
# smooth six-joint motion, PD + gravity 80x worse). effort_limit and velocity_limit left out: the description's.
pbrc_node:
  ros__parameters:
    robot: irb140
    model_file: ''              # '' = the description's nominal dynamics; irb-identify --out URDF = identified
    reference_topic: /reference_node/reference
    lambda1: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]   # 1/s
    lambda2: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]   # 1/s
    K: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]         # 1/s (torque gain K M_ii(0))
    adaptation: 0.0             # 1/(N m rad), Slotine-Li update off
    rho: 0.0                    # robust term off
    epsilon: 0.01
    friction_compensation: true
    payload.mass: 0.0           # kg, load data at the flange (changeable at run time)
    payload.com: [0.0, 0.0, 0.0]
    payload.inertia: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    lookahead: 0.0005           # s, half of the 1 kHz period
    state_timeout: 0.1          # s
    reference_timeout: 0.1      # s
