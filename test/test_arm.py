"""The six-joint model (irb_model.arm on Pinocchio) for every robot description, against the maths."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from irb_model.arm import LoadData, load_urdf
from irb_model.arm_plant import ArmPlant, joint6_parameters
from irb_model.description import DescriptionError, parse_description
from irb_model.integrator import rk4_step
from irb_model.robots import list_robots, load_robot, robot_description
from irb_model.urdf import description_urdf, joint_origins

ROBOTS = ('irb140', 'irb1600_6_12', 'irb1600_10_145', 'irb4600_60_205', 'irb4600_40_255')
RNG = np.random.default_rng(20261215)


@pytest.fixture(scope='module', params=ROBOTS)
def arm(request):
    return load_robot(request.param)


def random_states(arm, count: int, scale: float = 2.0) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    low, high = arm.limits['lower'], arm.limits['upper']
    return [(RNG.uniform(low, high), RNG.uniform(-scale, scale, arm.n), RNG.uniform(-scale, scale, arm.n))
            for _ in range(count)]


def dh_frames(q: np.ndarray, dh: dict) -> list[np.ndarray]:
    """Standard DH of irb-robots.md: theta offsets (0, -90, 0, 0, 180, 0) deg, alpha (-90, 0, -90, 90, 90, 0) deg,
    d = (d1, 0, 0, d4, 0, d6), a = (a1, a2, a3, 0, 0, 0); frames 0..6 in base_link."""
    offset, alpha = np.radians([0, -90, 0, 0, 180, 0]), np.radians([-90, 0, -90, 90, 90, 0])
    d, a = [dh['d1'], 0, 0, dh['d4'], 0, dh['d6']], [dh['a1'], dh['a2'], dh['a3'], 0, 0, 0]
    frames = [np.eye(4)]
    for i in range(6):
        t, ca, sa = q[i] + offset[i], math.cos(alpha[i]), math.sin(alpha[i])
        ct, st = math.cos(t), math.sin(t)
        frames.append(frames[-1] @ np.array([[ct, -st * ca, st * sa, a[i] * ct], [st, ct * ca, -ct * sa, a[i] * st],
                                             [0, sa, ca, d[i]], [0, 0, 0, 1]]))
    return frames


def test_the_five_robots_are_listed() -> None:
    assert set(ROBOTS) <= set(list_robots())


def test_kinematics_reproduce_the_dh_model_and_the_ros_industrial_joint_origins(arm) -> None:
    """DH frame 6 is tool0; every joint origin lies on the DH axis z_(i-1), turning the same way."""
    dh = dict(robot_description(arm.name).dh)
    for q, _, _ in random_states(arm, 20):
        frames = dh_frames(q, dh)
        assert np.allclose(arm.forward_kinematics(q, 'tool0'), frames[6], atol=1e-12)
        arm.forward_kinematics(q)  # fills data.oMi
        for i in range(6):
            placement = arm.data.oMi[i + 1]
            axis = placement.rotation @ np.eye(3)[[2, 1, 1, 0, 1, 0][i]]
            z, origin = frames[i][:3, 2], frames[i][:3, 3]
            assert np.allclose(axis, z, atol=1e-12), f'joint_{i + 1} axis'
            offset = placement.translation - origin
            assert np.linalg.norm(offset - (offset @ z) * z) < 1e-12, f'joint_{i + 1} origin off its axis'
    assert joint_origins(dh)[0] == (0.0, 0.0, dh['d1'])


def test_mass_matrix_is_symmetric_positive_definite_and_dm_dt_minus_2c_is_skew(arm) -> None:
    h = 1e-6
    for q, qd, _ in random_states(arm, 10):
        mass = arm.mass_matrix(q)
        assert np.array_equal(mass, mass.T) and np.linalg.eigvalsh(mass)[0] > 0
        # dM/dt along q(t) = q + qd t by central differences (error O(h^2 |qd|^3 M''')), against 2C.
        m_dot = (arm.mass_matrix(q + h * qd) - arm.mass_matrix(q - h * qd)) / (2 * h)
        skew = m_dot - 2 * arm.coriolis_matrix(q, qd)
        assert np.max(np.abs(skew + skew.T)) < 1e-6 * max(1.0, np.max(np.abs(mass)))


def test_inverse_dynamics_is_the_regressor_times_the_parameters_and_forward_dynamics_inverts_it(arm) -> None:
    parameters = arm.inertial_parameters()
    for q, qd, qdd in random_states(arm, 20):
        rigid = arm.inverse_dynamics(q, qd, qdd, rigid_body_only=True)
        scale = 1.0 + np.max(np.abs(rigid))
        assert np.allclose(arm.regressor(q, qd, qdd) @ parameters, rigid, rtol=0, atol=1e-10 * scale)
        assert np.allclose(arm.mass_matrix(q, rigid_body_only=True) @ qdd + arm.coriolis_matrix(q, qd) @ qd
                           + arm.gravity(q), rigid, rtol=0, atol=1e-10 * scale)
        full = arm.inverse_dynamics(q, qd, qdd)
        assert np.allclose(full, rigid + arm.drives.armature @ qdd + arm.friction(qd), rtol=0, atol=1e-10 * scale)
        assert np.allclose(arm.forward_dynamics(q, qd, full), qdd, rtol=0, atol=1e-9 * (1 + np.max(np.abs(qdd))))


def test_every_link_is_physically_realisable_and_the_masses_add_up(arm) -> None:
    description = robot_description(arm.name)
    assert description.nominal_dynamics
    assert all(not body.problems() for body in description.links)
    total = sum(body.mass for body in description.links) + description.base_mass
    assert total == pytest.approx(description.catalogue_mass, rel=1e-9)


def test_energy_is_conserved_without_friction_or_input(arm) -> None:
    """RK4's local error is O((omega dt)^5) of the motion's scale; over N steps the energy drifts at most about
    N (omega dt)^5 / 120 of the energy scale (the integrator bound of test_model), omega = the fastest rate in the
    motion (gravity stiffness of M^-1 dg/dq, or the largest joint speed)."""
    free = ArmPlant(arm.with_drives(coulomb=np.zeros(arm.n), viscous=np.zeros(arm.n),
                                    stribeck_static=np.zeros(arm.n)), end_stops=False)
    q, qd = np.zeros(arm.n), np.full(arm.n, 0.5)
    dt, steps = 1e-3, 1000
    stiffness = np.array([(free.arm.gravity(q + 1e-6 * e) - free.arm.gravity(q - 1e-6 * e)) / 2e-6
                          for e in np.eye(arm.n)]).T
    omega = max(math.sqrt(max(np.abs(np.linalg.eigvals(np.linalg.solve(free.arm.mass_matrix(q), stiffness))))),
                1.0)
    start = sum(free.arm.energy(q, qd))
    scale = abs(start) + sum(abs(e) for e in free.arm.energy(q, qd))
    worst = 0.0
    for _ in range(steps):
        q, qd = rk4_step(free.acceleration, q, qd, np.zeros(arm.n), dt)
        worst = max(worst, abs(sum(free.arm.energy(q, qd)) - start))
        omega = max(omega, float(np.max(np.abs(qd))))
    assert worst <= steps * (omega * dt) ** 5 / 120 * scale * 10, (worst, omega)


def test_base_parameters_by_the_rank_of_the_regressor(arm) -> None:
    """10 n standard parameters; with gravity along axis 1 link 1 shows only its inertia about that axis (9 lost)
    and every later revolute link regroups 3 into its predecessor: 60 - 9 - 5 x 3 = 36 (Khalil and Bennis). With
    gravity across axis 1 (wall mounting) link 1's two first moments across the axis show too: 38."""
    def rank(model) -> int:
        rows = np.vstack([model.regressor(q, qd, qdd) for q, qd, qdd in random_states(model, 40)])
        values = np.linalg.svd(rows, compute_uv=False)
        return int(np.sum(values > 1e-9 * values[0]))

    assert rank(arm) == 36
    assert rank(arm.with_gravity((9.81, 0.0, 0.0))) == 38


