# ABB IRB 4600-60/2.05 (60 kg / 2.05 m): robot description, written by tools/nominal_robots.py; do not edit by
# hand: change the script and rerun it. Where every number comes from: docs/robots.md.
# Kinematics, working ranges, maximum speeds, rated payload (and the catalogue mass, see its comment):
# ABB, as quoted in notes: irb-robots.md.
# Everything else is NOMINAL (assumptions A1-A10 of the script's docstring), not ABB's: no inertial,
# friction or drive data of these robots is public; identification exists to find the real values.
name: irb4600_60_205
title: ABB IRB 4600-60/2.05 (60 kg / 2.05 m)
nominal_dynamics: true  # no inertial data is public; the dynamics below are nominal, not ABB's
catalogue_mass: 425.0  # kg, robot without controller: the notes found no authoritative figure (412-435 kg by variant); 425 kg chosen (notes: irb-robots.md)
rated_payload: 60.0  # kg, ABB (notes: irb-robots.md)
dh:  # m, standard DH, q_DH = q_ABB = ROS-I joint values (notes: irb-robots.md, checked against the ROS-I URDFs)
  d1: 0.495
  a1: 0.175
  a2: 0.9
  a3: 0.175
  d4: 0.96
  d6: 0.135
joints:  # joint_1 .. joint_6; working ranges and max speeds: ABB product specification (notes: irb-robots.md)
  - name: joint_1
    lower_deg: -180.0  # ABB working range
    upper_deg: 180.0
    velocity_deg: 175.0  # deg/s, ABB
    effort: 4900.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 137.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.0017  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 147.0  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 32.1  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 191.0  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_2
    lower_deg: -90.0  # ABB working range
    upper_deg: 150.0
    velocity_deg: 175.0  # deg/s, ABB
    effort: 5900.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 137.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.002  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 177.0  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 38.6  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 230.0  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_3
    lower_deg: -180.0  # ABB working range
    upper_deg: 75.0
    velocity_deg: 175.0  # deg/s, ABB
    effort: 2200.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 137.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.00092  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 66.0  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 14.4  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 85.8  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_4
    lower_deg: -400.0  # ABB working range
    upper_deg: 400.0
    velocity_deg: 250.0  # deg/s, ABB
    effort: 420.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 96.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.00033  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 12.6  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 1.93  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 16.4  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_5
    lower_deg: -125.0  # ABB working range
    upper_deg: 120.0
    velocity_deg: 250.0  # deg/s, ABB
    effort: 420.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 96.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.00033  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 12.6  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 1.93  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 16.4  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
  - name: joint_6
    lower_deg: -400.0  # ABB working range
    upper_deg: 400.0
    velocity_deg: 360.0  # deg/s, ABB
    effort: 120.0  # N m, nominal A5 (2 x worst static torque, or full speed in 0.4 s; rated load)
    gear_ratio: 67.0  # nominal A6 (motor at 4000 rpm at max joint speed)
    rotor_inertia: 0.00016  # kg m^2 at the motor shaft, nominal A7 (servo-motor size rule)
    coulomb: 3.6  # N m, joint side, nominal A8 (3 % of effort)
    viscous: 0.382  # N m s/rad, joint side, nominal A8 (2 % of effort at max speed)
    stribeck_static: 4.68  # N m, nominal A8 (1.3 x Coulomb)
    stribeck_velocity: 0.02  # rad/s, nominal A8
links:  # nominal A1-A3 (solids: docs/robots.md; shared density 2014 kg/m^3); com in the link frame, inertia [ixx, iyy, izz, ixy, ixz, iyz] about the com, link-frame axes
  - name: link_1
    mass: 130.277  # kg
    com: [0.0679066, 0.0, -0.0963841]  # m
    inertia: [3.09792, 3.70274, 3.41595, 0.0, -0.85268, 0.0]  # kg m^2
  - name: link_2
    mass: 62.173  # kg
    com: [0.0, 0.0, 0.45]  # m
    inertia: [6.34223, 6.39114, 0.266768, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_3
    mass: 74.123  # kg
    com: [-0.0382355, 0.0, 0.121658]  # m
    inertia: [1.4175, 1.70037, 0.954369, 0.0, 0.151178, 0.0]  # kg m^2
  - name: link_4
    mass: 34.218  # kg
    com: [0.5375, 0.0, 0.0]  # m
    inertia: [0.109499, 2.09082, 2.09082, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_5
    mass: 9.19  # kg
    com: [0.0265085, 0.0, 0.0]  # m
    inertia: [0.0295283, 0.0329517, 0.0411832, 0.0, 0.0, 0.0]  # kg m^2
  - name: link_6
    mass: 0.494  # kg
    com: [-0.01, 0.0, 0.0]  # m
    inertia: [0.00096548, 0.000499217, 0.000499217, 0.0, 0.0, 0.0]  # kg m^2
base_mass: 114.525  # kg, nominal A2: catalogue_mass minus the links' masses
# motor angle = diag(gear_ratio) @ C @ q. ABB wrists do couple axes 4-6 in the drive train, but no
# public values exist, so identity is the nominal choice (docs/robots.md shows a coupled C).
transmission: identity
payloads:  # nominal A4, A10: rigid bodies at the flange, com and inertia in the link_6 frame
  - name: rated
    description: 'rated 60 kg, steel cube of side 0.197 m centred at x6 = 0.2, z6 = -0.1 m (A4: the effort limits)'
    mass: 60.0  # kg
    com: [0.2, 0.0, -0.1]  # m
    inertia: [0.38802, 0.38802, 0.38802, 0.0, 0.0, 0.0]  # kg m^2
  - name: cast_part
    description: '50 kg cast-iron part: solid box 0.25 (along x6) x 0.32 x 0.0868 m at 7200 kg/m^3, its face 0.05 m from the flange (the gripper not included)'
    mass: 50.0  # kg
    com: [0.175, 0.0, 0.0]  # m
    inertia: [0.458063, 0.291813, 0.687083, 0.0, 0.0, 0.0]  # kg m^2
