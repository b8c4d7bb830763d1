# sim_node parameters (ros2 run irb_sim sim_node --ros-args --params-file config/sim_node.yaml).
# `sim_node --help` lists every parameter with its unit and range. Model k1..ku default to model_file
# ('' = thesis Table 3.2, config/irb140_joint6_table3_2.yaml).
sim_node:
  ros__parameters:
    mode: realtime            # realtime | lockstep
    rate: 1000.0              # Hz, [1, 10000]
    joints: [joint_6]         # command element order
    effort_limit: 150.0       # N m
    watchdog_timeout: 0.1     # s
    hold_positions: [0.0, 0.0, 0.0, 0.0, 0.0]   # rad, joint_1..joint_5
    payload: empty            # empty | stick_centre | stick_top | broom
    seed: -1                  # -1 = a fresh cable tube and noise every run
    cable:
      enabled: false
    stribeck:
      static_level: 0.0       # rad/s^2, 0 = off
    noise:
      position_std: 0.0       # rad
      velocity_std: 0.0       # rad/s
      position_resolution: 0.0
      velocity_resolution: 0.0
      torque_std: 0.0         # N m
