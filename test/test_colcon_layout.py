"""The workspace builds with colcon and every executable resolves the way `ros2 run PKG EXE` resolves it."""

from __future__ import annotations

import configparser
import os
import shutil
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


# Run from the install alone: a sitecustomize (imported after the venv's .pth files) drops the editable-install
# finders of `make setup`, which would otherwise quietly import a module missing from the install from src/.
HIDE_EDITABLE = """import sys
sys.meta_path[:] = [finder for finder in sys.meta_path if '__editable__' not in type(finder).__module__]
sys.path[:] = [entry for entry in sys.path if '__editable__' not in entry]
"""


@pytest.fixture(scope='module')
def install(tmp_path_factory, run_process) -> Path:
    """The workspace built with colcon as a ROS user builds it: from a copy of the sources, which is then removed
    with the build folder, so only the install remains."""
    root = tmp_path_factory.mktemp('colcon')
    shutil.copytree(SOURCES, root / 'src', ignore=shutil.ignore_patterns('*.egg-info', '__pycache__'))
    result = run_process([COLCON, '--log-base', 'log', 'build', '--base-paths', 'src',
                          '--build-base', 'build', '--install-base', 'install'],
                         cwd=root, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    shutil.rmtree(root / 'src')
    shutil.rmtree(root / 'build')
    (root / 'hide_editable').mkdir()
    (root / 'hide_editable' / 'sitecustomize.py').write_text(HIDE_EDITABLE)
    return root / 'install'


def install_environment(install: Path) -> dict[str, str]:
    """The environment of `. install/setup.sh`, with the editable installs hidden (HIDE_EDITABLE)."""
    environment = subprocess.run(['sh', '-c', f'. {install}/setup.sh && env'], capture_output=True, text=True,
                                 check=True).stdout
    env = dict(line.split('=', 1) for line in environment.splitlines() if '=' in line)
    env['PYTHONPATH'] = os.pathsep.join([str(install.parent / 'hide_editable'), env.get('PYTHONPATH', '')])
    return env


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
    env = install_environment(install)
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


def test_every_config_file_is_installed_by_the_package_that_owns_it(install: Path) -> None:
    """src/PKG/config/** is installed as share/PKG/config/** (robots, excitations, node parameter files, RAPID)."""
    owned = {(p.relative_to(SOURCES).parts[0], p.relative_to(SOURCES / p.relative_to(SOURCES).parts[0] / 'config'))
             for p in SOURCES.glob('*/config/**/*') if p.is_file()}
    installed = {(p.relative_to(install).parts[0], p.relative_to(install / p.relative_to(install).parts[0] / 'share'
                                                                 / p.relative_to(install).parts[0] / 'config'))
                 for p in install.glob('*/share/*/config/**/*') if p.is_file()}
    assert owned == installed
    assert len(owned) >= 21  # 5 robots, the thesis's Table 3.2, 6 sim_node, 4 control, 3 excitations, 2 RAPID
    assert {package for package, _ in owned} == {'irb_model', 'irb_sim', 'irb_control', 'irb_ident', 'irb_driver'}


INSTALL_ONLY = """
import irb_ident.arm.trajectory_file as trajectory_file
import irb_model.robots as robots
from irb_model.resources import config_path
arm = robots.load_robot('irb140')
design = config_path('irb_ident', 'excitations/irb140.yaml')
trajectory = trajectory_file.load_trajectory(design, arm)
print(arm.n, len(robots.list_robots()), robots.__file__, trajectory_file.__file__, design,
      config_path('irb_model', 'robots/irb140.yaml'), config_path('irb_sim', 'sim_node_irb140.yaml'))
"""


def test_the_install_alone_loads_robots_and_excitations(install: Path) -> None:
    """With the sources gone and the editable installs hidden, everything comes from the install: the robot
    descriptions, the excitation that irb-experiments --arm resolves, the node parameter files."""
    result = subprocess.run([sys.executable, '-c', INSTALL_ONLY], env=install_environment(install),
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    joints, robots, *paths = result.stdout.split()
    assert (int(joints), int(robots)) == (6, 5)
    assert all(Path(path).is_relative_to(install) for path in paths), paths


def test_a_node_starts_from_the_install_alone(install: Path, domain_id: int) -> None:
    """sim_node of the install runs 0.2 s of simulated time in lockstep-free real time and exits 0 on its own."""
    env = install_environment(install)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    path = ros2_run_resolve('irb_sim', 'sim_node', env['AMENT_PREFIX_PATH'])
    result = subprocess.run([str(path), '--ros-args', '-p', 'duration:=0.2', '--params-file',
                             str(install / 'irb_sim' / 'share' / 'irb_sim' / 'config' / 'sim_node.yaml')],
                            env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
