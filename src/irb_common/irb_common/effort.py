"""The ros2_control effort forward-controller convention our controllers publish to."""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.publisher import Publisher
from std_msgs.msg import Float64MultiArray

COMMAND_TOPIC = '/effort_controller/commands'


def send_final_zero(publisher: Publisher, joints: int = 1, timeout: float = 1.0) -> None:
    """Publish a zero command and wait (bounded) until subscribers acknowledged it: the forward controller holds
    the last command forever, so a controller that stops must leave it at zero."""
    publisher.publish(Float64MultiArray(data=[0.0] * joints))
    publisher.wait_for_all_acked(Duration(seconds=timeout))
