"""irb-bag import (irb_bags.csv_import): CSV joint logs into bags. The standard form round trip is exact; the
motor-side conversion is checked against the transmission's algebra written out by hand; the real Stäubli TX40
run (data/tx40) imports with the README's numbers; every bad input is one line naming the file and data row."""

from __future__ import annotations

import hashlib
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from irb_bags import cli as bag_cli
from irb_bags import read_arm_run
from irb_bags.csv_import import CsvError, joint_csv, motor_csv, motor_to_joint, parse_offsets, read_table
from irb_model.robots import load_robot

ROOT = Path(__file__).resolve().parent.parent
TX40 = ROOT / 'data' / 'tx40'
TX40_URDF = TX40 / 'tx40.urdf'
TX40_GEAR = (32.0, 32.0, 45.0, -48.0, 45.0, 32.0)
NS = 1_000_000_000


def run_cli(*args: str, capsys) -> tuple[int, str, str]:
    try:
        code = bag_cli.main([str(a) for a in args])
    except SystemExit as exit_:  # usage errors: argparse exits
        code = exit_.code
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def write_csv(path: Path, header: list[str], rows) -> Path:
    lines = [','.join(header)] + [','.join(cell if isinstance(cell, str) else repr(float(cell)) for cell in row)
                                  for row in rows]
    path.write_text('\n'.join(lines) + '\n')
    return path


def raw_tx40() -> tuple[np.ndarray, np.ndarray]:
    """The TX40 motor angles and torques as the files hold them (45000 x 6), read independently of bag_import."""
    return tuple(np.loadtxt(TX40 / name, delimiter=',', skiprows=1) for name in ('pos_read_data.csv',
                                                                                  'curr_data.csv'))


def tx40_import(out: Path, capsys, offsets: str = '0,-pi/2,pi/2,0,0,0') -> tuple[int, str, str]:
    return run_cli('import', '--positions', TX40 / 'pos_read_data.csv', '--torques', TX40 / 'curr_data.csv',
                   '--motor-side', '--robot', TX40_URDF, '--rate', '5000', f'--offsets={offsets}', '--out', out,
                   capsys=capsys)


def test_the_import_is_ros_free(run_process) -> None:
    code = ('import sys, irb_bags.csv_import as m; m.motor_csv; import irb_model.robots; '
            'sys.exit("rclpy" in sys.modules)')
    assert run_process([sys.executable, '-c', code], timeout=60).returncode == 0


# -- the standard form ------------------------------------------------------------------------------------------
def test_standard_round_trip_is_exact(tmp_path, capsys) -> None:
    rng = np.random.default_rng(0)
    n = 400
    t = 12.5 + np.arange(n) / 250.0
    q, qd, tau = rng.normal(size=(3, n, 3)) * np.array([1.0, 4.0, 30.0])[:, None, None]
    joints = ['shoulder', 'elbow', 'wrist']
    # Columns in any order and case; repr() writes every double so that it parses back to the same bits.
    header = ['TAU_wrist', 'time', 'q_shoulder', 'qd_shoulder', 'q_elbow', 'qd_elbow', 'tau_shoulder', 'Q_wrist',
              'qd_wrist', 'tau_elbow']
    columns = {'TAU_wrist': tau[:, 2], 'time': t, 'q_shoulder': q[:, 0], 'qd_shoulder': qd[:, 0],
               'q_elbow': q[:, 1], 'qd_elbow': qd[:, 1], 'tau_shoulder': tau[:, 0], 'Q_wrist': q[:, 2],
               'qd_wrist': qd[:, 2], 'tau_elbow': tau[:, 1]}
    csv_file = write_csv(tmp_path / 'log.csv', header, np.column_stack([columns[h] for h in header]))
    code, out, err = run_cli('import', csv_file, '--out', tmp_path / 'bag', capsys=capsys)
    assert code == 0 and err == '', err
    assert out.splitlines()[-1] == (f'imported 400 samples of 3 joints (shoulder, elbow, wrist), {399 / 250:.4f} s '
                                    f'at 250 Hz, with velocities, from {csv_file}: {tmp_path / "bag"}; stamps uniform '
                                    '(400 samples every 4 ms)')
    run = read_arm_run(tmp_path / 'bag')
    assert run.joints == tuple(joints)
    assert np.array_equal(run.q, q) and np.array_equal(run.qd, qd) and np.array_equal(run.effort, tau)
    assert np.array_equal(np.round(run.t * NS), np.round(t * NS)) and run.rate == pytest.approx(250.0)
    # --joints picks and orders; the other joints' columns are ignored.
    code, _, err = run_cli('import', csv_file, '--out', tmp_path / 'two', '--joints', 'wrist,shoulder',
                           capsys=capsys)
    assert code == 0, err
    two = read_arm_run(tmp_path / 'two')
    assert two.joints == ('wrist', 'shoulder') and np.array_equal(two.effort, tau[:, [2, 0]])


