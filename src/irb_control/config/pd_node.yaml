# pd_node parameters (ros2 run irb_control pd_node --ros-args --params-file config/pd_node.yaml).
pd_node:
  ros__parameters:
    joint: joint_6
    kp: 100.0                 # N m/rad
    kd: 20.0                  # N m s/rad
    gravity_compensation: true
    effort_limit: 150.0       # N m
    reference:
      type: sine              # hold | sine
      amplitude: 1.5707963267948966   # rad (pi/2, thesis Table 3.8)
      omega: 3.141592653589793        # rad/s (pi)
