"""Safety of the offline tools' node over real DDS: recorder_node on a full disk.

The disk is made full with RLIMIT_FSIZE for the recorder's process alone (prlimit --fsize, util-linux, execs
the node): every write past the limit fails with EFBIG, as a full device fails with ENOSPC (Python ignores
SIGXFSZ). The limit (256 kB) is far above the node's log and far below the bag the stream would make.
"""

from __future__ import annotations

import signal

import pytest
from fault_table import record
from sensor_msgs.msg import JointState

from irb_bags import JOINT_STATES, recover_bag
from irb_common.diagnostics import ERROR
from irb_common.observer import Observer
from irb_common.processes import find_executable
from irb_common.qos import STREAM_QOS

LIMIT = 256 * 1024  # bytes: about 900 JointState messages of six joints (291 bytes a record)
STEP_NS = 2_000_000  # 500 Hz


def recorder_status(observer: Observer) -> list:
    """recorder_node's diagnostics statuses heard so far, oldest first."""
    return [d for d in observer.diagnostics if d.name.startswith('recorder_node')]


@pytest.mark.faults
def test_recorder_on_a_full_disk_reports_error_and_keeps_what_it_flushed(launch, ros_context, tmp_path) -> None:
    """A stream that outgrows the file-size limit: the recorder reports ERROR in /diagnostics (with the failed
    run's flushed count and how to recover it), stays up, exits 0 on SIGINT without a traceback, and the bag it
    left is recoverable with at least every message that was on disk at its last flush."""
    observer = Observer(ros_context)
    try:
        full_disk_case(launch, observer, tmp_path)
    finally:
        observer.close()


def full_disk_case(launch, observer: Observer, tmp_path) -> None:
    root = tmp_path / 'bags'
    recorder = launch('prlimit', {'root': str(root), 'autostart': True, 'topics': [JOINT_STATES],
                                  'diagnostics_period': 0.05, 'flush_period': 0.05},
                      name='recorder_node', extra_args=[f'--fsize={LIMIT}', find_executable('recorder_node')])
    assert recorder.wait_for_output('recording', timeout=60), recorder.output()
    publisher = observer.node.create_publisher(JointState, JOINT_STATES, STREAM_QOS)
    assert observer.spin_until(lambda: publisher.get_subscription_count() > 0, 60), recorder.output()
    names = [f'joint_{k}' for k in range(1, 7)]
    sent = 0

    def failed() -> bool:
        return any(d.level == ERROR for d in recorder_status(observer))

    while not failed() and sent < 20 * LIMIT // 291:  # 20x the limit: it must have failed long before
        stamp = sent * STEP_NS
        message = JointState(name=names, position=[0.001 * sent] * 6, velocity=[0.0] * 6, effort=[1.0] * 6)
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        publisher.publish(message)
        sent += 1
        observer.spin_for(0.002)
    assert failed(), recorder.output()
    first = next(d for d in recorder_status(observer) if d.level == ERROR)
    values = {kv.key: kv.value for kv in first.values}
    assert 'File too large' in first.message and f'irb-bag recover {root}' in first.message, first.message
    assert values['state'] == 'idle', values
    flushed, written = int(values[f'flushed {JOINT_STATES}']), int(values[f'messages {JOINT_STATES}'])
    assert 0 < flushed <= written <= sent, (flushed, written, sent)
    heard = len(recorder_status(observer))
    assert observer.spin_until(lambda: len(recorder_status(observer)) >= heard + 3, 30), 'it keeps reporting'
    assert recorder_status(observer)[-1].level == ERROR and recorder.running()
    assert recorder.stop(signal.SIGINT) == 0
    output = recorder.output()
    assert 'Traceback' not in output and output.count('recording stopped') == 1, output
    (bag,) = root.iterdir()
    assert not (bag / 'metadata.yaml').exists()
    recovery = recover_bag(bag, tmp_path / 'recovered')
    kept = recovery.kept[JOINT_STATES]
    assert flushed <= kept <= written, (flushed, kept, written)
    record('bags', 'recorder_node on a full disk (RLIMIT_FSIZE 256 kB, 500 Hz)', 1,
           'ERROR in /diagnostics, node stays up, exit 0, no traceback; recover keeps the flushed messages',
           f'{written - kept} of {written} messages (not flushed)', '>= flushed kept')