def test_standard_form_without_velocities(tmp_path) -> None:
    t = np.arange(5) * 0.001
    rows = np.column_stack([t, t * 2, t * 3, -t, -2 * t])
    samples = joint_csv(write_csv(tmp_path / 'log.csv', ['time', 'q_a', 'q_b', 'tau_a', 'tau_b'], rows))
    assert samples.qd is None and samples.joint_names == ('a', 'b')
    run = read_arm_run(samples.write(tmp_path / 'bag'), require_velocity=False)
    assert run.qd is None and np.array_equal(run.q, rows[:, 1:3]) and np.array_equal(run.effort, rows[:, 3:])


# -- the motor-side conversion ----------------------------------------------------------------------------------
def test_the_tx40_description_knows_its_transmission(run_process) -> None:
    arm = load_robot(TX40_URDF)
    expected = np.eye(6)
    expected[5, 4] = 1.0  # qm6 = 32 (q5 + q6)
    assert arm.joint_names == tuple(f'joint_{k}' for k in range(1, 7))
    assert np.array_equal(arm.drives.gear_ratio, TX40_GEAR) and np.array_equal(arm.drives.coupling, expected)
    # tau = (diag(N) C)^T taum: tau5 = 45 taum5 + 32 taum6 (the README's Rtau), every other joint N_i taum_i.
    transmission = np.diag(arm.drives.gear_ratio) @ arm.drives.coupling
    taum = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    assert np.array_equal(transmission.T @ taum, [32.0, 64.0, 135.0, -192.0, 45 * 5 + 32 * 6, 192.0])
    # The file is what tools/tx40_description.py writes from the vendored files (and they are unchanged).
    check = run_process([sys.executable, str(ROOT / 'tools' / 'tx40_description.py'), '--check'],
                        capture_output=True, text=True, timeout=60)
    assert check.returncode == 0, check.stdout + check.stderr
    for line in (TX40 / 'SHA256SUMS').read_text().splitlines():
        digest, name = line.split()
        assert hashlib.sha256((TX40 / name).read_bytes()).hexdigest() == digest, name


def test_motor_side_conversion_is_the_transmission_inverted(tmp_path) -> None:
    # Known joint motion and torques; the motor side written out by hand from qm = diag(N) C q and
    # tau = (diag(N) C)^T taum.
    rng = np.random.default_rng(1)
    n = 200
    q = np.cumsum(rng.normal(scale=0.01, size=(n, 6)), axis=0)
    tau = rng.normal(scale=20.0, size=(n, 6))
    n1, n2, n3, n4, n5, n6 = TX40_GEAR
    qm = np.column_stack([n1 * q[:, 0], n2 * q[:, 1], n3 * q[:, 2], n4 * q[:, 3], n5 * q[:, 4],
                          n6 * (q[:, 4] + q[:, 5])])
    taum6 = tau[:, 5] / n6
    taum = np.column_stack([tau[:, 0] / n1, tau[:, 1] / n2, tau[:, 2] / n3, tau[:, 3] / n4,
                            (tau[:, 4] - n6 * taum6) / n5, taum6])
    offsets = np.array([0.0, -math.pi / 2, math.pi / 2, 0.0, 0.0, 0.1])
    header = [f'Joint_{k}' for k in range(1, 7)]
    positions = write_csv(tmp_path / 'pos.csv', header, qm)
    torques = write_csv(tmp_path / 'tau.csv', header[::-1], taum[:, ::-1])  # columns in any order
    samples = motor_csv(positions, torques, str(TX40_URDF), 1000.0, offsets)
    assert samples.joint_names == tuple(f'joint_{k}' for k in range(1, 7)) and samples.qd is None
    assert np.allclose(samples.q, q + offsets, rtol=0, atol=1e-12)
    assert np.allclose(samples.effort, tau, rtol=0, atol=1e-12)
    assert np.array_equal(samples.t, np.arange(n) / 1000.0)
    # Power balance: the motors' power is the joints' power, sample by sample.
    qmd, qd = np.gradient(qm, axis=0), np.gradient(samples.q, axis=0)
    assert np.allclose((taum * qmd).sum(axis=1), (samples.effort * qd).sum(axis=1), rtol=1e-10, atol=1e-10)
    # An uncoupled robot by name: q = qm / N, tau = N taum.
    arm = load_robot('irb140')
    gear = arm.drives.gear_ratio
    q_plain, tau_plain = motor_to_joint(qm, taum, np.diag(gear) @ arm.drives.coupling)
    assert np.allclose(q_plain, qm / gear, rtol=1e-14, atol=0) and np.allclose(tau_plain, taum * gear, rtol=1e-14)


