"""Safety of the offline tools (ROS-free; the CLIs in-process or as processes): header stamps that fit exactly or
are refused, times in the wrong unit, a singular transmission; outputs written whole or not at all on a full
disk (irb_common.outputs); the causes of a too short record and every output checked before the work.

A full disk is made real with RLIMIT_FSIZE in the child process (resource.setrlimit before exec): every write
past the limit fails with EFBIG as a full device fails with ENOSPC (Python ignores SIGXFSZ), without root,
a tmpfs or a mock. The limit is far below the output's size and above everything else the child writes.
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from fault_table import record

from irb_bags import (
    JOINT_STATES,
    MAX_STAMP_NS,
    BagError,
    header_stamp_ns,
    read_arm_run,
    read_topic,
    recover_bag,
    write_arm_bag,
)
from irb_bags import cli as bag_cli
from irb_common.outputs import DIRECTORY, FILE, OutputError, check_output, whole_output
from irb_common.processes import find_executable
from irb_ident.cli.identify import main as identify_main
from irb_ident.thesis.identify import DEFAULT_LAMBDA

ROOT = Path(__file__).resolve().parent.parent
TX40_URDF = ROOT / 'data' / 'tx40' / 'tx40.urdf'
DESIGN = ROOT / 'src' / 'irb_ident' / 'config' / 'excitations' / 'irb140.yaml'
NS = 1_000_000_000


def run_bag(*args, capsys) -> tuple[int, str, str]:
    """irb-bag in this process with every warning an error (a numpy RuntimeWarning fails the call)."""
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        try:
            code = bag_cli.main([str(a) for a in args])
        except SystemExit as exit_:
            code = exit_.code
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def write_csv(path: Path, header: list[str], rows: list[list[str]]) -> Path:
    path.write_text('\n'.join([','.join(header)] + [','.join(row) for row in rows]) + '\n')
    return path


def one_error_line(err: str, prefix: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(prefix) and 'Traceback' not in err, err
    return lines[0]


def leftovers(folder: Path) -> list[str]:
    """Temporary outputs left in `folder` (irb_common.outputs names them .NAME.partial-XXXXXX)."""
    return sorted(p.name for p in folder.iterdir() if '.partial' in p.name)


@pytest.fixture(scope='module')
def limited(run_process) -> Callable[..., subprocess.CompletedProcess]:
    """limited(command, limit): `command` with every file it writes limited to `limit` bytes (RLIMIT_FSIZE: EFBIG
    past it)."""
    def run(command: list[str], limit: int, timeout: float = 300.0) -> subprocess.CompletedProcess:
        def limit_files() -> None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

        env = {**os.environ, 'PYTHONDONTWRITEBYTECODE': '1', 'MPLBACKEND': 'Agg'}
        return run_process(command, capture_output=True, text=True, timeout=timeout, preexec_fn=limit_files, env=env)

    return run


# -- case 18: header stamps, time units, the transmission ------------------------------------------------------
@pytest.mark.faults
def test_times_near_2_31_s_are_stamped_exactly_and_later_ones_refused(tmp_path, capsys) -> None:
    """builtin_interfaces/Time has int32 sec: the last stamp is 2^31 s - 1 ns. Times up to it, 1 ms apart, are
    stamped exactly as written (float64 holds 0.24 us steps there); a log crossing 2^31 s is refused at its
    first late row (it had wrapped to -2^31 s: two runs)."""
    base = 2**31 - 1  # s
    texts = [f'{base}.{k:03d}000001' for k in range(995, 1000)] + [f'{base}.999999999']
    rows = [[text, f'{0.1 * k:.1f}', '0.5'] for k, text in enumerate(texts)]
    good = write_csv(tmp_path / 'edge.csv', ['time', 'q_a', 'tau_a'], rows)
    code, out, err = run_bag('import', good, '--out', tmp_path / 'edge', capsys=capsys)
    assert code == 0, err
    stamps = [header_stamp_ns(data) for data in read_topic(tmp_path / 'edge', JOINT_STATES)]
    expected = [int(text.replace('.', '')) for text in texts]  # s.fffffffff -> ns, by the digits
    assert stamps == expected and stamps[-1] == MAX_STAMP_NS == 2**31 * NS - 1
    late = [f'{base}.998', f'{base}.999', f'{2**31}.000', f'{2**31}.001']  # 1 kHz in seconds: not a unit slip
    bad = write_csv(tmp_path / 'late.csv', ['time', 'q_a', 'tau_a'], [[t, '0', '0'] for t in late])
    code, _, err = run_bag('import', bad, '--out', tmp_path / 'late', capsys=capsys)
    line = one_error_line(err, f'irb-bag: {bad}: data row 3 (line 4), column time: time {2**31}.000 s does not fit')
    assert code == 2 and 'int32 sec' in line and 'looks like' not in line and not (tmp_path / 'late').exists()
    with pytest.raises(BagError, match='does not fit a header stamp'):
        write_arm_bag(tmp_path / 'api', [base + 0.5, 2.0**31 + 0.5], [[0.0], [0.0]], None, [[0.0], [0.0]], ['a'])
    assert not (tmp_path / 'api').exists()
    record('offline tools', 'irb-bag import: times up to 2^31 s - 1 ns, then past 2^31 s', 2,
           'exact stamps (6 of 6); past it exit 2, one line with the row', '0', 'stamps exact to 1 ns')


@pytest.mark.faults
@pytest.mark.parametrize(('name', 'times', 'unit', 'factor'), [
    ('ms from 0', [f'{k}' for k in range(50)], 'ms', 1e3),                    # 1 kHz in ms: step 1
    ('epoch ms', [f'{1_700_000_000_000 + 4 * k}' for k in range(50)], 'ms', 1e3),  # 250 Hz
    ('epoch us', [f'{1_700_000_000_000_000 + 1000 * k}' for k in range(50)], 'us', 1e6),
])
def test_times_in_another_unit_say_so_in_one_line(name, times, unit, factor, tmp_path, capsys) -> None:
    """A time column in ms or us (relative or epoch): one line naming the unit it looks like, the median step
    and the factor; no numpy warning (every warning is an error here), no bag."""
    csv_file = write_csv(tmp_path / 'log.csv', ['time', 'q_a', 'tau_a'], [[t, '0.5', '1'] for t in times])
    code, _, err = run_bag('import', csv_file, '--out', tmp_path / 'bag', capsys=capsys)
    line = one_error_line(err, f'irb-bag: {csv_file}: ')
    step = float(np.median(np.diff([float(t) for t in times])))
    assert code == 2 and f'looks like {unit}: median step {step:g}' in line and f'divide by {factor:g}' in line, line
    assert not (tmp_path / 'bag').exists()
    record('offline tools', f'irb-bag import: time column in {name}', 1, f'exit 2, one line: looks like {unit}',
           '-', 'no warning, no bag')


def motor_files(root: Path, urdf_text: str | None = None) -> tuple[Path, Path, Path]:
    header = [f'Joint_{k}' for k in range(1, 7)]
    rows = [[f'{0.1 * k + j:.3f}' for j in range(6)] for k in range(20)]
    urdf = TX40_URDF
    if urdf_text is not None:
        urdf = root / 'robot.urdf'
        urdf.write_text(urdf_text)
    return write_csv(root / 'pos.csv', header, rows), write_csv(root / 'tau.csv', header, rows), urdf


@pytest.mark.faults
def test_motor_side_rate_and_gear_ratio_zero_are_one_line(tmp_path, capsys) -> None:
    """--rate 1e-6 (a period in s, or MHz?) would put 20 samples 1e6 s apart (past int32 sec after 2148): one
    line with the range 10 .. 1e9 Hz; a URDF with gear ratio 0 (motor angle = 0 * q: q is lost) one line
    naming the joint, not LinAlgError."""
    positions, torques, urdf = motor_files(tmp_path)
    code, _, err = run_bag('import', '--positions', positions, '--torques', torques, '--motor-side', '--robot', urdf,
                           '--rate', '1e-6', '--out', tmp_path / 'bag', capsys=capsys)
    line = one_error_line(err, 'irb-bag: rate 1e-06 Hz: must be 10 .. 1e+09 Hz')
    assert code == 2 and 'a period of 1e-06 s is 1e+06 Hz' in line and not (tmp_path / 'bag').exists()
    text = TX40_URDF.read_text()
    assert text.count('joint="joint_3" gear_ratio="45"') == 1
    positions, torques, zero = motor_files(tmp_path, text.replace('joint="joint_3" gear_ratio="45"',
                                                                  'joint="joint_3" gear_ratio="0"'))
    code, _, err = run_bag('import', '--positions', positions, '--torques', torques, '--motor-side', '--robot', zero,
                           '--rate', '1000', '--out', tmp_path / 'bag', capsys=capsys)
    line = one_error_line(err, 'irb-bag: ')
    assert code == 2 and 'joint_3' in line and re.search('gear.ratio', line, re.IGNORECASE), line
    assert not (tmp_path / 'bag').exists()
    record('offline tools', 'irb-bag import --motor-side: --rate 1e-6; a URDF with gear ratio 0', 2,
           'exit 2, one line each (the range; the joint)', '-', 'no traceback, no bag')


# -- case 19: whole-or-nothing outputs ---------------------------------------------------------------------------
def test_whole_output_replaces_a_file_only_when_complete(tmp_path) -> None:
    """A file is written under a temporary name and renamed: a body that raises leaves the old file as it was
    and no temporary; a clean body replaces it; a body that writes nothing leaves nothing."""
    target = tmp_path / 'model.yaml'
    target.write_text('old\n')
    with pytest.raises(RuntimeError), whole_output(target, FILE) as temporary:
        temporary.write_text('half')
        raise RuntimeError('the writer failed')
    assert target.read_text() == 'old\n' and leftovers(tmp_path) == []
    with whole_output(target, FILE) as temporary:
        assert temporary.parent == tmp_path and temporary.name.startswith('.model.yaml.partial-')
        temporary.write_text('new\n')
        assert target.read_text() == 'old\n', 'not before the body ends'
    assert target.read_text() == 'new\n' and leftovers(tmp_path) == []
    with whole_output(tmp_path / 'none.yaml', FILE):
        pass
    assert not (tmp_path / 'none.yaml').exists() and leftovers(tmp_path) == []


def test_whole_output_directories_and_the_checks(tmp_path) -> None:
    """A directory is built under its own leaf name in a hidden parent and moved out; a non-empty directory is
    never written over, an empty one only when asked; a file where a directory goes, a directory where a file
    goes, a path under a file and /dev/full are refused before anything is written."""
    with whole_output(tmp_path / 'bag', DIRECTORY) as temporary:
        assert temporary.name == 'bag' and temporary.parent.name.startswith('.bag.partial-')
        temporary.mkdir()
        (temporary / 'a.txt').write_text('a')
    assert (tmp_path / 'bag' / 'a.txt').read_text() == 'a' and leftovers(tmp_path) == []
    with pytest.raises(OutputError, match='exists already'):
        check_output(tmp_path / 'bag', DIRECTORY, replace_empty=True)
    (tmp_path / 'empty').mkdir()
    with pytest.raises(OutputError, match='exists already'):
        check_output(tmp_path / 'empty', DIRECTORY)
    with whole_output(tmp_path / 'empty', DIRECTORY, replace_empty=True) as temporary:
        temporary.mkdir()
        (temporary / 'b.txt').write_text('b')
    assert (tmp_path / 'empty' / 'b.txt').exists()
    (tmp_path / 'file').write_text('x')
    for path, kind, message in ((tmp_path / 'file', DIRECTORY, 'is not a directory'),
                                (tmp_path / 'bag', FILE, 'is a directory'),
                                (tmp_path / 'file' / 'x.yaml', FILE, 'is not a directory'),
                                (Path('/dev/full'), FILE, 'not a regular file')):
        with pytest.raises(OutputError, match=message):
            check_output(path, kind)
    with whole_output(tmp_path / 'new' / 'deeper' / 'c.txt', FILE) as temporary:
        temporary.write_text('c')
    assert (tmp_path / 'new' / 'deeper' / 'c.txt').read_text() == 'c'


@pytest.mark.faults
def test_the_bag_writer_fails_in_one_line_and_leaves_a_recoverable_file(tmp_path, run_process) -> None:
    """recorder_node's writer (BagWriter, flushed every message here) on a file-size limit of 64 kB: the write
    that meets it and the close (no room for the summary) raise BagError, never an OSError; the file holds
    every message flushed before, which recover_bag rebuilds."""
    script = f'''
import resource, numpy as np
from irb_bags import BagError, BagWriter, joint_state_cdr
resource.setrlimit(resource.RLIMIT_FSIZE, (65536, 65536))
writer = BagWriter({str(tmp_path / "live")!r}, flush_period=0.0).open()
writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
try:
    for k in range(100000):
        writer.write('/joint_states', k * 1000000, joint_state_cdr(k * 1000000, ['a'] * 6, np.zeros(6), np.zeros(6),
                                                                    np.zeros(6)))
except BagError as error:
    print('write:', type(error).__name__, error)
try:
    writer.close()
except BagError as error:
    print('close:', type(error).__name__, error)
print('flushed', writer.flushed['/joint_states'], 'written', writer.counts['/joint_states'])
'''
    result = run_process([sys.executable, '-c', script], capture_output=True, text=True, timeout=120,
                         env={**os.environ, 'PYTHONDONTWRITEBYTECODE': '1'})
    assert result.returncode == 0 and 'Traceback' not in result.stderr, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith('write: BagError ') and 'File too large' in lines[0], lines
    assert lines[1].startswith('close: BagError ') and 'cannot close the bag' in lines[1], lines
    flushed, written = (int(v) for v in re.fullmatch(r'flushed (\d+) written (\d+)', lines[2]).groups())
    assert 0 < flushed <= written
    recovery = recover_bag(tmp_path / 'live', tmp_path / 'rebuilt')
    assert flushed <= recovery.kept[JOINT_STATES] <= written, (flushed, recovery.kept, written)
    record('offline tools', 'BagWriter (recorder_node) on a full disk (RLIMIT_FSIZE 64 kB)', 1,
           'BagError on write and close, no OSError; recover keeps the flushed messages',
           f'{written - recovery.kept[JOINT_STATES]} messages not flushed', '>= flushed kept')


@pytest.fixture(scope='module')
def arm_run(tmp_path_factory) -> Path:
    """The designed IRB 140 excitation, one 10 s period on the simulated arm at 1 kHz (irb-excite)."""
    from irb_ident.cli.excite import main as excite_main

    bag = tmp_path_factory.mktemp('arm') / 'run'
    assert excite_main(['--trajectory', str(DESIGN), '--periods', '1', '--bag', str(bag)]) == 0
    return bag


@pytest.mark.faults
def test_bag_tools_on_a_full_disk_leave_nothing_and_a_retry_works(arm_run, tmp_path, limited, run_process) -> None:
    """irb-bag import, recover and merge-torque under a 64 kB file-size limit (their bags: 0.3-3 MB): exit 2,
    one line saying the disk (file-size limit) is full, no output, no temporary, no folder that blocks the
    retry, which then succeeds; irb-excite's bag likewise."""
    run = read_arm_run(arm_run)
    k = np.arange(0, len(run.t), 4)  # 250 Hz, as the EGM driver logs
    rows = [[f'{run.t[i]:.3f}', *(repr(float(v)) for v in run.q[i]), *(repr(float(v)) for v in run.effort[i])]
            for i in k]
    header = ['time', *(f'q_{j}' for j in run.joints), *(f'tau_{j}' for j in run.joints)]
    csv_file = write_csv(tmp_path / 'log.csv', header, rows)
    torque = tmp_path / 'torque.csv'
    torque.write_text('time,joint,torque\n' + ''.join(f'{run.t[i]:.3f},{j},{float(run.effort[i, n])!r}\n' for i in k
                                                      for n, j in enumerate(run.joints)))
    irb_bag = find_executable('irb-bag')
    commands = {'import': [irb_bag, 'import', str(csv_file), '--out'],
                'recover': [irb_bag, 'recover', str(arm_run), '--out'],
                'merge-torque': [irb_bag, 'merge-torque', str(arm_run), str(torque), '--robot', 'irb140', '--out']}
    for name, command in commands.items():
        out = tmp_path / f'{name}-bag'
        full = limited([*command, str(out)], 65536)
        line = one_error_line(full.stderr, 'irb-bag: ')
        assert full.returncode == 2 and re.search('file too large', line, re.IGNORECASE), (name, line)
        assert not out.exists() and leftovers(tmp_path) == [], (name, sorted(p.name for p in tmp_path.iterdir()))
        retry = run_process([*command, str(out)], capture_output=True, text=True, timeout=300)
        assert retry.returncode == 0, (name, retry.stderr)
        assert len(read_arm_run(out, require_velocity=False).t) >= len(k), name
    out = tmp_path / 'excite-bag'  # irb-excite: a 2 s joint-6 run, 2000 x 3 messages (about 0.6 MB)
    full = limited([find_executable('irb-excite'), '--duration', '2', '--seed', '1', '--out', str(out)], 65536)
    lines = full.stderr.splitlines()  # its summary line, the simulation's progress, then the error
    assert full.returncode == 2 and 'Traceback' not in full.stderr and full.stderr.count('Errno') == 1, full.stderr
    assert lines[-1].startswith(f'irb-excite: {out}: ') and re.search('file too large', lines[-1], re.I), lines
    assert not out.exists() and leftovers(tmp_path) == []
    record('offline tools', 'irb-bag import, recover, merge-torque; irb-excite on a full disk (RLIMIT_FSIZE 64 kB)',
           4, 'exit 2, one line; no output, no temporary; the retry succeeds', 'the whole output (none written)',
           'nothing left')


