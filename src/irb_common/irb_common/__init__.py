"""ROS 2 plumbing shared by the IRB nodes (the maths lives in the ROS-free irb_model)."""
