"""An observer node for tests, the demo and tools: records /joint_states, commands and /diagnostics."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from irb_common import topics
from irb_common.effort import COMMAND_TOPIC
from irb_common.qos import CONTROL_QOS, STREAM_QOS
from irb_common.services import call_service


@dataclass
class StateSample:
    stamp_ns: int
    received: float  # time.monotonic() at reception
    name: list[str]
    position: list[float]
    velocity: list[float]
    effort: list[float]


class Observer:
    def __init__(self, context: Context) -> None:
        self.node = rclpy.create_node('test_observer', context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        self.states: list[StateSample] = []
        self.diagnostics: list[DiagnosticStatus] = []
        self.diagnostic_stamps: list[float] = []  # wall-clock header stamps, one per status
        self.commands: list[list[float]] = []
        self.clock_ns: list[int] = []
        self.node.create_subscription(JointState, topics.JOINT_STATES, self._on_state, STREAM_QOS)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, 10)
        self.node.create_subscription(Clock, topics.CLOCK, lambda m: self.clock_ns.append(
            m.clock.sec * 1_000_000_000 + m.clock.nanosec), STREAM_QOS)
        self.node.create_subscription(Float64MultiArray, COMMAND_TOPIC,
                                      lambda m: self.commands.append(list(m.data)), CONTROL_QOS)
        self.command_pub = None  # created by the first publish(): an idle one would count as a second controller

    def _on_state(self, msg: JointState) -> None:
        self.states.append(StateSample(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                                       time.monotonic(), list(msg.name), list(msg.position),
                                       list(msg.velocity), list(msg.effort)))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.diagnostics.extend(msg.status)
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.diagnostic_stamps.extend([stamp] * len(msg.status))

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, deadline - time.monotonic())))

    def stamped_reports(self, node: str) -> list[tuple[float, dict[str, str]]]:
        """(wall-clock header stamp [s], key/values) of every diagnostics status heard from `node` (its name's
        prefix), oldest first."""
        return [(stamp, {kv.key: kv.value for kv in d.values})
                for stamp, d in zip(self.diagnostic_stamps, self.diagnostics, strict=True) if d.name.startswith(node)]

    def reports(self, node: str) -> list[dict[str, str]]:
        """The key/values of every diagnostics status heard from `node`, oldest first."""
        return [values for _, values in self.stamped_reports(node)]

    def latest_report(self, node: str, wait: float = 0.0) -> dict[str, str]:
        """The latest diagnostics key/values of `node` ({} before any); with `wait` [s], the next one to come."""
        def heard() -> int:
            return sum(d.name.startswith(node) for d in self.diagnostics)

        if wait:
            before = heard()
            self.spin_until(lambda: heard() > before, wait)
        latest = next((d for d in reversed(self.diagnostics) if d.name.startswith(node)), None)
        return {kv.key: kv.value for kv in latest.values} if latest is not None else {}

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def call(self, service_type: type, service: str, request: Any, timeout: float = 30.0,
             resend_after: float | None = 2.0) -> Any:
        """The response of `service` to `request`, or None after `timeout` s (irb_common.services.call_service:
        resent every `resend_after` s while unanswered, for idempotent services; None sends it once)."""
        client = self.node.create_client(service_type, service)
        try:
            return call_service(client, request, self.spin_for, timeout, resend_after)
        finally:
            self.node.destroy_client(client)

    def command_publisher(self, timeout: float = 10.0):
        """The command publisher, created on first use and matched with a subscriber (within `timeout`)."""
        if self.command_pub is None:
            self.command_pub = self.node.create_publisher(Float64MultiArray, COMMAND_TOPIC, CONTROL_QOS)
            self.spin_until(lambda: self.command_pub.get_subscription_count() > 0, timeout)
        return self.command_pub

    def publish(self, data: list[float]) -> None:
        self.command_publisher().publish(Float64MultiArray(data=data))

    def latest_diagnostic_values(self) -> dict[str, str]:
        return {kv.key: kv.value for kv in self.diagnostics[-1].values} if self.diagnostics else {}

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()


def real_time_drift(states: list[StateSample]) -> tuple[float, float]:
    """How far the stamps (simulated time) fell behind wall time over a run of states, unbiased by pauses, and
    the span it was measured over [s]. A state stamped s arriving at wall time r has r - s = pacing offset +
    delivery lag, lag >= 0; a pause of either process only delays arrivals (the catch-up burst arrives late), so
    the lower envelope of r - s over the first and the last second is the pacing offset there. Positive: behind.
    (Counting messages in a wall-clock window instead counts a catch-up burst into it: 1056 a second seen in CI.)"""
    arrival = np.array([s.received for s in states])
    stamp = np.array([s.stamp_ns for s in states]) * 1e-9
    early, late = stamp < stamp[0] + 1.0, stamp > stamp[-1] - 1.0
    drift = float(np.min((arrival - stamp)[late]) - np.min((arrival - stamp)[early]))
    return drift, float(np.median(stamp[late]) - np.median(stamp[early]))