@pytest.mark.faults
def test_identify_out_on_a_full_disk_leaves_the_old_file(arm_run, tmp_path, limited, run_process) -> None:
    """irb-identify --model arm --out (a 13 kB URDF) under a 4 kB file-size limit: exit 2, one line; the old
    --out file is as it was (not a 0-byte or half URDF), no temporary left. Joint 6 with --out and --report:
    both or neither."""
    out = tmp_path / 'identified.urdf'
    out.write_text('<robot name="previous"/>\n')
    full = limited([find_executable('irb-identify'), str(arm_run), '--model', 'arm', '--robot', 'irb140',
                    '--estimator', 'consistent', '--force', '--out', str(out)], 4096)
    errors = [line for line in full.stderr.splitlines() if not line.startswith('  ')]  # progress is indented
    assert full.returncode == 2 and len(errors) == 1 and 'Traceback' not in full.stderr, full.stderr
    assert errors[0].startswith(f'irb-identify: {out}: cannot be written: file too large'), errors
    assert out.read_text() == '<robot name="previous"/>\n' and leftovers(tmp_path) == []
    # joint 6 with --report: its 0.5 kB YAML fits, the report's PNGs (tens of kB) do not: neither is written
    import matplotlib.font_manager  # noqa: F401  (its font cache is built here, not in the limited child)

    from irb_ident.cli.excite import main as excite_main

    bag = tmp_path / 'joint6'
    assert excite_main(['--excitation', 'multisine', '--duration', '10', '--seed', '1', '--out', str(bag)]) == 0
    params = tmp_path / 'params.yaml'
    full = limited([find_executable('irb-identify'), str(bag), '--out', str(params), '--report',
                    str(tmp_path / 'report')], 4096)
    errors = [line for line in full.stderr.splitlines() if not line.startswith('  ')]
    assert full.returncode == 2 and len(errors) == 1 and 'file too large' in errors[0], full.stderr
    assert errors[0].startswith(f'irb-identify: {tmp_path / "report"}: cannot be written'), errors
    assert not params.exists() and not (tmp_path / 'report').exists() and leftovers(tmp_path) == []
    retry = run_process([find_executable('irb-identify'), str(bag), '--out', str(params), '--report',
                         str(tmp_path / 'report')], capture_output=True, text=True, timeout=300)
    assert retry.returncode == 0 and params.is_file() and (tmp_path / 'report' / 'summary.md').is_file(), retry.stderr
    record('offline tools', 'irb-identify --out, --out + --report on a full disk (RLIMIT_FSIZE 4 kB)', 2,
           'exit 2, one line; the previous file unchanged, neither output written; the retry writes both',
           'the new model (not written)', 'no partial file')


