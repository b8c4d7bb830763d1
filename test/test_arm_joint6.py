"""The thesis pipeline on the whole arm: joint 6 of the six-joint IRB 140, joints 1-5 held by the simulator's
holding controller, identified with the existing `irb-identify --model joint6`, gives the eq. 3.11 parameters
that irb_model.arm_plant.joint6_parameters maps from the description, within the thesis's 0.25 %."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from irb_bags import write_run_bag
from irb_model import Joint6Plant
from irb_model.arm import LoadData
from irb_model.arm_plant import joint6_parameters
from irb_model.control import PdController
from irb_model.params import PARAMETER_NAMES
from irb_model.robots import load_robot
from irb_sim.robots import ArmRobot

BIN = Path(sys.executable).parent


def test_joint_6_of_the_arm_identifies_as_eq_3_11(tmp_path, run_process) -> None:
    # A 4 kg tool with its centre 60 mm below and 4 mm beside the joint-6 axis makes gravity as visible against
    # inertia as in the thesis (k3 g / qdd about 0.5; with the 0.8 kg gripper 5 mm off the axis it is 0.02 and
    # the SVF method's own error on k3 is 1.5 %, on eq. 3.11 simulated directly as well). Eq. 3.11 has no
    # Stribeck term, so the description's Stribeck friction is set to Coulomb for this run.
    tool = LoadData(4.0, (0.05, 0.004, -0.06), (0.004, 0.004, 0.004, 0.0, 0.0, 0.0))
    arm = load_robot('irb140').with_payload(tool).with_drives(stribeck_static=np.zeros(6))
    theta = joint6_parameters(arm)
    dt, duration, a, omega = 1e-3, 20.0, math.pi / 2, math.pi  # the thesis's sine (Table 3.8)
    robot = ArmRobot(arm, ['joint_6'], dt)
    law = PdController(kp=20.0 / theta.ku, kd=8.0 / theta.ku, effort_limit=float(arm.limits['effort'][5]),
                       gravity=Joint6Plant(theta))
    steps = round(duration / dt)
    t = np.arange(steps + 1) * dt
    q, qd, u = np.empty(steps + 1), np.empty(steps + 1), np.empty(steps + 1)
    held = []
    for k in range(steps + 1):
        u[k] = robot.sim.applied_effort[5]
        q[k], qd[k] = robot.sim.position[5], robot.sim.velocity[5]
        held.append(np.max(np.abs(robot.sim.position[:5])))
        if k < steps:
            robot.step([law.torque(q[k], qd[k], a * math.sin(omega * t[k]), a * omega * math.cos(omega * t[k]))])
    # Joints 1-5 stay put within the holding servo's deflection: joint 4, coaxial at q5 = 0, takes joint 6's
    # reaction J6 qdd6 <= 0.3 kg m^2 x 15.5 rad/s^2 against M44 w^2 (w = 2 pi 50 Hz): below 1e-4 rad.
    assert max(held) < 1e-4
    bag = write_run_bag(tmp_path / 'arm-joint6', t, q, qd, u)
    result = run_process([str(BIN / 'irb-identify'), str(bag), '--model', 'joint6', '--json'],
                         capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    estimate = json.loads(result.stdout)['theta2']
    for name in PARAMETER_NAMES:
        assert estimate[name] == pytest.approx(getattr(theta, name), rel=0.25e-2), name
