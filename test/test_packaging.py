"""The ament_python packaging: setup.py entry points and data files, package.xml, launch files
and a real `colcon build` (colcon-core + colcon-ros from PyPI)."""
import importlib
import importlib.util
import os
import runpy
import shutil
import subprocess
import sys
import types
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
NODES = ('imu_preprocessor_node', 'ukf_node', 'mpc_node', 'sim_node', 'mavlink_bridge_node')
TOOLS = ('coni-tracker-demo', 'coni-tracker-analyze', 'coni-tracker-launch', 'composed_node',
         'coni-tracker-thrust-cal')
ROS_MODULES = ('coni_tracker.nodes', 'sim_bridge.sim_node', 'coni_tracker.tools.demo',
               'coni_tracker.tools.recorder')
"""Entry points that need rclpy (the others, coni-tracker-analyze included, do not)."""


@pytest.fixture(scope='module')
def setup_kwargs():
    """The keyword arguments setup.py passes to setuptools.setup (run in the source root)."""
    import setuptools
    captured = {}
    real, cwd = setuptools.setup, os.getcwd()
    setuptools.setup = lambda **kw: captured.update(kw)
    try:
        os.chdir(ROOT)
        runpy.run_path(str(ROOT / 'setup.py'), run_name='__main__')
    finally:
        setuptools.setup = real
        os.chdir(cwd)
    return captured


def test_every_node_and_tool_is_a_console_script(setup_kwargs):
    scripts = dict(s.replace(' ', '').split('=') for s in
                   setup_kwargs['entry_points']['console_scripts'])
    for name in (*NODES, *TOOLS):
        assert name in scripts, name
    have_ros = importlib.util.find_spec('rclpy') is not None
    for name, target in scripts.items():
        module, func = target.split(':')
        assert importlib.util.find_spec(module) is not None, name
        if have_ros or not any(module.startswith(m) for m in ROS_MODULES):
            assert callable(getattr(importlib.import_module(module), func)), name


def test_data_files_and_packages(setup_kwargs):
    data = {dest: files for dest, files in setup_kwargs['data_files']}
    assert data['share/ament_index/resource_index/packages'] == ['resource/coni_tracker']
    assert (ROOT / 'resource' / 'coni_tracker').exists()
    assert data['share/coni_tracker'] == ['package.xml']
    assert {'config/ros_params.yaml', 'config/controller.yaml'} <= set(
        data['share/coni_tracker/config'])
    assert 'config/scenarios/high_dynamic.yaml' in data['share/coni_tracker/config/scenarios']
    assert set(data['share/coni_tracker/launch']) == {'launch/sim.launch.py',
                                                      'launch/onboard.launch.py',
                                                      'launch/px4.launch.py'}
    # every Python package of the source tree is installed (not only in editable mode)
    found = {str(p.parent.relative_to(ROOT)).replace('/', '.')
             for top in ('coni_tracker', 'sim_bridge') for p in (ROOT / top).rglob('__init__.py')}
    assert found <= set(setup_kwargs['packages'])
    cfg = (ROOT / 'setup.cfg').read_text()
    assert 'script_dir=$base/lib/coni_tracker' in cfg
    assert 'install_scripts=$base/lib/coni_tracker' in cfg


def test_package_xml_is_a_valid_ament_python_manifest():
    catkin_pkg = pytest.importorskip('catkin_pkg.package')
    pkg = catkin_pkg.parse_package(str(ROOT / 'package.xml'))
    pkg.validate()
    assert pkg.get_build_type() == 'ament_python'
    deps = {d.name for d in pkg.exec_depends}
    assert {'rclpy', 'sensor_msgs', 'geometry_msgs', 'nav_msgs', 'std_msgs', 'diagnostic_msgs',
            'rosgraph_msgs', 'std_srvs', 'python3-pymavlink-pip'} <= deps


def _stub_launch_modules(monkeypatch, share: Path):
    """Minimal stand-ins for launch / launch_ros / ament_index_python (not on PyPI)."""
    made = {}

    class Node:
        def __init__(self, **kw):
            made.setdefault('nodes', []).append(kw)

    def module(name, **attrs):
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, m)

    module('launch', LaunchDescription=lambda entities: entities)
    module('launch.actions', DeclareLaunchArgument=lambda name, **kw: ('arg', name, kw))
    module('launch.substitutions', LaunchConfiguration=lambda name: ('config', name))
    module('launch_ros')
    module('launch_ros.actions', Node=Node)
    module('ament_index_python')
    module('ament_index_python.packages', get_package_share_directory=lambda pkg: str(share))
    return made


