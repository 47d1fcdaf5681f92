"""The launch files under the real `ros2 launch` (opt-in: CONI_TRACKER_ROS2_SETUP names a bash
script that puts a Jazzy `ros2` with launch_ros on PATH, e.g. a ROS install's setup.bash;
skipped otherwise, as in CI, where test_packaging.py checks them with stand-ins).

The package is built with colcon from a copy of the source tree into a fresh workspace, as a
user builds it; `ros2 launch coni_tracker sim.launch.py` then flies a shipped scenario in
lockstep to its end, with the onboard nodes in one process and in three.
"""
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

SETUP = os.environ.get('CONI_TRACKER_ROS2_SETUP', '')
pytestmark = pytest.mark.skipif(not SETUP, reason='CONI_TRACKER_ROS2_SETUP is not set')
ROOT = Path(__file__).resolve().parents[1]


def _bash(script: str, cwd: Path, **kw) -> subprocess.Popen:
    return subprocess.Popen(['bash', '-c', f'source {SETUP} && {script}'], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True, **kw)


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    from test_packaging import _source_files
    ws = tmp_path_factory.mktemp('ws')
    for f in _source_files():
        (ws / 'src' / 'coni_tracker' / f).parent.mkdir(parents=True, exist_ok=True)
        (ws / 'src' / 'coni_tracker' / f).write_bytes((ROOT / f).read_bytes())
    build = _bash('colcon build --base-paths src', ws)
    out, _ = build.communicate(timeout=600)
    assert build.returncode == 0, out[-3000:]
    return ws


def _fly_to_end(arguments: str, workspace: Path) -> tuple[str, int]:
    """`ros2 launch coni_tracker sim.launch.py ARGUMENTS` until the simulation finishes (or a
    process dies), then Ctrl-C: (its output, its exit code)."""
    import ros_support
    ros_support.isolate()
    launch = _bash('source install/local_setup.bash && exec ros2 launch coni_tracker '
                   f'sim.launch.py {arguments}', workspace)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(launch.stdout), daemon=True)
    reader.start()
    deadline = time.monotonic() + 240.0
    while time.monotonic() < deadline and not any(
            'simulation finished' in ln or 'process has died' in ln for ln in lines):
        time.sleep(0.2)
    time.sleep(1.0)
    os.killpg(launch.pid, signal.SIGINT)             # what Ctrl-C sends
    launch.wait(timeout=60)
    reader.join(timeout=10)
    return ''.join(lines), launch.returncode


def _finished(log: str) -> str:
    return next((ln for ln in log.splitlines() if 'simulation finished' in ln), '')


@pytest.mark.parametrize('composed', ['true', 'false'])
def test_sim_launch_flies_a_shipped_scenario_to_its_end(workspace, composed):
    log, code = _fly_to_end(f'scenario:=low_dynamic composed:={composed}', workspace)
    assert '2000 setpoints, 0 rejected, 0 lockstep timeouts' in _finished(log), log
    started = log.count('process started')
    assert started == (2 if composed == 'true' else 4), log
    assert log.count('process has finished cleanly') == started, log
    assert 'Traceback' not in log and 'FATAL' not in log, log
    assert code == 0, log


def _run(cmd: str, cwd: Path, timeout: float = 60.0) -> str:
    """`cmd` under the ROS setup and the workspace's install, its output."""
    proc = _bash(f'source install/local_setup.bash && {cmd}', cwd)
    out, _ = proc.communicate(timeout=timeout)
    return out


