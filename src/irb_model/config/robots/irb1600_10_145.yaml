# ABB IRB 1600-10/1.45 (10 kg / 1.45 m): robot description, written by tools/nominal_robots.py; do not edit by
# hand: change the script and rerun it. Where every number comes from: docs/robots.md.
# Kinematics, working ranges, maximum speeds, rated payload (and the catalogue mass, see its comment):
# ABB, as quoted in notes: irb-robots.md.
# Everything else is NOMINAL (assumptions A1-A10 of the script's docstring), not ABB's: no inertial,
# friction or drive data of these robots is public; identification exists to find the real values.
name: irb1600_10_145
title: ABB IRB 1600-10/1.45 (10 kg / 1.45 m)
nominal_dynamics: true  # no inertial data is public; the dynamics below are nominal, not ABB's
catalogue_mass: 250.0  # kg, robot without controller: ABB gives about 250 kg (notes: irb-robots.md)
rated_payload: 10.0  # kg, ABB (notes: irb-robots.md)
dh:  # m, standard DH, q_DH = q_ABB = ROS-I joint values (notes: irb-robots.md, checked against the ROS-I URDFs)
  d1: 0.4865
  a1: 0.15
  a2: 0.7
  a3: 0.0
  d4: 0.6
  d6: 0.065
joints:  # joint_1 .. joint_6; working ranges and max speeds: ABB product specification (notes: irb-robots.md)
  - name: joint_1
    lower_deg: -180.0  # ABB working range
    upper_deg: 180.0
    velocity_deg: 180.0  # deg/s, ABB
    effort: 880.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 133.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.00045  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 26.4  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 5.6  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 34.3  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_2
    lower_deg: -90.0  # ABB working range
    upper_deg: 120.0
    velocity_deg: 180.0  # deg/s, ABB
    effort: 1600.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 133.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.00073  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 48.0  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 10.2  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 62.4  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_3
    lower_deg: -245.0  # ABB working range
    upper_deg: 65.0
    velocity_deg: 185.0  # deg/s, ABB
    effort: 290.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 130.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.00019  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 8.7  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 1.8  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 11.3  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_4
    lower_deg: -200.0  # ABB working range
    upper_deg: 200.0
    velocity_deg: 385.0  # deg/s, ABB
    effort: 46.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 62.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.0001  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 1.38  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 0.137  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 1.79  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_5
    lower_deg: -115.0  # ABB working range
    upper_deg: 115.0
    velocity_deg: 400.0  # deg/s, ABB
    effort: 46.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 60.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.0001  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 1.38  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 0.132  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 1.79  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_6
    lower_deg: -400.0  # ABB working range
    upper_deg: 400.0
    velocity_deg: 460.0  # deg/s, ABB
    effort: 15.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 52.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.0001  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 0.45  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 0.0374  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 0.585  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
links:  # nominal A1-A3 (solids: docs/robots.md; shared density 1891 kg/m^3); com in the link frame, inertia [ixx, iyy, izz, ixy, ixz, iyz] about the com, link-frame axes
  - name: link_1
    mass: 59.796  # kg
    com: [0.0665133, 0.0, -0.074164]  # m
    inertia: [0.941739, 1.1569, 0.989715, 0.0, -0.29497, 0.0]  # kg m^2
  - name: link_2
    mass: 40.407  # kg
    com: [0.0, 0.0, 0.35]  # m
    inertia: [2.63822, 2.67191, 0.147501, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_3
    mass: 45.059  # kg
    com: [-0.0401171, 0.0, 0.0]  # m
    inertia: [0.329757, 0.530616, 0.561233, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_4
    mass: 14.261  # kg
    com: [0.355, 0.0, 0.0]  # m
    inertia: [0.0349403, 0.302816, 0.302816, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_5
    mass: 4.482  # kg
    com: [0.0084682, 0.0, 0.0]  # m
    inertia: [0.0113851, 0.00817249, 0.0118252, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_6
    mass: 0.143  # kg
    com: [-0.0075, 0.0, 0.0]  # m
    inertia: [0.000114043, 5.96945e-05, 5.96945e-05, 0.0, 0.0, 0.0]  # kg m^2
base_mass: 85.852  # kg, nominal A2: catalogue_mass minus the links' masses
# motor angle = diag(gear_ratio) @ C @ q. ABB wrists do couple axes 4-6 in the drive train, but no
# public values exist, so identity is the nominal choice (docs/robots.md shows a coupled C).
transmission: identity
# ROS-I places joint_1 at the base origin and joint_4, joint_5 d4/2 apart (abb_irb1600_support);
# the URDF uses these origins, and irb_model.urdf shifts the com of link_1..link_6 (given above
# in the frames of the docs/arm.md rule) so that the bodies stay where they are.
joint_origins:  # m, joint_1..joint_6 in the parent link frame
  - [0.0, 0.0, 0.0]
  - [0.15, 0.0, 0.4865]
  - [0.0, 0.0, 0.7]
  - [0.3, 0.0, 0.0]
  - [0.3, 0.0, 0.0]
  - [0.065, 0.0, 0.0]
payloads:  # nominal A4, A10: rigid bodies at the flange, com and inertia in the link_6 frame
  - name: rated
    description: 'rated 10 kg, steel cube of side 0.108 m centred at x6 = 0.15, z6 = -0.075 m (A4: the effort limits)'
    mass: 10.0  # kg
    com: [0.15, 0.0, -0.075]  # m
    inertia: [0.0195855, 0.0195855, 0.0195855, 0.0, 0.0, 0.0]  # kg m^2
  - name: gripper_part
    description: '3 kg gripper, box 0.12 x 0.16 x 0.1 m from the flange, holding a 7 kg steel block 0.1 x 0.12 x 0.075 m on the tool axis'
    mass: 10.0  # kg
    com: [0.137, 0.0, 0.0]  # m
    inertia: [0.0205813, 0.0406246, 0.0496433, 0.0, 0.0, 0.0]  # kg m^2