def test_offsets_take_multiples_of_pi() -> None:
    assert np.array_equal(parse_offsets('0, -pi/2,pi/2, 2*pi, -0.5*pi, 1.25'),
                          [0.0, -math.pi / 2, math.pi / 2, 2 * math.pi, -0.5 * math.pi, 1.25])
    for bad in ('0,pi/0', '0,x', '0,,1', 'nan', '1e400'):
        with pytest.raises(CsvError, match='offsets'):
            parse_offsets(bad)


# -- the real TX40 run -----------------------------------------------------------------------------------------
def test_the_real_tx40_run_imports(tmp_path, capsys) -> None:
    code, out, err = tx40_import(tmp_path / 'tx40', capsys)  # its speed: `make bench`, section 7
    assert code == 0 and err == '', err
    assert out.splitlines()[-1].startswith('imported 45000 samples of 6 joints (joint_1 .. joint_6), 8.9998 s at '
                                           '5000 Hz, no velocities')
    run = read_arm_run(tmp_path / 'tx40', require_velocity=False)
    qm, taum = raw_tx40()
    assert len(run) == 45000 and run.qd is None and run.rate == pytest.approx(5000.0, rel=1e-12)
    assert np.array_equal(np.round(run.t * NS).astype(np.int64), np.arange(45000) * 200_000)  # 0.2 ms steps
    # The README: zero offsets q2 - pi/2, q3 + pi/2 put the start pose at the URDF's zero of joints 2 and 3.
    assert abs(run.q[0, 1]) < 1e-4 and abs(run.q[0, 2]) < 1e-4, run.q[0]
    assert abs(qm[0, 1] / 32 - math.pi / 2) < 1e-4 and abs(qm[0, 2] / 45 + math.pi / 2) < 1e-4
    # Positions: q_i = qm_i / N_i, q6 = qm6/32 - qm5/45; torques: tau5 = 45 taum5 + 32 taum6, tau_i = N_i taum_i.
    offsets = np.array([0.0, -math.pi / 2, math.pi / 2, 0.0, 0.0, 0.0])
    q_expected = qm / np.array(TX40_GEAR)
    q_expected[:, 5] = qm[:, 5] / 32 - qm[:, 4] / 45
    assert np.allclose(run.q, q_expected + offsets, rtol=0, atol=1e-13)
    tau_expected = taum * np.array(TX40_GEAR)
    tau_expected[:, 4] = 45 * taum[:, 4] + 32 * taum[:, 5]
    assert np.allclose(run.effort, tau_expected, rtol=1e-15, atol=1e-13)
    assert np.array_equal(run.effort[:, [0, 1, 2, 3, 5]], tau_expected[:, [0, 1, 2, 3, 5]])  # one product each
    # An independent read of the files agrees with bag_import's parser bit for bit.
    assert np.array_equal(read_table(TX40 / 'pos_read_data.csv').data, qm)


# -- errors: one line naming the file and the data row ---------------------------------------------------------
GOOD_HEADER = ['time', 'q_a', 'q_b', 'tau_a', 'tau_b']


def good_rows(n: int = 4) -> list[list[str]]:
    return [[f'{0.01 * k:.2f}', '0.5', '-0.5', '2', '3'] for k in range(n)]


