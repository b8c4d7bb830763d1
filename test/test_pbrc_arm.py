"""The passivity-based robust controller for n joints: Y reproduces M a + C v + g + A a + f(v)
with the C of the skew-symmetry property, the thesis's joint-6 law is its one-joint case, and the six-joint
closed loop on the simulated IRB 140 beats PD + gravity with the same feedback."""

from __future__ import annotations

import math

import numpy as np
import pytest

from irb_control.closed_loop import run_closed_loop
from irb_control.pbrc import ArmPbrcModel, Joint6Model, PassivityBasedController, PbrcGains
from irb_model.arm_plant import ArmPlant
from irb_model.control import PdController
from irb_model.params import load_joint6_params
from irb_model.regressor import BaseParameters, StandardModel, random_states, realisability
from irb_model.robots import load_robot
from irb_model.simulator import PlantSimulator

TX40 = 'data/tx40/tx40.urdf'


@pytest.mark.parametrize('robot', ['irb140', 'irb4600_60_205', TX40])
def test_y_theta_is_m_a_plus_c_v_plus_g_plus_drives(robot) -> None:
    """On random states and random (a, v): Y theta = M(q) a + C(q, q') v + g(q) + A a + f(v) with Pinocchio's M
    (crba), C (computeCoriolisMatrix, the one whose dM/dt - 2C is skew: test_arm.py) and g, and the drives'
    friction at v; the TX40's coupled wrist included."""
    arm = load_robot(robot)
    arm = arm.with_drives(offset=np.linspace(-0.2, 0.2, arm.n))
    model = ArmPbrcModel(arm)
    q, qd, a = random_states(arm, 10, seed=11)
    v = np.random.default_rng(12).uniform(-2, 2, q.shape)
    for k in range(len(q)):
        y = model.regressor(q[k], qd[k], a[k], v[k])
        expected = (arm.mass_matrix(q[k]) @ a[k] + arm.coriolis_matrix(q[k], qd[k]) @ v[k] + arm.gravity(q[k])
                    + arm.friction(v[k]))
        assert np.allclose(y @ model.theta0, expected, rtol=0, atol=1e-10 * max(1.0, np.abs(expected).max()))
    # with v = q' and a = q'' it is the inverse dynamics (W of irb_model.regressor)
    y = model.regressor(q[0], qd[0], a[0], qd[0])
    assert np.allclose(y, model.standard.regressor(q[0], qd[0], a[0]), rtol=0, atol=1e-10)


def test_the_joint6_law_is_the_one_joint_case() -> None:
    """Joint6Model's Y is eq. 4.3's [a, sign v, v, g sin q, g cos q], in floats (the same statements of the law
    serve floats and arrays), and the controller returns floats for it."""
    theta = load_joint6_params()
    controller = PassivityBasedController(theta, PbrcGains(), effort_limit=100.0)
    assert isinstance(controller.model, Joint6Model) and controller.n == 1
    out = controller.torque(0.3, -0.2, 0.25, 0.1, -0.4)
    assert isinstance(out.torque, float)
    y = controller.model.regressor(0.3, -0.2, -0.1, 0.2)
    assert np.allclose(y, [-0.1, 1.0, 0.2, theta.g * math.sin(0.3), theta.g * math.cos(0.3)])