def test_urdf_export_loads_back_with_the_same_dynamics(arm) -> None:
    again = load_urdf(arm.urdf(), arm.name)
    assert again.joint_names == arm.joint_names
    for q, qd, qdd in random_states(arm, 5):
        assert np.array_equal(again.inverse_dynamics(q, qd, qdd), arm.inverse_dynamics(q, qd, qdd))
    for key in ('lower', 'upper', 'velocity', 'effort'):
        assert np.array_equal(again.limits[key], arm.limits[key])


def test_payload_and_gravity_vector() -> None:
    arm = load_robot('irb140')
    q = np.zeros(6)
    load = LoadData(5.0, (0.1, 0.0, 0.0))
    loaded = arm.with_payload(load)
    # 5 kg 0.1 m beyond the flange at the zero pose: its weight pulls the forearm down, a moment of
    # x m g about +y (r x F with r along +x, F along -z) which joint 3 (axis +y) holds with -x m g
    flange = arm.forward_kinematics(q, 'flange')[:3, 3]
    lever = (flange + np.array([0.1, 0.0, 0.0]))[0] - arm.forward_kinematics(q, 'link_3')[:3, 3][0]
    extra = loaded.gravity(q) - arm.gravity(q)
    assert extra[2] == pytest.approx(-5.0 * 9.81 * lever, rel=1e-12)
    ceiling = arm.with_gravity((0.0, 0.0, 9.81))
    assert np.allclose(ceiling.gravity(q), -arm.gravity(q), atol=1e-12)


