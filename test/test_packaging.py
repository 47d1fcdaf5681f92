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
               'coni_tracker.tools.recorder', 'coni_tracker.tools.live_view')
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
    assert {'python3-pymavlink-pip', 'python3-rosbags-pip'} <= deps
    assert 'python3-filterpy-pip' in {d.name for d in pkg.test_depends}   # the filters' oracle
    # every ROS package the code and the launch files import is an exec_depend
    imported = _imported_modules(['coni_tracker', 'sim_bridge', 'launch'])
    assert imported & ROS_PACKAGES <= deps, sorted(imported & ROS_PACKAGES - deps)
    assert 'rclpy' in deps and 'launch_ros' in deps
    # ... and every one the tests import is an exec_depend or a test_depend
    tested = _imported_modules(['test']) & ROS_PACKAGES
    assert tested <= deps | {d.name for d in pkg.test_depends}, sorted(tested - deps)


ROS_PACKAGES = {'ament_index_python', 'builtin_interfaces', 'diagnostic_msgs', 'geometry_msgs',
                'launch', 'launch_ros', 'lifecycle_msgs', 'nav_msgs', 'rcl_interfaces', 'rclpy',
                'rosgraph_msgs', 'sensor_msgs', 'std_msgs', 'std_srvs', 'tf2_msgs',
                'visualization_msgs'}
"""ROS 2 packages a Python module of this project may import."""


