<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>irb_sim</name>
  <version>0.1.0</version>
  <description>Simulated ABB IRB 140 (joint 6) as a ROS 2 node: JointState, /clock, effort commands, real-time and lockstep timing.</description>
  <maintainer email="maintainers@irb-dynamics.example.com">IRB dynamics maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>irb_model</exec_depend>
  <exec_depend>irb_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