def with_cell(row: int, column: int, value: str) -> list[list[str]]:
    rows = good_rows()
    rows[row - 1][column] = value  # row: 1-based data row
    return rows


STANDARD_ERRORS = [  # header, rows, extra arguments, the message after 'irb-bag: FILE: '
    (GOOD_HEADER, with_cell(3, 2, 'abc'), [], r"data row 3 \(line 4\), column q_b: 'abc' is not a number"),
    (GOOD_HEADER, with_cell(2, 3, ''), [], r"data row 2 \(line 3\), column tau_a: '' is not a number"),
    (GOOD_HEADER, with_cell(4, 1, 'nan'), [], r'data row 4 \(line 5\), column q_a: nan is not a finite number'),
    (GOOD_HEADER, with_cell(2, 4, '-inf'), [], r'data row 2 \(line 3\), column tau_b: -inf is not a finite number'),
    (GOOD_HEADER, with_cell(3, 0, 'NaN'), [], r'data row 3 \(line 4\), column time: NaN is not a finite number'),
    (GOOD_HEADER, with_cell(3, 0, '0.01'), [], r"data row 3 \(line 4\), column time: time 0.01 s is not after the "
                                               r"previous row's 0.01 s"),
    (GOOD_HEADER, with_cell(4, 0, '0.005'), [], r'data row 4 \(line 5\), column time: time 0.005 s is not after'),
    (GOOD_HEADER, with_cell(1, 0, '-1'), [], r'data row 1 \(line 2\), column time: time -1.0 s is negative'),
    (GOOD_HEADER, good_rows()[:2] + [['0.02', '1', '2', '3']] + good_rows()[3:], [],
     r'data row 3 \(line 4\) has 4 cells, the header 5'),
    (GOOD_HEADER, good_rows()[:1] + [['']] + good_rows()[1:], [], r'data row 2 \(line 3\) is empty'),
    (GOOD_HEADER, good_rows()[:1], [], r'1 data row\(s\), a run needs at least 2'),
    (['time', 'q_a', 'q_b', 'tau_a'], [r[:4] for r in good_rows()], [], 'no column tau_b$'),
    (['q_a', 'q_b', 'tau_a', 'tau_b'], [r[1:] for r in good_rows()], [], r'no column time \(columns: q_a, q_b'),
    (GOOD_HEADER + ['qd_a'], [r + ['0'] for r in good_rows()], [],
     r'no column qd_b \(qd_ columns are optional, but for every joint or none\)'),
    (GOOD_HEADER + ['torque_a'], [r + ['0'] for r in good_rows()], [],
     'column torque_a is none of time, q_<joint>, qd_<joint>, tau_<joint>'),
    (GOOD_HEADER + ['Q_A'], [r + ['0'] for r in good_rows()], [], 'column Q_A appears twice in the header'),
    (GOOD_HEADER, good_rows(), ['--joints', 'a,c'], 'no column q_c'),
]


@pytest.mark.parametrize(('header', 'rows', 'extra', 'message'), STANDARD_ERRORS)
def test_standard_form_errors_are_one_line_with_the_row(header, rows, extra, message, tmp_path, capsys) -> None:
    csv_file = write_csv(tmp_path / 'log.csv', header, rows)
    code, _, err = run_cli('import', csv_file, '--out', tmp_path / 'bag', *extra, capsys=capsys)
    assert code == 2 and err.count('\n') == 1, err
    assert err.startswith(f'irb-bag: {csv_file}: '), err
    assert re.search(message, err), (message, err)
    assert not (tmp_path / 'bag').exists()


def test_a_missing_or_empty_file_is_one_line(tmp_path, capsys) -> None:
    code, _, err = run_cli('import', tmp_path / 'none.csv', '--out', tmp_path / 'bag', capsys=capsys)
    assert code == 2 and err == f'irb-bag: {tmp_path / "none.csv"}: no such file\n'
    (tmp_path / 'empty.csv').write_text('\n\n')
    code, _, err = run_cli('import', tmp_path / 'empty.csv', '--out', tmp_path / 'bag', capsys=capsys)
    assert code == 2 and err == f'irb-bag: {tmp_path / "empty.csv"}: empty, expected a header row and data rows\n'


