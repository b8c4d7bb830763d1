# ABB IRB 1600-6/1.2 (6 kg / 1.2 m): robot description, written by tools/nominal_robots.py; do not edit by
# hand: change the script and rerun it. Where every number comes from: docs/robots.md.
# Kinematics, working ranges, maximum speeds, rated payload (and the catalogue mass, see its comment):
# ABB, as quoted in notes: irb-robots.md.
# Everything else is NOMINAL (assumptions A1-A10 of the script's docstring), not ABB's: no inertial,
# friction or drive data of these robots is public; identification exists to find the real values.
name: irb1600_6_12
title: ABB IRB 1600-6/1.2 (6 kg / 1.2 m)
nominal_dynamics: true  # no inertial data is public; the dynamics below are nominal, not ABB's
catalogue_mass: 250.0  # kg, robot without controller: ABB gives about 250 kg (notes: irb-robots.md)
rated_payload: 6.0  # kg, ABB (notes: irb-robots.md)
dh:  # m, standard DH, q_DH = q_ABB = ROS-I joint values (notes: irb-robots.md, checked against the ROS-I URDFs)
  d1: 0.4865
  a1: 0.15
  a2: 0.475
  a3: 0.0
  d4: 0.6
  d6: 0.065
joints:  # joint_1 .. joint_6; working ranges and max speeds: ABB product specification (notes: irb-robots.md)
  - name: joint_1
    lower_deg: -180.0  # ABB working range
    upper_deg: 180.0
    velocity_deg: 150.0  # deg/s, ABB
    effort: 420.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 160.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.00022  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 12.6  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 3.21  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 16.4  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_2
    lower_deg: -63.0  # ABB working range
    upper_deg: 110.0
    velocity_deg: 160.0  # deg/s, ABB
    effort: 1100.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 150.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.00049  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 33.0  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 7.88  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 42.9  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_3
    lower_deg: -235.0  # ABB working range
    upper_deg: 55.0
    velocity_deg: 170.0  # deg/s, ABB
    effort: 230.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 141.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.00015  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 6.9  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 1.55  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 8.97  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_4
    lower_deg: -200.0  # ABB working range
    upper_deg: 200.0
    velocity_deg: 320.0  # deg/s, ABB
    effort: 28.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 75.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.0001  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 0.84  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 0.1  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 1.09  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_5
    lower_deg: -115.0  # ABB working range
    upper_deg: 115.0
    velocity_deg: 400.0  # deg/s, ABB
    effort: 28.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 60.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.0001  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 0.84  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 0.0802  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 1.09  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_6
    lower_deg: -400.0  # ABB working range
    upper_deg: 400.0
    velocity_deg: 460.0  # deg/s, ABB
    effort: 8.9  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 52.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.0001  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 0.267  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 0.0222  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 0.347  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
links:  # nominal A1-A3 (solids: docs/robots.md; shared density 1965 kg/m^3); com in the link frame, inertia [ixx, iyy, izz, ixy, ixz, iyz] about the com, link-frame axes
  - name: link_1
    mass: 62.133  # kg
    com: [0.0665133, 0.0, -0.074164]  # m
    inertia: [0.978537, 1.20211, 1.02839, 0.0, -0.306495, 0.0]  # kg m^2
  - name: link_2
    mass: 32.217  # kg
    com: [0.0, 0.0, 0.2375]  # m
    inertia: [1.10803, 1.13327, 0.11598, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_3
    mass: 46.819  # kg
    com: [-0.0401171, 0.0, 0.0]  # m
    inertia: [0.342642, 0.55135, 0.583164, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_4
    mass: 14.819  # kg
    com: [0.355, 0.0, 0.0]  # m
    inertia: [0.0363056, 0.314648, 0.314648, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_5
    mass: 4.657  # kg
    com: [0.0084682, 0.0, 0.0]  # m
    inertia: [0.0118299, 0.00849183, 0.0122873, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_6
    mass: 0.148  # kg
    com: [-0.0075, 0.0, 0.0]  # m
    inertia: [0.000118499, 6.20271e-05, 6.20271e-05, 0.0, 0.0, 0.0]  # kg m^2
base_mass: 89.207  # kg, nominal A2: catalogue_mass minus the links' masses
# motor angle = diag(gear_ratio) @ C @ q. ABB wrists do couple axes 4-6 in the drive train, but no
# public values exist, so identity is the nominal choice (docs/robots.md shows a coupled C).
transmission: identity
# ROS-I places joint_1 at the base origin and joint_4, joint_5 d4/2 apart (abb_irb1600_support);
# the URDF uses these origins, and irb_model.urdf shifts the com of link_1..link_6 (given above
# in the frames of the docs/arm.md rule) so that the bodies stay where they are.
joint_origins:  # m, joint_1..joint_6 in the parent link frame
  - [0.0, 0.0, 0.0]
  - [0.15, 0.0, 0.4865]
  - [0.0, 0.0, 0.475]
  - [0.3, 0.0, 0.0]
  - [0.3, 0.0, 0.0]
  - [0.065, 0.0, 0.0]
payloads:  # nominal A4, A10: rigid bodies at the flange, com and inertia in the link_6 frame
  - name: rated
    description: 'rated 6 kg, steel cube of side 0.091 m centred at x6 = 0.15, z6 = -0.075 m (A4: the effort limits)'
    mass: 6.0  # kg
    com: [0.15, 0.0, -0.075]  # m
    inertia: [0.00835964, 0.00835964, 0.00835964, 0.0, 0.0, 0.0]  # kg m^2
  - name: gripper_part
    description: '2 kg gripper, box 0.1 x 0.14 x 0.09 m from the flange, holding a 4 kg steel block 0.08 x 0.1 x 0.064 m on the tool axis'
    mass: 6.0  # kg
    com: [0.11, 0.0, 0.0]  # m
    inertia: [0.00931533, 0.0173153, 0.0212, 0.0, 0.0, 0.0]  # kg m^2
