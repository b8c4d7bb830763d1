"""Reading another node's parameters from inside a callback: a client node spun by a thread of its own.

A service callback on the node's executor cannot wait for a reply that the same executor must deliver (and this
rclpy's EventsExecutor takes no coroutine callbacks), so the get_parameters client lives on a small node with
its own executor in a daemon thread; `read` blocks the caller at most `timeout` seconds.
"""

from __future__ import annotations

import threading

import rclpy
from rcl_interfaces.msg import ParameterValue
from rcl_interfaces.srv import GetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from irb_common.services import call_service, sleep_spin


class RemoteParameters:
    """get_parameters of other nodes, callable from any callback or thread."""

    def __init__(self, name: str, context: Context | None = None) -> None:
        self._name = name
        self._context = context or rclpy.get_default_context()
        self._clients: dict[str, object] = {}
        self._lock = threading.Lock()
        self._running = False
        self._node = None  # created by the first read: a node that never reads starts no thread

    def _start(self) -> None:
        self._node = rclpy.create_node(self._name, context=self._context, start_parameter_services=False)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, name=f'{self._name}-spin', daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._running and self._context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - shutdown races end the thread, never the process
                return

    def read(self, target: str, names: list[str], timeout: float = 5.0) -> list[ParameterValue] | None:
        """The values of `names` on node `target` (e.g. 'pbrc_node'), or None when it does not answer in time."""
        with self._lock:
            if self._node is None:
                self._start()
            client = self._clients.get(target)
            if client is None:
                client = self._clients[target] = self._node.create_client(GetParameters,
                                                                          f'/{target}/get_parameters')
        response = call_service(client, GetParameters.Request(names=list(names)), sleep_spin, timeout)
        return None if response is None else list(response.values)

    def close(self) -> None:
        if self._node is None:
            return
        self._running = False
        self._thread.join(timeout=1.0)
        self._executor.remove_node(self._node)
        self._node.destroy_node()
        self._node = None