def _arm_reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Three sines per joint, 0.2-0.6 Hz, 0.3 rad around a bent pose: a smooth six-joint motion."""
    frequencies = 2 * math.pi * np.array([[0.2, 0.33, 0.5], [0.25, 0.4, 0.55], [0.3, 0.45, 0.6],
                                          [0.22, 0.35, 0.52], [0.27, 0.42, 0.57], [0.24, 0.38, 0.5]])
    centre = np.array([0.0, 0.3, -0.3, 0.0, 0.5, 0.0])
    amplitude = 0.1
    angle = frequencies * t
    return (centre + amplitude * np.sin(angle).sum(axis=1), amplitude * (frequencies * np.cos(angle)).sum(axis=1),
            -amplitude * (frequencies**2 * np.sin(angle)).sum(axis=1))


def _run(arm, controller, duration: float = 6.0) -> np.ndarray:
    sim = PlantSimulator(ArmPlant(arm), 1e-3, arm.limits['effort'], None, 0, *_arm_reference(0.0)[:2])
    run = run_closed_loop(sim, controller, _arm_reference, duration)
    return np.abs(run.error[round(2.0 / 1e-3):]).max(axis=0)  # after the first 2 s


class _PdLaw:
    """PD + gravity with PBRC's feedback: u = -K'(q~' + Lambda1 q~) + g(q) (kp = K' Lambda1, kd = K')."""

    def __init__(self, arm, gains: PbrcGains, k_torque: np.ndarray) -> None:
        self.pd = PdController(k_torque * gains.lambda1, k_torque, arm.limits['effort'], arm)

    def torque(self, q, qd, q_d, qd_d, qdd_d, lookahead=0.0, dt=0.0):
        class Out:
            pass
        out = Out()
        out.torque = self.pd.torque(q, qd, q_d, qd_d)
        return out


def test_six_joint_pbrc_tracks_far_better_than_pd_with_the_same_feedback(irb140) -> None:
    """The simulated IRB 140 (its true dynamics, Stribeck friction included, RK4 at 1 kHz) on a smooth six-joint
    motion. PBRC with the arm's own parameters feeds forward M a + C v + g + f, so its error is set by what the
    model leaves out (Stribeck, the hold); PD + gravity with the same K', Lambda1 must produce the inertial and
    friction torques from the error: e ~ tau / kp. At least 10x less error per joint (measured 60-120x); with
    every standard parameter 20 % off the robust term shrinks the error on every joint and stays 3x better than
    the PD."""
    gains = PbrcGains(lambda1=10.0, lambda2=10.0, K=20.0)
    controller = PassivityBasedController(ArmPbrcModel(irb140), gains, irb140.limits['effort'])
    pbrc = _run(irb140, controller)
    pd = _run(irb140, _PdLaw(irb140, gains, controller.k_torque))
    assert np.all(pbrc * 10 <= pd), (pbrc, pd)
    wrong = irb140.with_payload(None)
    standard = StandardModel(wrong)
    off = standard.arm_with(standard.values() * np.where(np.arange(standard.p) % 2 == 0, 1.2, 0.8))
    plain = _run(irb140, PassivityBasedController(ArmPbrcModel(off), gains, irb140.limits['effort']))
    robust = _run(irb140, PassivityBasedController(ArmPbrcModel(off), PbrcGains(10.0, 10.0, 20.0, rho=0.5,
                                                                                  epsilon=0.05),
                                                   irb140.limits['effort']))
    assert np.all(robust < plain), (robust, plain)  # the robust term (eq. 2.80) shrinks the mismatch's error
    assert np.all(robust * 3 <= pd), (robust, pd)


def test_bad_inputs_give_zero_and_limits_hold(irb140) -> None:
    controller = PassivityBasedController(ArmPbrcModel(irb140), PbrcGains(), irb140.limits['effort'])
    zeros = np.zeros(6)
    out = controller.torque(zeros, zeros, zeros + 1.0, zeros, zeros)
    assert np.all(np.abs(out.torque) <= irb140.limits['effort'])
    bad = zeros.copy()
    bad[3] = math.nan
    out = controller.torque(bad, zeros, zeros, zeros, zeros)
    assert np.array_equal(out.torque, zeros), 'a non-finite state gives zero torque, not a NaN command'
    with pytest.raises(ValueError, match='lambda1'):
        PbrcGains(lambda1=[1.0, 0.0, 1.0, 1.0, 1.0, 1.0])


def test_adaptation_lowers_the_error_cycle_after_cycle(irb140) -> None:
    """The Slotine-Li update (gains.adaptation) from every standard parameter 20 % off, on a periodic six-joint
    motion (5 s, harmonics 1-5 of 0.2 Hz), four cycles: the tracking error falls from each cycle to the next,
    and the model's torque error on random states (its base-parameter error seen through the regressor) ends
    below where it started: the projection keeps every link realisable while it learns."""
    period = 5.0
    frequencies = 2 * math.pi / period * np.array([[1, 2, 3], [1, 2, 4], [1, 3, 4], [2, 3, 4], [1, 2, 5], [1, 3, 5]])

    def periodic(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        centre, amplitude, angle = np.array([0.0, 0.3, -0.3, 0.0, 0.5, 0.0]), 0.1, frequencies * t
        return (centre + amplitude * np.sin(angle).sum(axis=1), amplitude * (frequencies * np.cos(angle)).sum(axis=1),
                -amplitude * (frequencies**2 * np.sin(angle)).sum(axis=1))

    standard = StandardModel(irb140)
    start = standard.values() * np.where(np.arange(standard.p) % 2 == 0, 1.2, 0.8)
    controller = PassivityBasedController(ArmPbrcModel(standard.arm_with(start)),
                                          PbrcGains(10.0, 10.0, 20.0, adaptation=1.0), irb140.limits['effort'])
    sim = PlantSimulator(ArmPlant(irb140), 1e-3, irb140.limits['effort'], None, 0, *periodic(0.0)[:2])
    run = run_closed_loop(sim, controller, periodic, 4 * period)
    per_cycle = np.abs(run.error).reshape(4, round(period * 1000), 6).max(axis=(1, 2))
    assert np.all(np.diff(per_cycle) < 0), per_cycle
    base = BaseParameters.of(standard)
    w = base.columns(standard.regressor(*random_states(irb140, 30, seed=1)))
    truth = base.values(standard.values())
    before, after = (np.linalg.norm(w @ (base.values(theta) - truth)) for theta in (start, controller.theta_hat))
    assert after < before, (before, after)
    assert realisability(standard, controller.theta_hat) == []


@pytest.mark.parametrize('robot', ['irb140', TX40])
def test_the_law_without_adaptation_computes_y_theta_by_rnea(robot) -> None:
    """The fast path of the law (no robust term, no adaptation): ArmPbrcModel.model_torque, three rnea calls by the
    same polarisation, equals Y theta_0 on random states (to rounding), with and without friction compensation."""
    arm = load_robot(robot).with_drives(offset=np.linspace(-0.2, 0.2, 6))
    q, qd, a = random_states(arm, 10, seed=3)
    v = np.random.default_rng(4).uniform(-2, 2, q.shape)
    for compensation in (True, False):
        model = ArmPbrcModel(arm, compensation)
        for k in range(len(q)):
            expected = model.regressor(q[k], qd[k], a[k], v[k]) @ model.theta0
            assert np.allclose(model.model_torque(q[k], qd[k], a[k], v[k]), expected, rtol=0,
                               atol=1e-10 * max(1.0, np.abs(expected).max()))