def _stop(proc: subprocess.Popen) -> str:
    os.killpg(proc.pid, signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    return out


def test_in_a_namespace_under_the_real_cli(workspace):
    """sim.launch.py namespace:=uav1 in real time: the onboard nodes under /uav1, a reliable
    `ros2 topic echo` gets the UGV IMU, the setpoints come at >= 90 Hz, the predicted path has
    one pose per horizon step, TF has world -> ugv and the static ugv -> ugv_imu."""
    import ros_support
    import yaml

    from coni_tracker.config import ControllerConfig
    from coni_tracker.params import to_dict
    from sim_bridge.scenario import load_scenario
    ros_support.isolate()
    scenario = workspace / 'long.yaml'        # long enough for the CLI's calls in real time
    scenario.write_text(yaml.safe_dump(to_dict(load_scenario('low_dynamic',
                                                             {'duration': 90.0}))))
    launch = _bash('source install/local_setup.bash && exec ros2 launch coni_tracker '
                   f'sim.launch.py scenario:={scenario} mode:=realtime namespace:=uav1',
                   workspace)
    try:
        time.sleep(6.0)
        nodes = _run('ros2 node list --no-daemon --spin-time 4', workspace)
        tf_static = _run('ros2 topic echo --once --timeout 10 --qos-durability transient_local '
                         '--qos-reliability reliable '
                         '/tf_static tf2_msgs/msg/TFMessage', workspace)
        path = _run('python3 -c "import rclpy, time; from nav_msgs.msg import Path; '
                    'rclpy.init(); n = rclpy.create_node(\'probe\'); got = []; '
                    'n.create_subscription(Path, \'/uav1/uav/mpc/prediction\', got.append, 10); '
                    't = time.monotonic()\nwhile not got and time.monotonic() - t < 10: '
                    'rclpy.spin_once(n, timeout_sec=0.1)\nprint(\'PATH\', '
                    'got[0].header.frame_id, len(got[0].poses)) if got else None"', workspace)
        hz = _run('timeout -s INT 12 ros2 topic hz --window 300 /uav1/uav/cmd/rate_thrust',
                  workspace)
        tf = _run('ros2 topic echo --once --timeout 10 /tf tf2_msgs/msg/TFMessage', workspace)
        imu = _run('ros2 topic echo --once --qos-reliability reliable --timeout 10 '
                   '/ugv/imu sensor_msgs/msg/Imu --field header.frame_id', workspace)
    finally:
        log = _stop(launch)
    assert {'/uav1/mpc', '/uav1/ukf', '/uav1/imu_preprocessor', '/uav1/sim'} <= set(
        nodes.split()), nodes + log[-2000:]
    assert 'ugv_imu' in imu, imu
    assert "frame_id: world" in tf and "child_frame_id: ugv" in tf, tf      # where tf2_msgs is
    assert "child_frame_id: ugv_imu" in tf_static, tf_static
    assert f'PATH ugv {ControllerConfig().mpc.horizon}' in path, path
    rates = [float(ln.split(':')[1]) for ln in hz.splitlines() if 'average rate' in ln]
    assert rates and rates[-1] >= 90.0, hz          # the setpoints in real time, 100 Hz


def test_the_bridge_answers_ros2_lifecycle(workspace):
    from mavlink_support import free_port
    bridge = _bash('source install/local_setup.bash && exec ros2 run coni_tracker '
                   f'mavlink_bridge_node --ros-args -p url:=udpin:127.0.0.1:{free_port()} '
                   '-p autostart:=false', workspace)
    try:
        time.sleep(3.0)
        cli = 'ros2 lifecycle {} --no-daemon --spin-time 4 /mavlink_bridge'
        before = _run(cli.format('get'), workspace)
        configure = _run('ros2 lifecycle set /mavlink_bridge configure', workspace)
        activate = _run('ros2 lifecycle set /mavlink_bridge activate', workspace)
        after = _run(cli.format('get'), workspace)
    finally:
        log = _stop(bridge)
    assert before.startswith('unconfigured'), before + log
    assert 'Transitioning successful' in configure and 'Transitioning successful' in activate
    assert after.startswith('active'), after + log
    assert 'MAVLink bridge on udpin' in log and 'Traceback' not in log, log


def test_sim_launch_flies_a_fleet_with_a_stack_per_uav(workspace):
    import yaml

    from coni_tracker.params import to_dict
    from sim_bridge.scenario import load_scenario
    scenario = workspace / 'two_short.yaml'
    scenario.write_text(yaml.safe_dump(to_dict(load_scenario('two_uavs', {'duration': 4.0}))))
    log, code = _fly_to_end(f'scenario:={scenario}', workspace)
    assert '800 setpoints, 0 rejected, 0 lockstep timeouts' in _finished(log), log
    assert log.count('process started') == 3, log          # two onboard processes, the sim
    assert 'Traceback' not in log and 'FATAL' not in log, log
    assert code == 0, log