def test_the_thesis_model_is_joint_6_of_the_arm_with_q1_to_q5_zero() -> None:
    """Eq. 3.11 holds exactly for joint 6 of the IRB 140 model at q1..q5 = 0 (Stribeck off), with the mapping of
    joint6_parameters, for every payload of the description."""
    description = robot_description('irb140')
    for payload in [None, *description.payloads]:
        arm = load_robot('irb140', payload=payload).with_drives(stribeck_static=np.zeros(6))
        theta = joint6_parameters(arm)
        inertia = 1.0 / theta.ku
        for _ in range(50):
            q6, qd6, qdd6 = RNG.uniform(-3, 3, 3)
            q, qd, qdd = (np.array([0, 0, 0, 0, 0, x]) for x in (q6, qd6, qdd6))
            expected = inertia * (qdd6 + theta.k1 * np.sign(qd6) + theta.k2 * qd6
                                  + theta.k3 * theta.g * math.sin(q6) + theta.k4 * theta.g * math.cos(q6))
            assert arm.inverse_dynamics(q, qd, qdd)[5] == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_descriptions_refuse_unrealisable_links() -> None:
    data = {'name': 'bad', 'dh': {'d1': 0.3, 'a1': 0.1, 'a2': 0.4, 'a3': 0.0, 'd4': 0.4, 'd6': 0.1},
            'joints': [{'name': f'joint_{i}', 'lower_deg': -90, 'upper_deg': 90, 'velocity_deg': 100, 'effort': 10}
                       for i in range(1, 7)],
            'links': [{'name': f'link_{i}', 'mass': 1.0, 'com': [0, 0, 0], 'inertia': [1, 1, 1, 0, 0, 0]}
                      for i in range(1, 7)]}
    parse_description(data, 'ok.yaml')
    data['links'][2]['inertia'] = [1.0, 1.0, 3.0, 0, 0, 0]  # izz > ixx + iyy: no such body
    with pytest.raises(DescriptionError, match=r'links\[2\]: not physically realisable: .*triangle'):
        parse_description(data, 'bad.yaml')


def test_jacobian_is_the_derivative_of_forward_kinematics() -> None:
    arm = load_robot('irb140')
    h = 1e-6
    for q, qd, _ in random_states(arm, 5):
        jacobian = arm.jacobian(q, 'tool0')
        ahead, behind = arm.forward_kinematics(q + h * qd), arm.forward_kinematics(q - h * qd)
        linear = (ahead[:3, 3] - behind[:3, 3]) / (2 * h)
        spin = (ahead[:3, :3] - behind[:3, :3]) / (2 * h) @ arm.forward_kinematics(q)[:3, :3].T  # [w]x
        angular = np.array([spin[2, 1], spin[0, 2], spin[1, 0]])
        assert np.allclose(jacobian @ qd, np.concatenate([linear, angular]), atol=1e-7)


