<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>irb_model</name>
  <version>0.1.0</version>
  <description>ROS-free dynamics of ABB IRB robots: the joint-6 model of thesis eq. 3.11, a richer "true plant", payload scenarios and a fixed-step RK4 integrator.</description>
  <maintainer email="maintainers@irb-dynamics.example.com">IRB dynamics maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>pinocchio</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
