"""Fixtures: a fresh ROS_DOMAIN_ID per test, an rclpy context on it, and node processes that are always stopped."""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator

import pytest
import rclpy
from rclpy.context import Context

from irb_common.processes import NodeProcess

_domain_ids = itertools.count()


@pytest.fixture
def domain_id() -> int:
    """A ROS domain of its own for each test (ids 1-100), offset by the pid so concurrent runs differ."""
    return (os.getpid() * 7 + next(_domain_ids)) % 100 + 1


@pytest.fixture
def ros_context(domain_id: int) -> Iterator[Context]:
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture
def launch(domain_id: int, tmp_path) -> Iterator:
    """launch(executable, parameters) starts a node process on the test's domain; all are stopped afterwards."""
    started: list[NodeProcess] = []

    def start(executable: str, parameters: dict | None = None, name: str | None = None) -> NodeProcess:
        log = tmp_path / f'{name or executable}-{len(started)}.log'
        process = NodeProcess(executable, parameters, domain_id=domain_id, log_path=log)
        started.append(process)
        return process

    yield start
    for process in started:
        process.stop()