@pytest.mark.parametrize('name', ['sim.launch.py', 'onboard.launch.py', 'px4.launch.py'])
def test_launch_files_start_the_shipped_executables(monkeypatch, name, setup_kwargs):
    made = _stub_launch_modules(monkeypatch, ROOT)
    ns = runpy.run_path(str(ROOT / 'launch' / name))
    entities = ns['generate_launch_description']()
    scripts = {s.split('=')[0].strip() for s in setup_kwargs['entry_points']['console_scripts']}
    sections = set(yaml.safe_load((ROOT / 'config' / 'ros_params.yaml').read_text()))
    bridge_sections = set(yaml.safe_load((ROOT / 'config' / 'mavlink_bridge.yaml').read_text()))
    nodes = made['nodes']
    assert len(nodes) == (3 if name == 'onboard.launch.py' else 4)
    for kw in nodes:
        assert kw['package'] == 'coni_tracker'
        assert kw['executable'] in scripts
        if kw['name'] == 'mavlink_bridge':
            assert kw['name'] in bridge_sections
            assert kw['parameters'][0] == ('config', 'bridge_params_file')
            continue
        assert kw['name'] in sections             # its section of the params file
        assert kw['parameters'][0] == ('config', 'params_file')
    defaults = [e[2]['default_value'] for e in entities
                if isinstance(e, tuple) and e[:2] == ('arg', 'params_file')]
    assert defaults == [str(ROOT / 'config' / 'ros_params.yaml')]
    if name == 'sim.launch.py':
        mpc = next(kw for kw in nodes if kw['name'] == 'mpc')
        assert mpc['parameters'][1] == {'use_sim_time': True, 'lockstep': True}


def _source_files() -> list[str]:
    """The files of the package source tree (git's view when available)."""
    try:
        out = subprocess.run(['git', 'ls-files', '--cached', '--others', '--exclude-standard'],
                             cwd=ROOT, capture_output=True, text=True, check=True).stdout
        return [f for f in out.splitlines() if (ROOT / f).is_file()]
    except (OSError, subprocess.CalledProcessError):
        skip = {'.git', 'build', 'install', 'log', 'out', '.venv', '__pycache__'}
        return [str(p.relative_to(ROOT)) for p in ROOT.rglob('*')
                if p.is_file() and not (set(p.relative_to(ROOT).parts) & skip)]


def test_colcon_build_installs_the_ros_package(tmp_path):
    """colcon build (colcon-ros): lib/coni_tracker/<nodes>, the ament index marker, share/."""
    colcon = shutil.which('colcon') or str(Path(sys.executable).with_name('colcon'))
    if not Path(colcon).exists():
        pytest.skip('colcon is not installed (pip install colcon-core colcon-ros)')
    pytest.importorskip('colcon_ros')
    src = tmp_path / 'src' / 'coni_tracker'
    for f in _source_files():
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, src / f)
    env = dict(os.environ, PATH=f'{Path(sys.executable).parent}{os.pathsep}{os.environ["PATH"]}')
    proc = subprocess.run([colcon, 'build', '--base-paths', 'src', '--build-base', 'build',
                           '--install-base', 'install'], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    prefix = tmp_path / 'install' / 'coni_tracker'
    for exe in (*NODES, 'composed_node', 'coni-tracker-demo', 'coni-tracker-analyze'):
        assert os.access(prefix / 'lib' / 'coni_tracker' / exe, os.X_OK), exe
    share = prefix / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'coni_tracker').exists()
    for f in ('package.xml', 'config/ros_params.yaml', 'config/controller.yaml',
              'config/scenarios/high_dynamic.yaml', 'launch/sim.launch.py',
              'launch/onboard.launch.py', 'launch/px4.launch.py',
              'config/mavlink_bridge.yaml'):
        assert (share / 'coni_tracker' / f).exists(), f
    # the installed executable runs from the installed package (ros2 run would start it so)
    site = next((prefix / 'lib').glob('python3*/site-packages'))
    run_env = dict(env, PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(prefix))
    where = subprocess.run([sys.executable, '-c', 'import coni_tracker.nodes.mpc_node as m; '
                            'print(m.__file__)'], env=run_env, cwd=tmp_path,
                           capture_output=True, text=True, timeout=60)
    assert where.stdout.strip().startswith(str(site)), where.stdout + where.stderr
    bad = subprocess.run([str(prefix / 'lib' / 'coni_tracker' / 'mpc_node'), '--ros-args', '-p',
                          'controller.mpc.horizon:=1000'], env=run_env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and 'controller.mpc.horizon' in bad.stderr, bad.stderr
    if importlib.util.find_spec('ament_index_python'):
        found = subprocess.run([sys.executable, '-c', 'from ament_index_python.packages import '
                                'get_package_share_directory as g; print(g("coni_tracker"))'],
                               env=run_env, cwd=tmp_path, capture_output=True, text=True,
                               timeout=60)
        assert found.stdout.strip() == str(share / 'coni_tracker'), found.stderr


def test_the_core_imports_no_ros():
    """Every module outside the ROS entry points imports without rclpy (message packages are
    used when present: the bag tools read messages, see conversions)."""
    code = f'''
import importlib, pkgutil, sys
import coni_tracker, sim_bridge
ros = {ROS_MODULES!r}
for pkg in (coni_tracker, sim_bridge):
    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):
        if not any(info.name.startswith(m) for m in ros):
            importlib.import_module(info.name)
bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'std_srvs'))
assert not bad, bad
'''
    proc = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
