"""The passivity-based robust controller law (ROS-free) in closed loop with the simulated joint."""

from __future__ import annotations

import math

import numpy as np
import pytest

from irb_control.closed_loop import run_closed_loop
from irb_control.pbrc import PassivityBasedController, PbrcGains, physical_parameters
from irb_ident.excitation import single_sine
from irb_model import Joint6Params, Joint6SimConfig, build_joint6_simulator, load_joint6_params

TABLE_3_2 = load_joint6_params()


def track(controller_theta: Joint6Params, gains: PbrcGains, plant: Joint6Params = TABLE_3_2,
          omega: float = 0.5, duration: float = 30.0, lookahead: float = 0.5e-3) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop at 1 kHz on the simulator (sampled, ZOH), reference pi/2 sin(omega t); returns t, q - q_d."""
    sim = build_joint6_simulator(Joint6SimConfig(params=plant, seed=0))
    controller = PassivityBasedController(controller_theta, gains, effort_limit=1e4)
    run = run_closed_loop(sim, controller, single_sine(math.pi / 2, omega), duration, lookahead)
    return run.t, run.error


def test_eq_4_3_is_y_theta_minus_k_r_over_ku() -> None:
    gains = PbrcGains(lambda1=2.0, lambda2=1.0, K=2.0)
    controller = PassivityBasedController(TABLE_3_2, gains, effort_limit=1e4)
    p, q, qd, q_d, qd_d, qdd_d = TABLE_3_2, 0.3, -0.2, 0.25, 0.1, -0.4
    v = qd_d - gains.lambda1 * (q - q_d)
    a = qdd_d - gains.lambda2 * (qd - qd_d)
    r = qd - v
    expected = (a / p.ku + p.k1 / p.ku * np.sign(v) + p.k2 / p.ku * v + p.k3 / p.ku * p.g * math.sin(q)
                + p.k4 / p.ku * p.g * math.cos(q) - gains.K * r / p.ku)  # thesis eq. 4.3 as printed
    assert controller.torque(q, qd, q_d, qd_d, qdd_d).torque == pytest.approx(expected, rel=1e-12)
    no_friction = physical_parameters(TABLE_3_2, friction_compensation=False)
    assert no_friction[1] == no_friction[2] == 0.0


def test_exact_parameters_meet_the_tracking_target_and_lookahead_removes_the_hold_lag() -> None:
    # Thesis gains, omega = 0.1 rad/s (Table 4.2), exact parameters. Issue target: max |q~| <= 2e-4 rad after
    # the transient. Without the half-step lookahead the zero-order hold lags the torque by T/2 on average: an
    # error torque of about |u'| T/2 = (m lmx g omega a) T/2 = 47.5 * 0.1 * 1.57 * 5e-4 = 3.7e-3 N m, which the
    # loop (damping b + K/ku = 5.7 N m s, then 1/lambda1) turns into about 3e-4 rad.
    t, error = track(TABLE_3_2, PbrcGains(), omega=0.1, duration=40.0)
    settled = t > 20.0
    assert np.max(np.abs(error[settled])) < 2e-4
    _, lagging = track(TABLE_3_2, PbrcGains(), omega=0.1, duration=40.0, lookahead=0.0)
    hold_lag = (TABLE_3_2.k3 / TABLE_3_2.ku * TABLE_3_2.g * 0.1 * math.pi / 2 * 0.5e-3
                / (TABLE_3_2.k2 / TABLE_3_2.ku + 2.0 / TABLE_3_2.ku) / 2.0)
    assert np.max(np.abs(lagging[settled])) == pytest.approx(hold_lag, rel=0.5)
    assert np.max(np.abs(error[settled])) < 0.1 * np.max(np.abs(lagging[settled]))


def test_parameter_error_gives_the_derived_bound_and_the_robust_term_shrinks_it() -> None:
    # theta_0 20 % off: the loop is J r' + (b + K') r = Y (theta_0 - theta) =: d(t). For t large,
    # |r| <= max|d| / (b + K') and, from r = q~' + lam q~, |q~| <= max|r| / lam.
    wrong = TABLE_3_2.replace(k3=TABLE_3_2.k3 * 0.8, ku=TABLE_3_2.ku * 1.2)
    gains = PbrcGains(lambda1=2.0, lambda2=2.0, K=2.0)
    t, error = track(wrong, gains)
    true_phys, wrong_phys = physical_parameters(TABLE_3_2), physical_parameters(wrong)
    a_max = (math.pi / 2) * 0.5**2 + gains.lambda2 * 0.1  # |q_d''| + lambda |q~'| with |q~'| < 0.1 rad/s
    y_max = (a_max, 1.0, (math.pi / 2) * 0.5 + 0.2, TABLE_3_2.g, TABLE_3_2.g)
    d_max = sum(y * abs(w - tr) for y, w, tr in zip(y_max, wrong_phys, true_phys, strict=True))
    damping = TABLE_3_2.k2 / TABLE_3_2.ku + gains.K / wrong.ku
    bound = d_max / damping / gains.lambda1
    settled = t > 10.0
    plain = np.max(np.abs(error[settled]))
    assert plain < bound
    rho = 1.05 * math.dist(true_phys, wrong_phys)  # eq. 2.79 holds with 5 % margin
    _, robust_error = track(wrong, PbrcGains(lambda1=2.0, lambda2=2.0, K=2.0, rho=rho, epsilon=0.01))
    assert np.max(np.abs(robust_error[settled])) < 0.2 * plain


def test_output_is_clamped_and_finite() -> None:
    controller = PassivityBasedController(TABLE_3_2, PbrcGains(), effort_limit=20.0)
    assert controller.torque(0.0, 0.0, 3.0, 0.0, 0.0).torque == 20.0
    assert controller.torque(0.0, 0.0, -3.0, 0.0, 0.0).torque == -20.0
    with pytest.raises(ValueError):
        PbrcGains(lambda1=0.0)
    with pytest.raises(ValueError):
        PassivityBasedController(TABLE_3_2.replace(ku=-1.0), PbrcGains(), 10.0)
