"""QoS profiles: /joint_states and effort commands are reliable, depth 10, as ros2_control publishes them.

Depth 1 on a 1 kHz loop loses 5-9 % of replies on these machines (shared notes); depth 10 loses none, and a
best-effort publisher never reaches a reliable subscriber.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

CONTROL_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)

# Publishers of 1 kHz streams keep more history: a reliable KEEP_LAST writer drops samples a slow reader has not
# acknowledged once `depth` newer ones exist: 1000 samples ride out a 1 s pause of a reader at 1 kHz (these VMs
# pause processes for 50-150 ms now and then); with depth 10 a recorder pausing for 10 ms would lose data.
STREAM_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)

# References are latched (transient local): a controller that subscribes after a whole trajectory was published
# still receives it. Volatile subscribers (recorders) are compatible; a transient-local subscriber needs this.
REFERENCE_QOS = QoSProfile(depth=200, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
