"""Controllers for ABB IRB joints as ROS 2 nodes."""
