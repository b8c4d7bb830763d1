"""Unit tests of the ROS-free joint-6 model, true-plant effects, payloads and the RK4 integrator."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from irb_model import (
    PAYLOADS,
    CableTubeDisturbance,
    CableTubeOptions,
    Joint6Params,
    Joint6Plant,
    Joint6SimConfig,
    MeasurementOptions,
    PlantDivergedError,
    PlantSimulator,
    StribeckFriction,
    apply_payload,
    build_joint6_simulator,
    integrate,
    load_joint6_params,
    rk4_step,
    save_joint6_params,
)

TABLE_3_2 = Joint6Params(k1=0.0880, k2=1.3376, k3=2.8495, k4=0.0032, ku=0.5884)


def test_default_parameter_file_is_thesis_table_3_2() -> None:
    assert load_joint6_params() == TABLE_3_2


def test_acceleration_is_eq_3_11_at_random_states() -> None:
    plant = Joint6Plant(TABLE_3_2)
    rng = np.random.default_rng(0)
    for q, qd, u in rng.uniform(-3, 3, size=(200, 3)) * (1, 1, 20):
        p = TABLE_3_2
        expected = (-p.k1 * np.sign(qd) - p.k2 * qd - p.k3 * p.g * np.sin(q) - p.k4 * p.g * np.cos(q) + p.ku * u)
        assert plant.acceleration(q, qd, u) == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert plant.friction(0.0) == 0.0  # sign(0) = 0


def _damped_oscillator(w0: float, zeta: float, q0: float, t: np.ndarray) -> np.ndarray:
    wd = w0 * math.sqrt(1 - zeta**2)
    return q0 * np.exp(-zeta * w0 * t) * (np.cos(wd * t) + zeta * w0 / wd * np.sin(wd * t))


def _oscillator_error(dt: float, w0: float = 10.0, zeta: float = 0.1, duration: float = 5.0) -> float:
    steps = round(duration / dt)
    q, qd = 1.0, 0.0
    worst = 0.0
    for k in range(1, steps + 1):
        q, qd = rk4_step(lambda q, qd, u: -2 * zeta * w0 * qd - w0**2 * q, q, qd, 0.0, dt)
        worst = max(worst, abs(q - _damped_oscillator(w0, zeta, 1.0, np.array(k * dt))))
    return worst


def test_rk4_matches_closed_form_within_its_error_bound() -> None:
    # RK4's amplification factor R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 differs from exp(z) by z^5/120 + O(z^6).
    # On the oscillator's eigenvalues z = w0 dt (-zeta +- i sqrt(1 - zeta^2)), |z| = w0 dt, each step adds at
    # most |z|^5 / 120 relative error to the decaying mode (|x| <= 1), so N steps stay below N (w0 dt)^5 / 120.
    w0, dt, duration = 10.0, 1e-3, 5.0
    bound = (duration / dt) * (w0 * dt) ** 5 / 120
    assert _oscillator_error(dt, w0=w0, duration=duration) < bound


def test_rk4_convergence_order_is_four() -> None:
    errors = [_oscillator_error(dt) for dt in (0.02, 0.01, 0.005)]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert all(3.7 < order < 4.3 for order in orders), orders


def test_joint6_linear_case_matches_closed_form() -> None:
    # k1 = k3 = k4 = 0: q'' = -k2 q' + ku u, a linear second-order system with a closed-form step response.
    p = TABLE_3_2.replace(k1=0.0, k3=0.0, k4=0.0)
    u, qd0, dt, steps = 5.0, -1.0, 1e-3, 4000
    q, qd = integrate(Joint6Plant(p), 0.0, qd0, np.full(steps, u), dt)
    t = np.arange(steps + 1) * dt
    v_inf = p.ku * u / p.k2
    qd_exact = v_inf + (qd0 - v_inf) * np.exp(-p.k2 * t)
    q_exact = v_inf * t + (qd0 - v_inf) * (1 - np.exp(-p.k2 * t)) / p.k2
    bound = steps * (p.k2 * dt) ** 5 / 120 * max(abs(qd0), abs(v_inf)) / p.k2 + 1e-12
    assert np.max(np.abs(qd - qd_exact)) < steps * (p.k2 * dt) ** 5 / 120 * abs(qd0 - v_inf) + 1e-12
    assert np.max(np.abs(q - q_exact)) < bound


def test_simulator_zero_order_hold_equals_rk4_step_and_saturates() -> None:
    sim = PlantSimulator(Joint6Plant(TABLE_3_2), dt=1e-3, effort_limit=50.0)
    expected = rk4_step(Joint6Plant(TABLE_3_2).acceleration, 0.0, 0.0, 50.0, 1e-3)
    sim.step(1e6)
    assert (sim.position, sim.velocity) == expected
    assert sim.applied_effort == 50.0 and sim.saturated_steps == 1
    assert sim.time == pytest.approx(1e-3)


@pytest.mark.parametrize('initial_velocity', [1.0, 5.0])
def test_divergence_is_reported_not_propagated(initial_velocity: float) -> None:
    # RK4 is unstable for real eigenvalues below about -2.785/dt: k2 = 1e4 with dt = 1e-3 blows up, whether the
    # state overflows to inf or a stage first feeds inf into sin().
    sim = PlantSimulator(Joint6Plant(TABLE_3_2.replace(k2=1e4)), dt=1e-3, initial_velocity=initial_velocity)
    with pytest.raises(PlantDivergedError):
        for _ in range(2000):
            sim.step(0.0)


def test_stribeck_curve_limits() -> None:
    plant = Joint6Plant(TABLE_3_2, stribeck=StribeckFriction(static_level=0.5, stribeck_velocity=0.05))
    assert plant.friction(1e-9) == pytest.approx(0.5, rel=1e-6)
    assert plant.friction(-1e-9) == pytest.approx(-0.5, rel=1e-6)
    assert plant.friction(2.0) == pytest.approx(TABLE_3_2.k1 + TABLE_3_2.k2 * 2.0, rel=1e-12)
    thesis = Joint6Plant(TABLE_3_2, stribeck=StribeckFriction(static_level=TABLE_3_2.k1))
    assert thesis.friction(0.01) == pytest.approx(Joint6Plant(TABLE_3_2).friction(0.01), rel=1e-12)
    with pytest.raises(ValueError, match='>= k1'):
        Joint6Plant(TABLE_3_2, stribeck=StribeckFriction(static_level=0.01))


def test_cable_tube_differs_between_runs_and_repeats_with_a_seed() -> None:
    def run(seed: int) -> list[float]:
        cable = CableTubeDisturbance(CableTubeOptions(), np.random.default_rng(seed))
        out = []
        for k in range(500):
            cable.advance(1e-3)
            out.append(cable.torque(0.5 * math.sin(k * 1e-2), 0.5))
        return out

    assert run(3) == run(3)
    assert run(3) != run(4)
    drag_only = CableTubeDisturbance(CableTubeOptions(amplitude_position=0.0, amplitude_random=0.0),
                                     np.random.default_rng(0))
    for qd in (-2.0, -0.05, 0.05, 2.0):
        assert drag_only.torque(0.3, qd) * qd < 0, 'the tube drags: it never pushes the joint along'
    standstill = CableTubeDisturbance(CableTubeOptions(amplitude_drag=0.0, amplitude_position=0.0),
                                      np.random.default_rng(0))
    assert standstill.torque(0.3, 0.0) == 0.0  # the tube only slides when the joint moves


def test_cable_tube_random_component_has_unit_variance() -> None:
    # OU with correlation time T sampled over D seconds has about D / (2 T) independent samples; the sample
    # variance then has a relative standard deviation of sqrt(2 / N_eff). Allow five of those.
    options = CableTubeOptions(amplitude_position=0.0, amplitude_drag=0.0, amplitude_random=1.0,
                               correlation_time=0.05)
    cable = CableTubeDisturbance(options, np.random.default_rng(1))
    dt, duration = 1e-3, 200.0
    values = []
    for _ in range(int(duration / dt)):
        cable.advance(dt)
        values.append(cable.torque(0.0, 1e3))  # tanh(|q'|/v0) = 1: the walk itself
    n_eff = duration / (2 * options.correlation_time)
    assert abs(np.var(values) - 1.0) < 5 * math.sqrt(2 / n_eff)


def test_measurement_noise_and_quantization() -> None:
    options = MeasurementOptions(position_noise_std=1e-3, velocity_noise_std=2e-2, position_resolution=1e-4,
                                 velocity_resolution=1e-3)
    sim = PlantSimulator(Joint6Plant(TABLE_3_2), dt=1e-3, measurement=options, seed=5, initial_position=0.2)
    samples = np.array([sim.measure() for _ in range(20000)])
    # Quantized values are integer multiples of the resolution.
    assert np.allclose(samples[:, 0] / 1e-4, np.round(samples[:, 0] / 1e-4), atol=1e-6)
    assert np.allclose(samples[:, 1] / 1e-3, np.round(samples[:, 1] / 1e-3), atol=1e-6)
    # Sample std of N Gaussian draws: relative spread 1/sqrt(2N); quantization adds res^2/12 to the variance.
    n = len(samples)
    for column, std, res in ((0, 1e-3, 1e-4), (1, 2e-2, 1e-3)):
        expected = math.sqrt(std**2 + res**2 / 12)
        assert abs(np.std(samples[:, column]) / expected - 1) < 5 / math.sqrt(2 * n)
    assert abs(np.mean(samples[:, 0]) - 0.2) < 5 * 1e-3 / math.sqrt(n) + 1e-4 / 2


def test_seeded_runs_repeat_and_unseeded_runs_differ() -> None:
    config = Joint6SimConfig(params=TABLE_3_2, seed=42, cable=CableTubeOptions(), stribeck_static_level=0.2,
                             measurement=MeasurementOptions(1e-4, 1e-3, 0.0, 0.0, 0.5))

    def trajectory(cfg: Joint6SimConfig) -> list[tuple[float, float]]:
        sim = build_joint6_simulator(cfg)
        out = []
        for k in range(300):
            sim.step(20 * math.sin(k * 1e-2))
            out.append(sim.measure())
        return out

    assert trajectory(config) == trajectory(config)
    unseeded = config.__class__(**{**config.__dict__, 'seed': None})
    assert trajectory(unseeded) != trajectory(unseeded)


def test_payloads_change_parameters_as_rigid_body_mechanics_says() -> None:
    j = TABLE_3_2.inertia
    assert apply_payload(TABLE_3_2, PAYLOADS['empty']) == TABLE_3_2
    centre = apply_payload(TABLE_3_2, PAYLOADS['stick_centre'])
    j_stick = 0.25 * 1.0**2 / 12
    assert centre.inertia == pytest.approx(j + j_stick)
    assert centre.k3 / centre.ku == pytest.approx(TABLE_3_2.k3 / TABLE_3_2.ku)  # m lmx unchanged
    top = apply_payload(TABLE_3_2, PAYLOADS['stick_top'])
    assert top.inertia == pytest.approx(j + j_stick + 0.25 * 0.25**2)
    assert top.k3 / top.ku == pytest.approx(TABLE_3_2.k3 / TABLE_3_2.ku - 0.25 * 0.25)
    broom = apply_payload(TABLE_3_2, PAYLOADS['broom'])
    j_broom = 0.45 * (1.2**2 / 12 + 0.30**2) + 0.55 * (0.15**2 / 12 + 0.975**2)
    assert broom.inertia == pytest.approx(j + j_broom)
    assert broom.k3 / broom.ku == pytest.approx(TABLE_3_2.k3 / TABLE_3_2.ku + 0.45 * 0.30 + 0.55 * 0.975)
    # Friction torques a = k1 J and b = k2 J are unchanged by the load.
    assert broom.k1 / broom.ku == pytest.approx(TABLE_3_2.k1 / TABLE_3_2.ku)
    assert broom.k2 / broom.ku == pytest.approx(TABLE_3_2.k2 / TABLE_3_2.ku)


def test_parameter_files(tmp_path) -> None:
    flat = tmp_path / 'flat.yaml'
    save_joint6_params(TABLE_3_2, flat, comment='round trip')
    assert load_joint6_params(flat) == TABLE_3_2
    ros = tmp_path / 'ros.yaml'
    ros.write_text(yaml.safe_dump({'pbrc_node': {'ros__parameters': {**TABLE_3_2.as_dict(), 'K': 2.0}}}))
    assert load_joint6_params(ros) == TABLE_3_2
    for text, message in (('k1: 1\nk2: 1\n', 'no mapping'), ('k1: .nan\nk2: 1\nk3: 1\nk4: 1\nku: 1\n', 'finite'),
                          ('k1: a\nk2: 1\nk3: 1\nk4: 1\nku: 1\n', 'must be a number'), ('k1: [', 'not valid YAML')):
        bad = tmp_path / 'bad.yaml'
        bad.write_text(text)
        with pytest.raises(ValueError, match=message):
            load_joint6_params(bad)
    with pytest.raises(ValueError, match='cannot read'):
        load_joint6_params(tmp_path / 'missing.yaml')
    assert TABLE_3_2.replace(k2=-1.0, ku=0.0).physical_problems() and not TABLE_3_2.physical_problems()
    with pytest.raises(ValueError, match='unphysical'):
        build_joint6_simulator(Joint6SimConfig(params=TABLE_3_2.replace(ku=-0.5)))


def test_irb_model_does_not_import_ros(run_process) -> None:
    import sys

    code = 'import sys, irb_model, irb_model.trajectories; print(any(m.startswith("rclpy") for m in sys.modules))'
    result = run_process([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == 'False'
