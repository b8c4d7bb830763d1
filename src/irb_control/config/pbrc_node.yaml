# pbrc_node parameters (ros2 run irb_control pbrc_node --ros-args --params-file config/pbrc_node.yaml).
# The thesis's joint 6 (robot ''): one value per controlled joint, so lists of one. Thesis gains (chapter 4):
# lambda1 = 2, lambda2 = 1, K = 2. theta_hat k1..ku from model_file (the YAML irb-identify --out writes).
pbrc_node:
  ros__parameters:
    joint: joint_6
    reference_topic: /reference_node/reference
    lambda1: [2.0]            # 1/s
    lambda2: [1.0]            # 1/s
    K: [2.0]                  # 1/s (torque gain K/ku)
    rho: 0.0                  # robust term off
    epsilon: 0.01
    friction_compensation: true
    effort_limit: [150.0]     # N m
    velocity_limit: [6.0]     # rad/s
    lookahead: 0.0005         # s, half of the 1 kHz period
    state_timeout: 0.1        # s
    reference_timeout: 0.1    # s
