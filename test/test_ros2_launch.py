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


@pytest.mark.parametrize('composed', ['true', 'false'])
def test_sim_launch_flies_a_shipped_scenario_to_its_end(workspace, composed):
    import ros_support
    ros_support.isolate()
    launch = _bash('source install/local_setup.bash && exec ros2 launch coni_tracker '
                   f'sim.launch.py scenario:=low_dynamic composed:={composed}', workspace)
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
    log = ''.join(lines)
    finished = [ln for ln in lines if 'simulation finished' in ln]
    assert finished and '2000 setpoints, 0 rejected, 0 lockstep timeouts' in finished[0], log
    started = log.count('process started')
    assert started == (2 if composed == 'true' else 4), log
    assert log.count('process has finished cleanly') == started, log
    assert 'Traceback' not in log and 'FATAL' not in log, log
    assert launch.returncode == 0, log
