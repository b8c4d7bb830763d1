# ABB IRB 140 (6 kg / 0.81 m): robot description, written by tools/nominal_robots.py; do not edit by
# hand: change the script and rerun it. Where every number comes from: docs/robots.md.
# Kinematics, working ranges, maximum speeds, rated payload (and the catalogue mass, see its comment):
# ABB, as quoted in notes: irb-robots.md.
# Everything else is NOMINAL (assumptions A1-A10 of the script's docstring), not ABB's: no inertial,
# friction or drive data of these robots is public; identification exists to find the real values.
name: irb140
title: ABB IRB 140 (6 kg / 0.81 m)
nominal_dynamics: true  # no inertial data is public; the dynamics below are nominal, not ABB's
catalogue_mass: 98.0  # kg, robot without controller: about 98 kg (notes: irb-robots.md)
rated_payload: 6.0  # kg, ABB (notes: irb-robots.md)
dh:  # m, standard DH, q_DH = q_ABB = ROS-I joint values (notes: irb-robots.md, checked against the ROS-I URDFs)
  d1: 0.352
  a1: 0.07
  a2: 0.36
  a3: 0.0
  d4: 0.38
  d6: 0.065
joints:  # joint_1 .. joint_6; working ranges and max speeds: ABB product specification (notes: irb-robots.md)
  - name: joint_1
    lower_deg: -180.0  # ABB working range
    upper_deg: 180.0
    velocity_deg: 200.0  # deg/s, ABB
    effort: 140.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 120.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.00011  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 4.2  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 0.802  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 5.46  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_2
    lower_deg: -90.0  # ABB working range
    upper_deg: 110.0
    velocity_deg: 200.0  # deg/s, ABB
    effort: 370.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 120.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.00025  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 11.1  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 2.12  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 14.4  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_3
    lower_deg: -230.0  # ABB working range
    upper_deg: 50.0
    velocity_deg: 260.0  # deg/s, ABB
    effort: 95.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 92.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.0001  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 2.85  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 0.419  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 3.71  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_4
    lower_deg: -200.0  # ABB working range
    upper_deg: 200.0
    velocity_deg: 360.0  # deg/s, ABB
    effort: 21.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 67.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.0001  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 0.63  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 0.0668  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 0.819  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_5
    lower_deg: -115.0  # ABB working range
    upper_deg: 115.0
    velocity_deg: 360.0  # deg/s, ABB
    effort: 21.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 67.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.0001  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 0.63  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 0.0668  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 0.819  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_6
    lower_deg: -400.0  # ABB working range
    upper_deg: 400.0
    velocity_deg: 450.0  # deg/s, ABB
    effort: 6.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 53.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.0001  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 0.18  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 0.0153  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 0.234  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  # Joint 6: thesis Table 3.2 (J = 1/ku = 1.70 kg m^2, m l = k3/ku = 4.84 kg m) cannot be SI for a
  # 6 kg-class wrist (its torque unit was the thesis robot's own); the nominal values here are SI
  # and much smaller. Table 3.2 stays the default of the one-joint thesis model
  # (config/irb140_joint6_table3_2.yaml).
links:  # nominal A1-A3 (solids: docs/robots.md; shared density 1987 kg/m^3); com in the link frame, inertia [ixx, iyy, izz, ixy, ixz, iyz] about the com, link-frame axes
  - name: link_1
    mass: 26.218  # kg
    com: [0.0276896, 0.0, -0.0580257]  # m
    inertia: [0.223301, 0.227031, 0.199958, 0.0, -0.0421251, 0.0]  # kg m^2
  - name: link_2
    mass: 14.506  # kg
    com: [0.0, 0.0, 0.18]  # m
    inertia: [0.285578, 0.289472, 0.0305493, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_3
    mass: 17.518  # kg
    com: [-0.0244952, 0.0, 0.0]  # m
    inertia: [0.0674459, 0.0999883, 0.105477, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_4
    mass: 4.681  # kg
    com: [0.23, 0.0, 0.0]  # m
    inertia: [0.00585097, 0.0380313, 0.0380313, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_5
    mass: 2.102  # kg
    com: [0.0100334, 0.0, 0.0]  # m
    inertia: [0.00285678, 0.00243363, 0.0032996, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_6
    mass: 0.077  # kg
    com: [-0.006, 0.0, 0.0]  # m
    inertia: [3.92652e-05, 2.05529e-05, 2.05529e-05, 0.0, 0.0, 0.0]  # kg m^2
base_mass: 32.898  # kg, nominal A2: catalogue_mass minus the links' masses
# motor angle = diag(gear_ratio) @ C @ q. ABB wrists do couple axes 4-6 in the drive train, but no
# public values exist, so identity is the nominal choice (docs/robots.md shows a coupled C).
transmission: identity
payloads:  # nominal A4, A10: rigid bodies at the flange, com and inertia in the link_6 frame
  - name: rated
    description: 'rated 6 kg, steel cube of side 0.091 m centred at x6 = 0.1, z6 = -0.05 m (A4: the effort limits)'
    mass: 6.0  # kg
    com: [0.1, 0.0, -0.05]  # m
    inertia: [0.00835964, 0.00835964, 0.00835964, 0.0, 0.0, 0.0]  # kg m^2
  - name: empty
    description: 'empty gripper: 0.8 kg box 0.08 x 0.09 x 0.05 m, centre 10 mm below the joint-6 axis (k3 > 0) and k4/k3 of Table 3.2 to the side'
    mass: 0.8  # kg
    com: [0.04, 1.123e-05, -0.01]  # m
    inertia: [0.000706667, 0.000593333, 0.000966667, 0.0, 0.0, 0.0]  # kg m^2
  - name: stick_centre
    description: 'gripper + 1.0 m, 0.25 kg, 25 mm stick held at its centre (x6 = 0.10 m), along z6'
    mass: 1.05  # kg
    com: [0.0542857, 8.55622e-06, -0.00761905]  # m
    inertia: [0.0215688, 0.0221412, 0.00167191, 1.28343e-07, -0.000114286, 2.13906e-08]  # kg m^2
  - name: stick_top
    description: 'gripper + the stick held 0.25 m from one end, the long end up (+z6 at q6 = 0)'
    mass: 1.05  # kg
    com: [0.0542857, 8.55622e-06, 0.0519048]  # m
    inertia: [0.034426, 0.0349983, 0.00167191, 1.28343e-07, -0.00297143, 5.56154e-07]  # kg m^2
  - name: broom
    description: 'gripper + broom held 0.30 m from the handle top, brush down: handle 1.2 m, 28 mm, 0.45 kg; head 0.25 x 0.04 x 0.15 m, 0.55 kg, centre 0.975 m below the grasp'
    mass: 1.8  # kg
    com: [0.0733333, 4.99113e-06, -0.377361]  # m
    inertia: [0.362935, 0.367212, 0.00554868, 2.99468e-07, 0.0176333, -3.30038e-06]  # kg m^2
