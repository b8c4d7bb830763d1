"""Calling a ROS 2 service so that the answer is not lost to discovery (rclpy, no ROS graph tools needed).

A client's `wait_for_service` says that the server's request reader is matched, not that the server has matched
the client's response reader: a request sent at once can be served and its response dropped (ROS 2's known
race, seen here on a loaded machine as "/ident_node/start did not answer" after 60 s with the service
available). `call_service` therefore sends the request again every `resend_after` seconds while no answer has
come, for services where a second request does what the first did (idempotent ones: starting, stopping, reading
or setting parameters to the same values); the first answer to any of them is returned.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

Spin = Callable[[float], None]  # spin the caller's executor for about this many seconds


def wait_for_service(client: Any, spin: Spin, timeout: float) -> bool:
    """True once `client`'s service is available (False after `timeout` s), spinning meanwhile."""
    deadline = time.monotonic() + timeout
    while not client.service_is_ready():
        if time.monotonic() >= deadline:
            return False
        spin(0.05)
    return True


def call_service(client: Any, request: Any, spin: Spin, timeout: float, resend_after: float | None = 2.0) -> Any:
    """The response to `request` (None when none came within `timeout` s, the wait for the service included). With
    `resend_after` (s) the request is sent again at that interval until one is answered; None sends it once (a
    service whose second call would do more than the first)."""
    deadline = time.monotonic() + timeout
    if not wait_for_service(client, spin, timeout):
        return None
    futures = [client.call_async(request)]
    sent = time.monotonic()
    while time.monotonic() < deadline:
        answered = next((f for f in futures if f.done() and f.result() is not None), None)
        if answered is not None:
            for future in futures:
                if future is not answered and not future.done():
                    client.remove_pending_request(future)
            return answered.result()
        if resend_after is not None and time.monotonic() - sent >= resend_after:
            futures.append(client.call_async(request))
            sent = time.monotonic()
        spin(0.02)
    for future in futures:
        if not future.done():
            client.remove_pending_request(future)
    return None


class ResendingCall:
    """call_service for a node's own callbacks, which must not block: `request` is sent once the service is
    ready, sent again every `resend_after` s while unanswered (None: once), and `on_answer` is called exactly once,
    with the first response, or with None after `timeout` s (the wait for the service included). A node timer of
    `period` s drives it; the unanswered requests are withdrawn and the timer destroyed at the end."""

    def __init__(self, node: Any, client: Any, request: Any, on_answer: Callable[[Any], None], timeout: float,
                 resend_after: float | None = 2.0, period: float = 0.05,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.node, self.client, self.request, self.on_answer = node, client, request, on_answer
        self.resend_after, self.clock = resend_after, clock
        self.deadline = clock() + timeout
        self.futures: list[Any] = []
        self.sent = -float('inf')
        self.finished = False
        self.timer = node.create_timer(period, self.tick)

    def tick(self) -> None:
        """Send, resend or give up (the timer's callback)."""
        if self.finished:
            return
        now = self.clock()
        if now >= self.deadline:
            self._finish(None)
        elif not self.futures and self.client.service_is_ready() or (
                self.futures and self.resend_after is not None and now - self.sent >= self.resend_after):
            future = self.client.call_async(self.request)
            self.futures.append(future)
            self.sent = now
            future.add_done_callback(self._on_done)

    def _on_done(self, future: Any) -> None:
        if not self.finished and future.result() is not None:
            self._finish(future.result())

    def _finish(self, response: Any) -> None:
        self.finished = True
        for future in self.futures:
            if not future.done():
                self.client.remove_pending_request(future)
        self.node.destroy_timer(self.timer)
        self.on_answer(response)


def executor_spin(executor: Any) -> Spin:
    """A Spin for an executor the caller spins itself."""
    def spin(seconds: float) -> None:
        executor.spin_once(timeout_sec=seconds)
    return spin


def sleep_spin(seconds: float) -> None:
    """A Spin for a client whose node another thread spins."""
    time.sleep(seconds)