def test_a_coupled_wrist_transmission_reflects_the_rotors_through_it() -> None:
    """motor angle = diag(n) C q: the rotors add A = (diag(n) C)^T diag(J_m) (diag(n) C) to M, a full block for a
    coupled wrist; forward dynamics still inverts inverse dynamics, and the URDF carries the coupling."""
    description = robot_description('irb140')
    coupling = np.eye(6)
    coupling[4, 3] = coupling[5, 3] = coupling[5, 4] = 1.0 / 50.0  # axes 5 and 6 turn when 4 (and 5) turn
    coupled = load_urdf(description_urdf(dataclasses.replace(description, transmission=coupling)), 'coupled')
    plain = load_robot('irb140')
    gear = np.array([j.gear_ratio for j in description.joints])
    rotor = np.array([j.rotor_inertia for j in description.joints])
    transmission = gear[:, None] * coupling
    armature = transmission.T @ np.diag(rotor) @ transmission
    assert not coupled.has_diagonal_armature and armature[3, 5] != 0.0
    for q, qd, qdd in random_states(coupled, 5):
        assert np.allclose(coupled.mass_matrix(q), plain.mass_matrix(q, rigid_body_only=True) + armature,
                           rtol=0, atol=1e-12)
        tau = coupled.inverse_dynamics(q, qd, qdd)
        assert np.allclose(coupled.forward_dynamics(q, qd, tau), qdd, rtol=0, atol=1e-9)
    again = load_urdf(coupled.urdf(), 'again')
    assert np.array_equal(again.drives.coupling, coupling)


def test_irb_robot_command(tmp_path, run_process) -> None:
    import subprocess
    import sys
    from pathlib import Path

    exe = str(Path(sys.executable).parent / 'irb-robot')

    def run(*args: str) -> subprocess.CompletedProcess:
        return run_process([exe, *args], capture_output=True, text=True, timeout=60)

    assert run('list').stdout.split() == sorted(ROBOTS)
    shown = run('show', 'irb140')
    assert shown.returncode == 0 and 'NOMINAL' in shown.stdout and 'joint 6 with q1..q5 = 0' in shown.stdout
    out = tmp_path / 'irb4600.urdf'
    assert run('urdf', 'irb4600_60_205', '--out', str(out)).returncode == 0
    again, reference = load_robot(str(out)), load_robot('irb4600_60_205')
    q = np.array([0.1, -0.2, 0.3, -0.4, 0.5, -0.6])
    assert np.array_equal(again.inverse_dynamics(q, q, q), reference.inverse_dynamics(q, q, q))
    missing = run('show', 'irb9999')
    assert missing.returncode == 2 and missing.stderr.startswith('irb-robot: unknown robot') and (
        len(missing.stderr.splitlines()) == 1)


@pytest.mark.parametrize(('name', 'a2'), [('irb1600_6_12', 0.475), ('irb1600_10_145', 0.7)])
def test_irb1600_uses_the_ros_industrial_joint_origins_with_the_same_dynamics(name: str, a2: float) -> None:
    """abb_irb1600_support's joint origins (read from its irb1600_6_12 and irb1600_10_145 URDFs); moving the
    frames along their axes moves no body: the dynamics equal those of the rule's frames to round-off."""
    ros_industrial = [(0, 0, 0), (0.15, 0, 0.4865), (0, 0, a2), (0.3, 0, 0), (0.3, 0, 0), (0.065, 0, 0)]
    arm = load_robot(name)
    origins = [arm.model.jointPlacements[j].translation for j in range(1, 7)]
    assert np.allclose(origins, ros_industrial, atol=1e-12)
    description = robot_description(name)
    rule = load_urdf(description_urdf(dataclasses.replace(description, joint_origins=())), 'rule')
    for q, qd, qdd in random_states(arm, 10):
        scale = 1.0 + np.max(np.abs(rule.inverse_dynamics(q, qd, qdd)))
        assert np.allclose(arm.inverse_dynamics(q, qd, qdd), rule.inverse_dynamics(q, qd, qdd), rtol=0,
                           atol=1e-10 * scale)
        assert np.allclose(arm.forward_kinematics(q), rule.forward_kinematics(q), atol=1e-12)
