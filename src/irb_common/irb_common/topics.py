"""The topic names of the suite, in one place (ROS-free: importable by offline tools and bag code).

Each node's page in docs/ lists the topics it uses; ros2_control's names are kept where a ros2_control user
expects them (the forward command controller's /effort_controller/commands, /joint_states, /robot_description).
"""

from __future__ import annotations

__all__ = ['CLOCK', 'COMMAND', 'DIAGNOSTICS', 'EXCITATION_REFERENCE', 'JOINT_STATES', 'REFERENCE', 'ROBOT_COMMAND',
           'ROBOT_DESCRIPTION', 'TF', 'TF_STATIC']

JOINT_STATES = '/joint_states'  # sensor_msgs/JointState: the simulator's or the driver's measured state
COMMAND = '/effort_controller/commands'  # std_msgs/Float64MultiArray: joint torques [N m] in the order of `joints`
REFERENCE = '/reference_node/reference'  # trajectory_msgs/JointTrajectory: reference_node's output
EXCITATION_REFERENCE = '/excitation/reference'  # trajectory_msgs/JointTrajectory: excitation_node's output
ROBOT_COMMAND = '/robot_joint_command'  # sensor_msgs/JointState: a position/velocity set-point for the EGM driver
ROBOT_DESCRIPTION = '/robot_description'  # std_msgs/String (latched): the simulated arm's URDF
CLOCK = '/clock'  # rosgraph_msgs/Clock: simulated time
DIAGNOSTICS = '/diagnostics'  # diagnostic_msgs/DiagnosticArray
TF = '/tf'  # tf2_msgs/TFMessage: link poses
TF_STATIC = '/tf_static'  # tf2_msgs/TFMessage (latched)