# -- case 20: causes, and every output checked before the work ------------------------------------------------
@pytest.mark.faults
def test_a_too_short_record_says_why_and_the_minimum(arm_run, tmp_path, capsys) -> None:
    """0.2 s of the arm (201 samples at 1 kHz): the filters' edges and decimation leave a regression of lower
    rank than the 58 base parameters of the IRB 140 (the consistent fit failed with 'Matrix is not positive
    definite'); joint 6 alone, 0.5 s: shorter than the state-variable filter's start-up 20 / lambda plus twice
    the 5 parameters. Each says the cause and the minimum in one line."""
    from irb_model.regressor import BaseParameters, StandardModel
    from irb_model.robots import load_robot

    run = read_arm_run(arm_run)
    short = write_arm_bag(tmp_path / 'short', run.t[:201], run.q[:201], run.qd[:201], run.effort[:201], run.joints)
    out = tmp_path / 'model.urdf'
    code = identify_main([str(short), '--model', 'arm', '--robot', 'irb140', '--out', str(out)])
    errors = [line for line in capsys.readouterr().err.splitlines() if not line.startswith('  ')]
    count = BaseParameters.of(StandardModel(load_robot('irb140'))).count
    assert code == 2 and len(errors) == 1 and 'the record is too short' in errors[0], errors
    assert f'the {count} base parameters need rank {count}' in errors[0] and not out.exists(), errors
    from irb_ident.cli.excite import main as excite_main
    assert excite_main(['--duration', '0.5', '--seed', '1', '--out', str(tmp_path / 'j6')]) == 0
    capsys.readouterr()
    assert identify_main([str(tmp_path / 'j6')]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if not line.startswith('  ')]
    line = one_error_line('\n'.join(errors), 'irb-identify: ')
    minimum = round(20.0 / DEFAULT_LAMBDA * 1000.0) + 2 * 5 + 1
    assert 'the record is too short: 500 samples' in line and f'at least {minimum} samples' in line, line
    record('offline tools', 'irb-identify: a 0.2 s arm record, a 0.5 s joint-6 record', 2,
           'exit 2, one line: too short, with the minimum', '-', 'no output')


