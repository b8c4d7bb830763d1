<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>irb_common</name>
  <version>0.1.0</version>
  <description>ROS 2 plumbing shared by the IRB nodes: parameters with ranges and --help, QoS profiles, the spin loop with clean shutdown, diagnostics, and a process launcher for tests, demo and benchmarks.</description>
  <maintainer email="maintainers@irb-dynamics.example.com">IRB dynamics maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
