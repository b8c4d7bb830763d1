"""One way to report a node's health on /diagnostics."""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.publisher import Publisher

from irb_common import topics

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def diagnostics_publisher(node: Node) -> Publisher:
    return node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)


def publish_status(node: Node, publisher: Publisher, name: str, hardware_id: str, level: bytes, message: str,
                   values: Mapping[str, object]) -> None:
    """Publish one DiagnosticStatus (values rendered with str()) stamped with the node's clock."""
    status = DiagnosticStatus(name=name, hardware_id=hardware_id, level=level, message=message,
                              values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    array = DiagnosticArray(status=[status])
    array.header.stamp = node.get_clock().now().to_msg()
    publisher.publish(array)
