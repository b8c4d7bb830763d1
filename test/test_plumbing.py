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


class _TimerNode:
    """The two node calls ResendingCall makes; `run` fires the timer on a simulated clock of `period` steps."""

    def __init__(self) -> None:
        self.now, self.callback, self.destroyed = 0.0, None, 0

    def create_timer(self, period: float, callback):
        self.period, self.callback = period, callback
        return 'timer'

    def destroy_timer(self, timer) -> None:
        self.destroyed += 1

    def run(self, client: _LossyClient, seconds: float) -> None:
        for _ in range(round(seconds / self.period)):
            self.now += self.period
            self.callback()
            client.spin(0.0)


def test_a_node_call_is_resent_until_answered_and_reports_once() -> None:
    """ResendingCall (a node's own callbacks): one lost response, resent after resend_after, the answer reported
    once; sent once and unanswered, None reported once at the timeout; the timer destroyed both times."""
    from irb_common.services import ResendingCall

    node, client, answers = _TimerNode(), _LossyClient(lose=1, answer='applied'), []
    ResendingCall(node, client, object(), answers.append, timeout=5.0, resend_after=0.5, period=0.05,
                  clock=lambda: node.now)
    node.run(client, 2.0)
    assert answers == ['applied to request 2'] and client.requests == 2
    assert client.removed == 1 and node.destroyed == 1
    node, client, answers = _TimerNode(), _LossyClient(lose=1, answer='applied'), []
    ResendingCall(node, client, object(), answers.append, timeout=1.0, resend_after=None, period=0.05,
                  clock=lambda: node.now)
    node.run(client, 2.0)
    assert answers == [None] and client.requests == 1 and client.removed == 1 and node.destroyed == 1
