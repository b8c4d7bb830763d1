"""The ros2_control effort forward-controller convention our controllers publish to.

One extension for the lockstep simulator: a command that does not answer a state (a controller's watchdog
zero, the zero at shutdown) carries a layout dimension labelled UNSOLICITED. sim_node applies it like any
command but does not take it as the answer to its pending state, so lockstep cannot fall one answer behind.
The ros2_control forward controller ignores the layout, so the marked command works there unchanged.
"""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.publisher import Publisher
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from irb_common import topics

COMMAND_TOPIC = topics.COMMAND
UNSOLICITED = 'unsolicited'


def unsolicited_zero(joints: int = 1) -> Float64MultiArray:
    """A zero command marked as answering no state."""
    message = Float64MultiArray(data=[0.0] * joints)
    message.layout.dim = [MultiArrayDimension(label=UNSOLICITED, size=joints, stride=joints)]
    return message


def is_unsolicited(message: Float64MultiArray) -> bool:
    return any(dim.label == UNSOLICITED for dim in message.layout.dim)


def send_final_zero(publisher: Publisher, joints: int = 1, timeout: float = 3.0) -> None:
    """Publish a zero command and wait (bounded) until subscribers acknowledged it: the forward controller holds
    the last command forever, so a controller that stops must leave it at zero."""
    publisher.publish(unsolicited_zero(joints))
    publisher.wait_for_all_acked(Duration(seconds=timeout))
