"""Excitation, recording and identification of ABB IRB joint dynamics (thesis chapter 3).

ROS-free maths: excitation, experiment, identify, rls, bags, report; nodes: excitation_node, recorder_node,
ident_node; tools: irb-excite, irb-identify, irb-bag.
"""