def _imported_modules(folders) -> set[str]:
    """Top-level names of every module imported under `folders` of the source tree."""
    import ast
    names = set()
    for folder in folders:
        for path in (ROOT / folder).rglob('*.py'):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    names |= {a.name.split('.')[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                    names.add(node.module.split('.')[0])
    return names


def _stub_launch_modules(monkeypatch, share: Path):
    """Minimal stand-ins for launch / launch_ros / ament_index_python (not on PyPI): each
    action becomes a tuple or dict that `_launched` evaluates."""
    def module(name, **attrs):
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, m)

    module('launch', LaunchDescription=list)
    module('launch.actions', DeclareLaunchArgument=lambda name, **kw: ('arg', name, kw),
           IncludeLaunchDescription=lambda source, launch_arguments=():
           ('include', source, dict(launch_arguments)),
           OpaqueFunction=lambda function, args=(): ('opaque', function, list(args)),
           GroupAction=lambda actions: ('group', list(actions)))
    module('launch.conditions', IfCondition=lambda v: ('if', v),
           UnlessCondition=lambda v: ('unless', v))
    module('launch.launch_description_sources', PythonLaunchDescriptionSource=str)
    module('launch.substitutions', LaunchConfiguration=_Config)
    module('launch_ros')
    module('launch_ros.actions', Node=lambda **kw: ('node', kw))
    module('ament_index_python')
    module('ament_index_python.packages', get_package_share_directory=lambda pkg: str(share))


class _Config(tuple):
    """The stand-in of launch's LaunchConfiguration: ('config', name); `perform(values)` is its
    value where the launch context is the {name: value} mapping."""

    def __new__(cls, name):
        return super().__new__(cls, ('config', name))

    def perform(self, values):
        return values[self[1]]


def _launched(path: str, arguments: dict) -> list[dict]:
    """The nodes launch file `path` starts with `arguments` (the others at their defaults),
    includes followed, opaque functions run, conditions applied, substitutions resolved to
    strings."""
    entities = runpy.run_path(path)['generate_launch_description']()
    values = {e[1]: e[2]['default_value'] for e in entities if e[0] == 'arg'}
    values.update(arguments)
    expanded = []
    for e in entities:
        expanded += e[1](values, *e[2]) if e[0] == 'opaque' else [e]
    entities = [g for e in expanded for g in (e[1] if e[0] == 'group' else [e])]

    def resolve(v):
        if isinstance(v, tuple) and v[0] == 'config':
            return resolve(values[v[1]])
        if isinstance(v, list):
            return ''.join(resolve(x) for x in v)
        if isinstance(v, dict):
            return {k: resolve(x) for k, x in v.items()}
        return v

    nodes = []
    for e in entities:
        if e[0] == 'include':
            nodes += _launched(e[1], {k: resolve(v) for k, v in e[2].items()})
        elif e[0] == 'node':
            kw = e[1]
            cond = kw.get('condition')
            if cond is not None and (resolve(cond[1]) == 'true') != (cond[0] == 'if'):
                continue
            nodes.append({**kw, 'parameters': [resolve(p) for p in kw['parameters']],
                          'arguments': [resolve(a) for a in kw.get('arguments', [])],
                          'namespace': resolve(kw.get('namespace', ''))})
    return nodes


@pytest.mark.parametrize('composed', ['true', 'false'])
@pytest.mark.parametrize('name', ['sim.launch.py', 'onboard.launch.py', 'px4.launch.py'])
def test_launch_files_start_the_shipped_executables(monkeypatch, name, composed, setup_kwargs):
    _stub_launch_modules(monkeypatch, ROOT)
    scripts = {s.split('=')[0].strip() for s in setup_kwargs['entry_points']['console_scripts']}
    installed = {f for _, files in setup_kwargs['data_files'] for f in files}
    sections = set(yaml.safe_load((ROOT / 'config' / 'ros_params.yaml').read_text()))
    modes = ['lockstep', 'realtime'] if name == 'sim.launch.py' else [None]
    for mode in modes:
        nodes = _launched(str(ROOT / 'launch' / name),
                          {'composed': composed, 'namespace': 'uav3',
                           **({'mode': mode} if mode else {}),
                           **({'rt_priority': '7'} if name == 'px4.launch.py' else {})})
        exes = sorted(kw['executable'] for kw in nodes)
        onboard = (['composed_node'] if composed == 'true'
                   else ['imu_preprocessor_node', 'mpc_node', 'ukf_node'])
        extra = {'sim.launch.py': ['sim_node'], 'px4.launch.py': ['mavlink_bridge_node']}
        assert exes == sorted(onboard + extra.get(name, []))
        for kw in nodes:
            assert kw['package'] == 'coni_tracker' and kw['executable'] in scripts
            assert kw['namespace'] == 'uav3', kw       # the whole stack in the namespace
            files = [Path(p) for p in kw['parameters'] if isinstance(p, str)]
            # the onboard nodes and the bridge take rt_priority (px4: given, otherwise 0)
            rt = [] if kw['executable'] == 'sim_node' else [
                '--rt-priority', '7' if name == 'px4.launch.py' else '0']
            assert kw['arguments'][len(kw['arguments']) - len(rt):] == rt, kw
            for f in files:            # shipped files, installed with the package
                assert f.exists() and str(f.relative_to(ROOT)) in installed, f
            if kw['executable'] == 'mavlink_bridge_node':
                assert files == [ROOT / 'config' / 'mavlink_bridge.yaml']
                continue
            assert files[0] == ROOT / 'config' / 'ros_params.yaml'
            settings = yaml.safe_load(files[1].read_text())
            if kw['executable'] == 'composed_node':
                assert kw['arguments'][0] == '--no-sim' and 'name' not in kw
            else:
                assert f'/**/{kw["name"]}' in sections       # its section of the params file
            mpc = settings['/**/mpc']['ros__parameters']
            every = settings['/**']['ros__parameters']
            assert every['use_sim_time'] is (name == 'sim.launch.py')
            assert mpc['lockstep'] is (mode == 'lockstep')
            assert (mpc.get('engagement') == 'autopilot') is (name == 'px4.launch.py')
            if kw['executable'] == 'sim_node':
                assert settings['/**/sim']['ros__parameters']['mode'] == mode
                assert settings['/**/sim']['ros__parameters']['use_sim_time'] is False   # /clock
                assert kw['parameters'][2] == {'scenario': 'high_dynamic'}


def test_coni_tracker_launch_reads_the_launch_files_settings(monkeypatch):
    """coni-tracker-launch starts what the launch file does, with the same settings file."""
    from coni_tracker.tools import launcher
    started, priorities = [], {}

    class Group:
        def __init__(self, *a, **kw):
            self.procs = {}

        def start(self, name, ros_args, module=None, args=(), nice=0, rt_priority=0,
                  namespace=''):
            assert namespace == ''
            started.append((name, module, args, list(ros_args)))
            priorities[name] = rt_priority
            return types.SimpleNamespace(name=name)

        def poll(self):
            return {'sim': 0}

        def stop(self, signalled=False):
            return {}
    monkeypatch.setattr(launcher, 'ProcessGroup', Group)
    assert launcher.main(['sim', '--mode', 'realtime', '--scenario', 'low_dynamic']) == 0
    (onboard, module, args, ros_args), (sim, _, _, sim_args) = started
    assert (onboard, module, args) == ('onboard', 'coni_tracker.nodes.composed', ('--no-sim',))
    assert ros_args == ['--params-file', str(ROOT / 'config' / 'ros_params.yaml'),
                        '--params-file', str(ROOT / 'config' / 'launch' / 'sim_realtime.yaml')]
    assert sim == 'sim' and sim_args == [*ros_args, '-p', 'scenario:=low_dynamic']
    started.clear()
    assert launcher.main(['px4', '--separate']) == 0
    assert [s[0] for s in started] == ['imu_preprocessor', 'ukf', 'mpc', 'mavlink_bridge']
    assert started[0][3][-1] == str(ROOT / 'config' / 'launch' / 'px4.yaml')
    assert set(priorities.values()) == {0}
    assert launcher.main(['px4', '--rt-priority', '7']) == 0
    assert priorities == {'sim': 0, 'imu_preprocessor': 0, 'ukf': 0, 'mpc': 0, 'onboard': 7,
                          'mavlink_bridge': 7}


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
              'config/mavlink_bridge.yaml', 'config/launch/sim_lockstep.yaml',
              'config/launch/px4.yaml'):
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


