# reference_node parameters (ros2 run irb_control reference_node --ros-args --params-file config/reference_node.yaml).
# Thesis Table 4.2: q_d = pi/2 sin(omega t), omega in {0.1, 0.5, 1.5, 2.3} rad/s. `reference_node --help` lists all.
reference_node:
  ros__parameters:
    joint: joint_6
    trajectory: sine          # sine | point_to_point | hold
    amplitude: 1.5707963267948966   # rad
    omega: 0.1                # rad/s
    duration: 60.0            # s of trajectory, a point every point_period
    point_period: 0.01        # s
    payload: empty            # what the gripper holds: empty | stick_centre | stick_top | broom
    limits:
      enabled: true           # slow the trajectory down (time scaling) to the limits below
      velocity: 5.0           # rad/s
      acceleration: 20.0      # rad/s^2
      effort: 150.0           # N m (eq. 3.11 with model_file + payload)
      utilisation: 0.97       # fraction of the effort and grasp capacities the plan may use
    grasp:
      static_force: 10.6      # N, the axial force the grasp holds (sim_node grasp.static_force)
