"""QoS profiles: /joint_states and effort commands are reliable, depth 10, as ros2_control publishes them.

Depth 1 on a 1 kHz loop loses 5-9 % of replies on these machines (shared notes); depth 10 loses none, and a
best-effort publisher never reaches a reliable subscriber.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

CONTROL_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
