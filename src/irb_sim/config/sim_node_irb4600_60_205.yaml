# sim_node simulating the whole irb4600_60_205 arm (ros2 run irb_sim sim_node --ros-args --params-file config/sim_node_irb4600_60_205.yaml).
# The description (kinematics, limits, NOMINAL dynamics) is config/robots/irb4600_60_205.yaml; see docs/robots.md.
# Effort limits, working ranges (stiff, damped end stops) and speeds come from the description.
sim_node:
  ros__parameters:
    robot: irb4600_60_205
    mode: realtime            # realtime | lockstep
    rate: 1000.0              # Hz
    joints: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6]   # commanded; the others are held (50 Hz servo)
    initial_positions: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]               # rad, joint_1..joint_6
    watchdog_timeout: 0.1     # s
    payload: empty            # empty | rated | cast_part
    seed: -1
    noise:
      position_std: 0.0       # rad, per joint
      velocity_std: 0.0       # rad/s
      torque_std: 0.0         # N m
