<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>irb_bags</name>
  <version>0.1.0</version>
  <description>Crash-safe recording (recorder_node), reading, checking and recovery of MCAP bags of robot runs, CSV import and torque-log merging (irb-bag).</description>
  <maintainer email="maintainers@irb-dynamics.example.com">IRB dynamics maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>irb_model</exec_depend>
  <exec_depend>irb_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>  <!-- torque_merge: the zero-phase filter, the FFT correlation -->
  <exec_depend>python3-yaml</exec_depend>
  <!-- pip dependencies (no rosdep keys; pinned in requirements.txt / constraints.txt): rosbags (bag writing and
       reading), mcap and mcap-ros2-support (crash recovery, independent reader in the tests). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