@pytest.mark.parametrize('composed', ['true', 'false'])
def test_sim_launch_gives_each_uav_of_a_fleet_its_stack(monkeypatch, composed):
    """scenario:=two_uavs: one onboard stack per UAV under namespace/NAME, each told its own
    reference and body frame after the mode's settings."""
    from sim_bridge.scenario import load_scenario
    _stub_launch_modules(monkeypatch, ROOT)
    nodes = _launched(str(ROOT / 'launch' / 'sim.launch.py'),
                      {'composed': composed, 'namespace': 'uav3', 'scenario': 'two_uavs'})
    onboard = [kw for kw in nodes if kw['executable'] != 'sim_node']
    per_stack = 1 if composed == 'true' else 3
    assert len(onboard) == 2 * per_stack
    for uav in load_scenario('two_uavs').uavs:
        stack = [kw for kw in onboard if kw['namespace'] == f'uav3/{uav.name}']
        assert len(stack) == per_stack, uav.name
        settings = yaml.safe_load(Path(stack[0]['parameters'][1]).read_text())
        assert settings['/**/mpc']['ros__parameters']['lockstep'] is True   # the mode's
        mpc = settings[f'/uav3/{uav.name}/mpc']['ros__parameters']
        assert mpc['reference_position'] == list(uav.reference.position)
        assert mpc['reference_yaw'] == uav.reference.yaw
        assert mpc['body_frame_id'] == f'{uav.name}/uav'
    sim, = [kw for kw in nodes if kw['executable'] == 'sim_node']
    assert sim['namespace'] == 'uav3' and sim['parameters'][2] == {'scenario': 'two_uavs'}