@pytest.mark.faults
def test_a_negative_mass_robot_is_one_line(arm_run, tmp_path, capsys) -> None:
    """--robot a URDF with a negative link mass: exit 2, one line naming the mass (irb_model's validation)."""
    from irb_model.robots import load_robot

    text = load_robot('irb140').urdf()
    masses = re.findall(r'<mass value="([^"]+)"', text)
    assert masses, 'the URDF has link masses'
    urdf = tmp_path / 'negative.urdf'
    urdf.write_text(text.replace(f'<mass value="{masses[2]}"', f'<mass value="-{masses[2]}"', 1))
    code = identify_main([str(arm_run), '--model', 'arm', '--robot', str(urdf)])
    line = one_error_line(capsys.readouterr().err, 'irb-identify: ')
    assert code == 2 and 'mass' in line, line
    record('offline tools', 'irb-identify --robot with a negative mass', 1, 'exit 2, one line naming the mass')


@pytest.mark.faults
def test_every_output_is_checked_before_the_work(arm_run, tmp_path, capsys) -> None:
    """--report at an existing file, under a file (unwritable), --out at a directory: exit 2 with one line and
    nothing else on stderr (no progress line: the bag was not even read), and --out not written."""
    existing = tmp_path / 'report.md'
    existing.write_text('mine\n')
    out = tmp_path / 'params.yaml'
    cases = [(['--report', str(existing)], f'{existing} exists and is not a directory'),
             (['--report', str(existing / 'sub')], f'{existing} is not a directory'),
             (['--out', str(tmp_path)], f'{tmp_path} is a directory')]
    for model in (['--model', 'arm', '--robot', 'irb140'], []):
        for arguments, message in cases:
            code = identify_main([str(arm_run), *model, '--out', str(out), *arguments])
            line = one_error_line(capsys.readouterr().err, 'irb-identify: ')
            assert code == 2 and message in line, (model, arguments, line)
            assert not out.exists() and existing.read_text() == 'mine\n'
    code, _, err = run_bag('import', tmp_path / 'missing.csv', '--out', existing, capsys=capsys)
    assert code == 2 and one_error_line(err, f'irb-bag: {existing} exists and is not a directory')
    record('offline tools', 'irb-identify --report at a file / under a file, --out at a directory; irb-bag --out at '
           'a file', 7, 'exit 2, one line, before the bag is read', '-', '--out not written')
