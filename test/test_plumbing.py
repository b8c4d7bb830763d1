"""Unit tests of the ROS-free checks the nodes rely on: parameter specs, -p formatting (commands: test_hardware)."""

from __future__ import annotations

import math

from irb_common.parameters import ParamSpec, format_help
from irb_common.processes import ros_argument


def test_param_spec_checks() -> None:
    rate = ParamSpec('rate', 1000.0, 'rate', 'Hz', 1.0, 10000.0)
    assert rate.check(1.0) is None and rate.check(10000.0) is None
    assert 'outside' in rate.check(0.5) and 'finite' in rate.check(math.nan)
    mode = ParamSpec('mode', 'a', 'mode', choices=('a', 'b'))
    assert mode.check('b') is None and 'not one of' in mode.check('c')
    hold = ParamSpec('hold', [0.0] * 5, 'hold', 'rad', -1.0, 1.0, length=5)
    assert hold.check([0.5] * 5) is None
    assert 'needs 5' in hold.check([0.0] * 4) and 'outside' in hold.check([0.0] * 4 + [2.0])
    text = format_help('irb_sim', 'sim_node', 'Summary.', [rate, mode, hold])
    assert 'ros2 run irb_sim sim_node' in text and '[1, 10000]' in text and 'a | b' in text


def test_ros_argument_formatting() -> None:
    assert ros_argument(True) == 'true'
    assert ros_argument(0.1) == '0.1'
    assert ros_argument(['joint_6']) == '[joint_6]'
    assert ros_argument([0.0, 1.5]) == '[0.0,1.5]'
    assert ros_argument('') == "''"


class _LossyClient:
    """A service client whose first `lose` requests are served but their responses never arrive (ROS 2's
    discovery race): rclpy's own Future, resolved by `spin` as an executor would."""

    def __init__(self, lose: int, answer: str) -> None:
        from rclpy.task import Future

        self.Future, self.lose, self.answer = Future, lose, answer
        self.requests, self.pending, self.removed = 0, [], 0

    def service_is_ready(self) -> bool:
        return True

    def call_async(self, request):
        future = self.Future()
        self.requests += 1
        if self.requests > self.lose:
            self.pending.append(future)
        return future

    def remove_pending_request(self, future) -> None:
        self.removed += 1

    def spin(self, seconds: float) -> None:
        while self.pending:
            self.pending.pop().set_result(f'{self.answer} to request {self.requests}')


def test_an_unanswered_idempotent_request_is_sent_again() -> None:
    """The first response lost: sent again after resend_after, the second answered; sent once (not idempotent),
    no answer within the timeout is None, and the unanswered request is withdrawn."""
    from irb_common.services import call_service

    client = _LossyClient(lose=1, answer='started')
    assert call_service(client, object(), client.spin, timeout=5.0, resend_after=0.05) == 'started to request 2'
    assert client.requests == 2 and client.removed == 1
    once = _LossyClient(lose=1, answer='estimated')
    assert call_service(once, object(), once.spin, timeout=0.3, resend_after=None) is None
    assert once.requests == 1 and once.removed == 1
