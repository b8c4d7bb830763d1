"""Bags of robot runs: crash-safe recording, reading, checking, recovery, CSV import, torque-log merging.

The bag API (ROS-free) is re-exported here from its modules (docs/bags.md has the table): errors, cdr (topics,
types, CDR bytes), stamps (gaps, runs), layout (byte templates), writer (BagWriter, whole_bag), offline
(write_run_bag, write_arm_bag), mcap_scan (the independent MCAP record scan), directory (opening a bag,
read_topic), read (read_arm_run, read_joint_run), check (bag_info) and recover (recover_bag). csv_import
(irb-bag import), torque_merge (irb-bag merge-torque) and cli (irb-bag) are used as modules; recorder_node is
the one ROS node.
"""

from irb_bags.cdr import (
    COMMANDS,
    JOINT_STATES,
    MAX_STAMP_NS,
    REFERENCE,
    TOPICS,
    float64_array_cdr,
    header_stamp_ns,
    joint_state_cdr,
)
from irb_bags.check import bag_info, format_bag_info
from irb_bags.directory import latest_bag, read_topic
from irb_bags.errors import BagError
from irb_bags.offline import write_arm_bag, write_run_bag
from irb_bags.read import ArmRun, JointRun, read_arm_run, read_joint_run
from irb_bags.recover import Recovery, recover_bag
from irb_bags.stamps import Gap, GapTracker, RunSpan, stamp_gaps
from irb_bags.writer import BagWriter, whole_bag

__all__ = [
    'COMMANDS', 'JOINT_STATES', 'MAX_STAMP_NS', 'REFERENCE', 'TOPICS', 'ArmRun', 'BagError', 'BagWriter', 'Gap',
    'GapTracker', 'JointRun', 'Recovery', 'RunSpan', 'bag_info', 'float64_array_cdr', 'format_bag_info',
    'header_stamp_ns', 'joint_state_cdr', 'latest_bag', 'read_arm_run', 'read_joint_run', 'read_topic',
    'recover_bag', 'stamp_gaps', 'whole_bag', 'write_arm_bag', 'write_run_bag',
]