def motor_files(root: Path, positions_rows: int = 5, torques_rows: int = 5, torques_header=None,
                bad_torque: tuple[int, int, str] | None = None) -> tuple[Path, Path]:
    header = [f'Joint_{k}' for k in range(1, 7)]
    rows = [[repr(0.1 * k + j) for j in range(6)] for k in range(max(positions_rows, torques_rows))]
    torques_header = torques_header or header
    torque_rows = [list(row[:len(torques_header)]) for row in rows[:torques_rows]]
    if bad_torque is not None:
        row, column, value = bad_torque
        torque_rows[row - 1][column] = value
    return (write_csv(root / 'pos.csv', header, rows[:positions_rows]),
            write_csv(root / 'tau.csv', torques_header, torque_rows))


@pytest.mark.parametrize(('case', 'message'), [
    ('short torques', r'{pos}: data row 5 has no partner: {pos} has 5 data rows, {tau} 4'),
    ('nan torque', r"{tau}: data row 3 \(line 4\), column Joint_5: nan is not a finite number"),
    ('text torque', r"{tau}: data row 2 \(line 3\), column Joint_1: '1,5' is not a number"),
    ('missing joint', r'{tau}: no column for joint_6 \(columns: joint_1, '),
    ('extra column', r'{tau}: column time is not a joint of .*tx40.urdf \(joints: joint_1, '),
    ('missing file', r'{tmp}/nothing.csv: no such file'),
    ('offsets count', r'offsets: 2 values for the 6 joints of .*tx40.urdf'),
])
def test_motor_side_errors_are_one_line(case, message, tmp_path, capsys) -> None:
    options = {'short torques': {'torques_rows': 4}, 'nan torque': {'bad_torque': (3, 4, 'nan')},
               'text torque': {'bad_torque': (2, 0, '"1,5"')},
               'missing joint': {'torques_header': [f'joint_{k}' for k in range(1, 6)]},
               'extra column': {'torques_header': ['time'] + [f'Joint_{k}' for k in range(2, 7)]}}.get(case, {})
    positions, torques = motor_files(tmp_path, **options)
    if case == 'missing file':
        torques = tmp_path / 'nothing.csv'
    offsets = ['--offsets', '0,0'] if case == 'offsets count' else []
    code, _, err = run_cli('import', '--positions', positions, '--torques', torques, '--motor-side', '--robot',
                           TX40_URDF, '--rate', '1000', *offsets, '--out', tmp_path / 'bag', capsys=capsys)
    assert code == 2 and err.count('\n') == 1 and err.startswith('irb-bag: '), err
    expected = message.format(pos=positions, tau=torques, tmp=tmp_path)
    assert re.search(expected, err), (expected, err)
    assert not (tmp_path / 'bag').exists()


@pytest.mark.parametrize(('arguments', 'message'), [
    (['--motor-side', '--robot', 'irb140'], '--motor-side needs --rate'),
    (['--motor-side', '--rate', '5000'], '--motor-side needs --robot'),
    ([], '--positions belongs to the motor-side form: add --motor-side'),
    (['--motor-side', '--robot', 'irb140', '--rate', '5000', '--joints', 'a'], '--motor-side reads --positions'),
])
def test_usage_errors_exit_2_with_one_line(arguments, message, tmp_path, capsys) -> None:
    positions, torques = motor_files(tmp_path)
    code, out, err = run_cli('import', '--positions', positions, '--torques', torques, *arguments, '--out',
                             tmp_path / 'bag', capsys=capsys)
    assert code == 2 and out == '' and err.count('\n') == 1 and message in err, err


def test_bad_rate_and_robot_are_one_line(tmp_path, capsys) -> None:
    positions, torques = motor_files(tmp_path)
    for robot, rate, message in ((str(TX40_URDF), '0', 'rate 0.0 Hz: must be a finite number > 0'),
                                 ('irb9999', '100', "robot irb9999: unknown robot 'irb9999'")):
        code, _, err = run_cli('import', '--positions', positions, '--torques', torques, '--motor-side', '--robot',
                               robot, '--rate', rate, '--out', tmp_path / 'bag', capsys=capsys)
        assert code == 2 and err.count('\n') == 1 and message in err, err
