<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>irb_driver</name>
  <version>0.1.0</version>
  <description>ABB IRB robot controllers over EGM (Externally Guided Motion, UDP + protobuf): egm_driver_node publishes joint states and sends position and speed references, safe by construction; irb-fake-egm stands in for a controller.</description>
  <maintainer email="maintainers@irb-dynamics.example.com">IRB dynamics maintainers</maintainer>
  <license>Apache-2.0</license>
  <license>BSD-3-Clause</license>

  <exec_depend>irb_model</exec_depend>
  <exec_depend>irb_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-protobuf</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
