"""tf2_msgs (generated into .venv by make setup, tools/build_msgs.sh): it imports, carries the type hash of ROS 2
Jazzy's tf2_msgs/msg/TFMessage (so RViz and Foxglove accept it), and crosses Fast DDS between two processes."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

WORKSPACE = Path(__file__).resolve().parents[1]
# The official Jazzy hash of tf2_msgs/msg/TFMessage (../shared/notes/ros2-wheels.md: RIHS01_e369d0f0...f087).
JAZZY_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'
TF_STATIC_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)  # as tf2_ros's static broadcaster

# The publisher process: one TFMessage with two transforms on /tf_static (transient local, so the test's late
# subscriber still gets it), then it stays up until it is stopped.
PUBLISHER = """
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage
rclpy.init()
node = rclpy.create_node('tf2_msgs_test_publisher')
qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
publisher = node.create_publisher(TFMessage, '/tf_static', qos)
message = TFMessage()
for i, (parent, child) in enumerate([('base_link', 'link_1'), ('link_6', 'flange')]):
    t = TransformStamped()
    t.header.stamp.sec, t.header.stamp.nanosec = 1700000000 + i, 123456789
    t.header.frame_id, t.child_frame_id = parent, child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = 0.1 * i, -0.25, 0.352
    t.transform.rotation.z, t.transform.rotation.w = 0.6, 0.8
    message.transforms.append(t)
publisher.publish(message)
print('published', flush=True)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
node.destroy_node()
rclpy.try_shutdown()
"""


def _missing_build_tools() -> str | None:
    """The line make setup printed when cmake, a C++ compiler, make or the Python headers are missing, else None."""
    result = subprocess.run(['bash', str(WORKSPACE / 'tools' / 'build_msgs.sh'), '--check', sys.prefix],
                            capture_output=True, text=True, timeout=60)
    return result.stdout.strip().removeprefix('make setup: WARNING: ') if result.returncode == 2 else None


@pytest.fixture(scope='module')
def tf_message():
    """The TFMessage class. Without it these tests fail (never skip): with the line make setup printed when the
    build tools are absent (the rest of the suite runs without tf2_msgs), else with what to run."""
    if importlib.util.find_spec('tf2_msgs') is None:
        missing = _missing_build_tools()
        if missing is not None:
            pytest.fail(f'tf2_msgs was not generated because the build tools are absent: {missing}')
        pytest.fail('tf2_msgs is not installed although the build tools are present: run make setup')
    from tf2_msgs.msg import TFMessage

    return TFMessage


def test_imports_with_the_jazzy_definition(tf_message) -> None:
    assert tf_message.get_fields_and_field_types() == {'transforms': 'sequence<geometry_msgs/TransformStamped>'}
    assert tf_message().transforms == []


def test_type_hash_is_the_official_jazzy_one(tf_message, ros_context) -> None:
    assert JAZZY_HASH.startswith('RIHS01_e369d0f0') and JAZZY_HASH.endswith('f087')
    # What rosidl generated (installed type description)...
    description = json.loads((Path(sys.prefix) / 'share' / 'tf2_msgs' / 'msg' / 'TFMessage.json').read_text())
    hashes = {entry['type_name']: entry['hash_string'] for entry in description['type_hashes']}
    assert hashes['tf2_msgs/msg/TFMessage'] == JAZZY_HASH
    # ...and what the compiled type support announces for a publisher (rcl takes it from the C type support).
    node = rclpy.create_node('tf2_msgs_hash', context=ros_context)
    try:
        node.create_publisher(tf_message, '/tf', 10)
        infos = node.get_publishers_info_by_topic('/tf')
        assert [(i.topic_type, str(i.topic_type_hash)) for i in infos] == [('tf2_msgs/msg/TFMessage', JAZZY_HASH)]
    finally:
        node.destroy_node()


def test_a_message_from_another_process_arrives_intact(tf_message, ros_context, domain_id: int) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED='1')
    # sys.executable is .venv/bin/python under make test.
    publisher = subprocess.Popen([sys.executable, '-c', PUBLISHER], env=env, stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, text=True, start_new_session=True)
    node = rclpy.create_node('tf2_msgs_listener', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    received = []
    try:
        node.create_subscription(tf_message, '/tf_static', received.append, TF_STATIC_QOS)
        deadline = time.monotonic() + 30.0
        while not received and time.monotonic() < deadline and publisher.poll() is None:
            executor.spin_once(timeout_sec=0.1)
        remote = [str(i.topic_type_hash) for i in node.get_publishers_info_by_topic('/tf_static')]
    finally:
        executor.shutdown()
        node.destroy_node()
        if publisher.poll() is None:
            publisher.send_signal(signal.SIGINT)
        try:
            output = publisher.communicate(timeout=15)[0]
        except subprocess.TimeoutExpired:
            publisher.kill()
            output = publisher.communicate()[0]
    assert received, f'no TFMessage within 30 s; publisher output:\n{output}'
    assert 'published' in output, output
    assert remote == [JAZZY_HASH]  # the hash the other process announced in discovery
    transforms = received[0].transforms
    assert [(t.header.frame_id, t.child_frame_id) for t in transforms] == [('base_link', 'link_1'),
                                                                          ('link_6', 'flange')]
    for i, t in enumerate(transforms):
        assert (t.header.stamp.sec, t.header.stamp.nanosec) == (1700000000 + i, 123456789)
        assert (t.transform.translation.x, t.transform.translation.y, t.transform.translation.z) == \
            (0.1 * i, -0.25, 0.352)
        assert (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
                t.transform.rotation.w) == (0.0, 0.0, 0.6, 0.8)
