"""The workspace builds with colcon and every executable resolves the way `ros2 run PKG EXE` resolves it."""

from __future__ import annotations

import configparser
import os
import subprocess
import sys
from pathlib import Path

import pytest

WORKSPACE = Path(__file__).resolve().parents[1]
SOURCES = WORKSPACE / 'src'
PACKAGES = sorted(p.name for p in SOURCES.iterdir() if (p / 'package.xml').is_file())
COLCON = str(Path(sys.executable).parent / 'colcon')


def ros2_run_resolve(package: str, executable: str, ament_prefix_path: str) -> Path:
    """What ros2 run does: the first prefix whose ament index lists the package, then <prefix>/lib/PKG/EXE."""
    for prefix in ament_prefix_path.split(os.pathsep):
        if (Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages' / package).is_file():
            candidate = Path(prefix) / 'lib' / package / executable
            if candidate.is_file() and os.access(candidate, os.X_OK):
                return candidate
            raise FileNotFoundError(f'{package} is indexed but has no executable {executable}')
    raise FileNotFoundError(f'package {package} not found on AMENT_PREFIX_PATH')


@pytest.fixture(scope='module')
def install(tmp_path_factory, run_process) -> Path:
    root = tmp_path_factory.mktemp('colcon')
    result = run_process([COLCON, '--log-base', 'log', 'build', '--base-paths', str(SOURCES),
                          '--build-base', 'build', '--install-base', 'install'],
                         cwd=root, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    return root / 'install'


def test_colcon_lists_every_package_as_ament_python(run_process) -> None:
    result = run_process([COLCON, 'list', '--base-paths', str(SOURCES)], capture_output=True, text=True,
                         timeout=120, check=True)
    listed = {line.split()[0]: line.split()[-1] for line in result.stdout.splitlines() if line.strip()}
    assert set(listed) == set(PACKAGES)
    assert all(kind == '(ros.ament_python)' for kind in listed.values()), listed


def _console_scripts(install: Path, package: str) -> list[str]:
    entry_points = list((install / package / 'lib').glob(f'python3*/site-packages/{package}-*/entry_points.txt'))
    if not entry_points:
        return []
    parser = configparser.ConfigParser()
    parser.read(entry_points[0])
    return sorted(parser['console_scripts']) if parser.has_section('console_scripts') else []


def test_every_executable_resolves_like_ros2_run_and_answers_help(install: Path) -> None:
    environment = subprocess.run(['sh', '-c', f'. {install}/setup.sh && env'], capture_output=True, text=True,
                                 check=True).stdout
    env = dict(line.split('=', 1) for line in environment.splitlines() if '=' in line)
    found = {}
    for package in PACKAGES:
        share = install / package / 'share'
        assert (share / 'ament_index' / 'resource_index' / 'packages' / package).is_file(), package
        assert (share / package / 'package.xml').is_file()
        scripts = _console_scripts(install, package)
        lib = install / package / 'lib' / package
        assert sorted(p.name for p in lib.iterdir()) == scripts if lib.exists() else not scripts
        for executable in scripts:
            path = ros2_run_resolve(package, executable, env['AMENT_PREFIX_PATH'])
            result = subprocess.run([str(path), '--help'], env=env, capture_output=True, text=True, timeout=60)
            assert result.returncode == 0, result.stderr
            # Nodes print the ros2 run form; command-line tools at least name themselves in their usage.
            expected = f'ros2 run {package} {executable}' if executable.endswith('_node') else executable
            assert expected in result.stdout, result.stdout
            found[executable] = package
    assert found == {'sim_node': 'irb_sim', 'pd_node': 'irb_control', 'pbrc_node': 'irb_control',
                     'reference_node': 'irb_control', 'irb-experiments': 'irb_control',
                     'irb_compose': 'irb_common',
                     'irb_trigger': 'irb_common', 'irb-bag': 'irb_bags', 'recorder_node': 'irb_bags',
                     'ident_node': 'irb_ident', 'excitation_node': 'irb_ident', 'irb-excite': 'irb_ident',
                     'irb-identify': 'irb_ident', 'irb-robot': 'irb_model', 'egm_driver_node': 'irb_driver',
                     'irb-fake-egm': 'irb_driver'}
    # Parameter files travel with the packages.
    assert (install / 'irb_model' / 'share' / 'irb_model' / 'config' / 'irb140_joint6_table3_2.yaml').is_file()
    robots = install / 'irb_model' / 'share' / 'irb_model' / 'config' / 'robots'
    assert {p.stem for p in robots.glob('*.yaml')} >= {'irb140', 'irb1600_6_12', 'irb1600_10_145', 'irb4600_60_205',
                                                      'irb4600_40_255'}
    assert (install / 'irb_sim' / 'share' / 'irb_sim' / 'config' / 'sim_node.yaml').is_file()
