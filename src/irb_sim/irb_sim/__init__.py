"""Simulated ABB IRB robots as ROS 2 nodes."""
