"""ABB Externally Guided Motion (EGM) messages in SI units (ROS-free): the codec between UDP datagrams and the
suite's joint values.

The protocol (`proto/egm.proto`, ABB's "sensor interface V1.1", BSD-3-Clause; Python code `egm_pb2.py` generated
from it by protoc, see tools/generate_egm.sh): the controller sends an EgmRobot every cycle (4 ms at best), the
sensor (this driver) answers each with an EgmSensor carrying joint position and speed references. Units are
converted here and nowhere else: joints in degrees and deg/s on the wire, rad and rad/s in the suite; Cartesian
positions in mm on the wire, m in the suite. Unknown fields of newer RobotWare versions are skipped by protobuf.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from google.protobuf.message import DecodeError

from irb_driver import egm_pb2
from irb_model.errors import InputError

DEGREE = math.pi / 180.0
MILLIMETRE = 1e-3
MSGTYPE_DATA, MSGTYPE_CORRECTION = egm_pb2.EgmHeader.MSGTYPE_DATA, egm_pb2.EgmHeader.MSGTYPE_CORRECTION

MOTORS = {egm_pb2.EgmMotorState.MOTORS_UNDEFINED: 'undefined', egm_pb2.EgmMotorState.MOTORS_ON: 'on',
          egm_pb2.EgmMotorState.MOTORS_OFF: 'off'}
MCI = {egm_pb2.EgmMCIState.MCI_UNDEFINED: 'undefined', egm_pb2.EgmMCIState.MCI_ERROR: 'error',
       egm_pb2.EgmMCIState.MCI_STOPPED: 'stopped', egm_pb2.EgmMCIState.MCI_RUNNING: 'running'}
RAPID = {egm_pb2.EgmRapidCtrlExecState.RAPID_UNDEFINED: 'undefined',
         egm_pb2.EgmRapidCtrlExecState.RAPID_STOPPED: 'stopped',
         egm_pb2.EgmRapidCtrlExecState.RAPID_RUNNING: 'running'}


class EgmError(InputError):
    """A datagram that is not a usable EGM message (one line saying why)."""


class RobotFrame(NamedTuple):
    """One EgmRobot in SI units: joint feedback [rad] (and the planned joints, when sent), the controller's
    send time [s] and clock (feedback time, s since 1970, 0 when absent), and its states."""

    seqno: int
    controller_time: float
    positions: tuple[float, ...]
    planned: tuple[float, ...]
    feedback_time: float
    motors: str
    mci: str
    rapid: str
    convergence_met: bool
    test_signals: tuple[float, ...]
    tool_position: tuple[float, float, float] | None  # m, the Cartesian feedback when sent

    @property
    def ready(self) -> bool:
        """Motors on, RAPID running and the EGM motion (MCI) running: the only state in which references go out."""
        return self.motors == 'on' and self.rapid == 'running' and self.mci == 'running'


def parse_robot(data: bytes) -> RobotFrame:
    """The EgmRobot in `data` (EgmError when it is not one, or carries no joint feedback). On the answer's path:
    every field is read once."""
    message = egm_pb2.EgmRobot()
    try:
        message.ParseFromString(data)
    except (DecodeError, RuntimeWarning) as error:
        raise EgmError(f'not an EgmRobot message ({len(data)} bytes): {error}') from None
    header, feedback = message.header, message.feedBack
    has = message.HasField
    if not has('header') or header.mtype != MSGTYPE_DATA:
        raise EgmError('an EgmRobot message must have a header of type MSGTYPE_DATA')
    if not has('feedBack') or not feedback.HasField('joints'):
        raise EgmError('EgmRobot without joint feedback (is the EGM session a joint session, EGMActJoint?)')
    # A controller sends every one of these in every message; one that lacks any is cut short (a truncated
    # datagram parses as a shorter message): never a state, or its missing motor state would read as 'off'.
    if not (header.HasField('seqno') and header.HasField('tm') and has('motorState') and has('mciState')
            and has('rapidExecState')):
        raise EgmError(f'incomplete EgmRobot ({len(data)} bytes: no seqno, time or motor/EGM/RAPID state; '
                       'truncated?)')
    degrees = feedback.joints.joints
    joints = tuple(x * DEGREE for x in degrees)
    if not joints or not all(map(math.isfinite, joints)):
        raise EgmError(f'joint feedback must be finite values, got {list(degrees)}')
    clock = feedback.time if feedback.HasField('time') else None
    tool = None
    if feedback.HasField('cartesian') and feedback.cartesian.HasField('pos'):
        pos = feedback.cartesian.pos
        tool = (pos.x * MILLIMETRE, pos.y * MILLIMETRE, pos.z * MILLIMETRE)
    return RobotFrame(
        header.seqno, header.tm * 1e-3, joints,
        tuple(x * DEGREE for x in message.planned.joints.joints) if has('planned') else (),
        clock.sec + clock.usec * 1e-6 if clock is not None else 0.0,
        MOTORS.get(message.motorState.state, 'undefined'), MCI.get(message.mciState.state, 'undefined'),
        RAPID.get(message.rapidExecState.state, 'undefined'),
        message.mciConvergenceMet, tuple(message.testSignals.signals) if has('testSignals') else (), tool)


def encode_sensor(seqno: int, controller_time: float, positions: Sequence[float], speeds: Sequence[float]) -> bytes:
    """An EgmSensor (MSGTYPE_CORRECTION) with joint position references [rad] and speed references [rad/s]."""
    position_degrees = (np.asarray(positions, dtype=float) / DEGREE).tolist()
    speed_degrees = (np.asarray(speeds, dtype=float) / DEGREE).tolist()
    if len(position_degrees) != len(speed_degrees) or not position_degrees or not all(
            map(math.isfinite, position_degrees + speed_degrees)):
        raise EgmError('references must be finite, one speed per position')
    message = egm_pb2.EgmSensor()
    header = message.header
    header.seqno = seqno & 0xFFFFFFFF
    header.tm = round(controller_time * 1e3) & 0xFFFFFFFF
    header.mtype = MSGTYPE_CORRECTION
    message.planned.joints.joints.extend(position_degrees)
    message.speedRef.joints.joints.extend(speed_degrees)
    return message.SerializeToString()


@dataclass(frozen=True)
class SensorFrame:
    """One EgmSensor in SI units (what the controller side reads: irb-fake-egm)."""

    seqno: int
    positions: tuple[float, ...]
    speeds: tuple[float, ...]


def parse_sensor(data: bytes) -> SensorFrame:
    message = egm_pb2.EgmSensor()
    try:
        message.ParseFromString(data)
    except (DecodeError, RuntimeWarning) as error:
        raise EgmError(f'not an EgmSensor message ({len(data)} bytes): {error}') from None
    if not message.HasField('planned') or not message.planned.HasField('joints'):
        raise EgmError('EgmSensor without planned joints')
    speeds = tuple(x * DEGREE for x in message.speedRef.joints.joints) if message.HasField('speedRef') else ()
    return SensorFrame(message.header.seqno, tuple(x * DEGREE for x in message.planned.joints.joints), speeds)


def encode_robot(seqno: int, controller_time: float, positions: Sequence[float], motors: str = 'on',
                 rapid: str = 'running', mci: str = 'running', feedback_time: float = 0.0,
                 test_signals: Sequence[float] = (), convergence_met: bool = False) -> bytes:
    """An EgmRobot (MSGTYPE_DATA) with joint feedback [rad] and the states (what irb-fake-egm sends)."""
    message = egm_pb2.EgmRobot()
    message.header.seqno = seqno & 0xFFFFFFFF
    message.header.tm = round(controller_time * 1e3) & 0xFFFFFFFF
    message.header.mtype = egm_pb2.EgmHeader.MSGTYPE_DATA
    message.feedBack.joints.joints.extend(x / DEGREE for x in positions)
    if feedback_time:
        message.feedBack.time.sec = int(feedback_time)
        message.feedBack.time.usec = round((feedback_time - int(feedback_time)) * 1e6)
    message.motorState.state = {v: k for k, v in MOTORS.items()}[motors]
    message.mciState.state = {v: k for k, v in MCI.items()}[mci]
    message.rapidExecState.state = {v: k for k, v in RAPID.items()}[rapid]
    message.mciConvergenceMet = convergence_met
    if test_signals:
        message.testSignals.signals.extend(test_signals)
    return message.SerializeToString()
