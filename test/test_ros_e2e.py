"""End to end over Fast DDS: the four nodes as separate processes, recorded to a bag.

`coni-tracker-demo` flies 10 s of high_dynamic in lockstep; the RMSE is computed from the
truth in the bag, and the bag is checked with rosbags and with an independent MCAP reader.
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip('rclpy')

import ros_support

from coni_tracker.nodes import interface

ros_support.isolate()

DURATION = 10.0
RMSE_BOUND = 0.05   # m; run_closed_loop gives 0.017 m on this scenario
REQUIRED = {
    interface.UGV_IMU: 'sensor_msgs/msg/Imu', interface.MEASURED_IMU: 'sensor_msgs/msg/Imu',
    interface.MEASURED_ACCEL: 'geometry_msgs/msg/AccelStamped',
    interface.ESTIMATE_TWIST: 'geometry_msgs/msg/TwistWithCovarianceStamped',
    interface.ESTIMATE_ACCEL: 'geometry_msgs/msg/AccelWithCovarianceStamped',
    interface.PREVIEW_TWIST: 'geometry_msgs/msg/TwistWithCovarianceStamped',
    interface.PREVIEW_ACCEL: 'geometry_msgs/msg/AccelWithCovarianceStamped',
    interface.CONFIDENCE: 'std_msgs/msg/Float64', interface.RELATIVE_ODOM: 'nav_msgs/msg/Odometry',
    interface.SETPOINT: 'geometry_msgs/msg/TwistStamped',
    interface.MPC_TELEMETRY: 'sensor_msgs/msg/JointState',
    interface.MPC_CONFIG: 'std_msgs/msg/String', interface.SIM_UGV_ODOM: 'nav_msgs/msg/Odometry',
    interface.SIM_UAV_ODOM: 'nav_msgs/msg/Odometry',
    interface.SIM_UGV_ACCEL: 'geometry_msgs/msg/AccelStamped',
    interface.SIM_SCENARIO: 'std_msgs/msg/String', interface.CLOCK: 'rosgraph_msgs/msg/Clock',
    interface.DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}
ABS = interface.absolute      # the names in the bag: the stack without a namespace


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp('demo')
    proc = subprocess.run(
        [sys.executable, '-m', 'coni_tracker.tools.demo', '--scenario', 'high_dynamic',
         '--duration', str(DURATION), '--out', str(out), '--quiet', '--separate'],
        capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = json.loads(proc.stdout.strip().splitlines()[-1])
    return out, metrics, json.loads((out / 'recorded.json').read_text()), proc


def test_four_processes_track_within_the_bound(demo):
    out, metrics, recorded, _ = demo
    assert recorded['exit_codes'] == {'imu_preprocessor': 0, 'ukf': 0, 'mpc': 0, 'sim': 0}
    assert metrics['steps'] == metrics['steps_expected'] == round(DURATION / 0.01)
    assert metrics['rmse'] < RMSE_BOUND
    assert metrics['mode_fraction']['mpc'] > 0.99
    assert metrics['rejected_messages'] == 0
    for png in ('error.png', 'trajectory.png', 'inputs.png', 'scheduling.png', 'estimation.png'):
        assert (out / png).stat().st_size > 10_000
    for log in (out / 'logs').glob('*.log'):
        assert 'Traceback' not in log.read_text(), log.name


def test_bag_is_complete_and_readable_by_rosbags(demo):
    from rosbags.highlevel import AnyReader
    out, _, recorded, _ = demo
    counts = recorded['counts']
    with AnyReader([out / 'bag']) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        in_bag = {c.topic: c.msgcount for c in reader.connections}
        assert all(topics.get(ABS(t)) == ty for t, ty in REQUIRED.items()), topics
        assert in_bag == {t: n for t, n in counts.items()}      # every received message written
        n_imu, n_ctrl = round(DURATION * 200) + 1, round(DURATION * 100) + 1
        # reliable topics: exactly what was published
        assert in_bag[ABS(interface.CLOCK)] == in_bag[ABS(interface.SIM_UAV_ODOM)] == n_ctrl
        assert in_bag[ABS(interface.SIM_UGV_ODOM)] == in_bag[ABS(interface.SIM_UGV_ACCEL)] == n_ctrl
        assert in_bag[ABS(interface.SETPOINT)] == in_bag[ABS(interface.MPC_TELEMETRY)] >= n_ctrl - 1
        assert in_bag[ABS(interface.SIM_SCENARIO)] == in_bag[ABS(interface.MPC_CONFIG)] == 1
        # best-effort streams (SensorDataQoS): all of them unless the recorder was starved
        assert 0.99 * n_imu <= in_bag[ABS(interface.UGV_IMU)] <= n_imu
        assert 0.99 * (n_imu - 1) <= in_bag[ABS(interface.MEASURED_IMU)] <= n_imu - 1  # 1st seeds
        assert 0.99 * n_ctrl <= in_bag[ABS(interface.RELATIVE_ODOM)] <= n_ctrl
        assert 0.99 * (n_ctrl - 1) <= in_bag[ABS(interface.PREVIEW_TWIST)] <= n_ctrl
        conn = next(c for c in reader.connections if c.topic == ABS(interface.SETPOINT))
        for _, _, raw in reader.messages(connections=[conn]):
            sp = reader.deserialize(raw, conn.msgtype)
            assert sp.header.frame_id == 'uav'
            assert sp.twist.linear.x == sp.twist.linear.y == 0.0 and 2.0 <= sp.twist.linear.z
    meta = (out / 'bag' / 'metadata.yaml').read_text()
    assert 'storage_identifier: mcap' in meta and 'version: 9' in meta


def test_bag_is_readable_by_an_independent_mcap_reader(demo):
    pytest.importorskip('mcap_ros2')
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out, _, recorded, _ = demo
    counts: dict[str, int] = {}
    frames = set()
    with open(next((out / 'bag').glob('*.mcap')), 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        for schema, channel, _, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            if channel.topic == ABS(interface.RELATIVE_ODOM):
                frames.add((decoded.header.frame_id, decoded.child_frame_id))
    assert counts == {t: n for t, n in recorded['counts'].items() if n}
    assert frames == {('ugv', 'uav')}


def test_analyze_reproduces_the_demo_metrics(demo, tmp_path):
    out, metrics, _, _ = demo
    proc = subprocess.run([sys.executable, '-m', 'coni_tracker.tools.analyze', str(out / 'bag'),
                           '--out', str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    again = json.loads(proc.stdout.strip().splitlines()[-1])
    assert again['rmse'] == metrics['rmse'] and again['steps'] == metrics['steps']
    assert (tmp_path / 'error.png').exists()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_node_shuts_down_cleanly_on_a_signal(sig):
    proc = subprocess.Popen([sys.executable, '-m', 'coni_tracker.nodes.ukf_node'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    seen = []
    with ros_support.ros_context() as ctx:
        node = Node('shutdown_probe', context=ctx)
        node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, seen.append,
                                 QoSProfile(depth=10))
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        up = ros_support.spin_until(executor, lambda: len(seen) > 0, 30.0)   # the node is up
        executor.shutdown()
        node.destroy_node()
    assert up, 'the node did not come up'
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 0
    assert 'Traceback' not in err


@pytest.mark.slow
def test_realtime_mode_tracks_when_the_machine_keeps_up(tmp_path):
    """The simulator paced by the wall clock (at a quarter of real time, so that a loaded
    2-core machine keeps up: the four nodes and the recorder need ~1.7 cores at full speed)."""
    proc = subprocess.run(
        [sys.executable, '-m', 'coni_tracker.tools.demo', '--duration', '6', '--mode',
         'realtime', '--realtime-factor', '0.25', '--out', str(tmp_path), '--quiet'],
        capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = json.loads(proc.stdout.strip().splitlines()[-1])
    assert metrics['steps'] >= 0.98 * metrics['steps_expected']
    assert metrics['rmse'] < RMSE_BOUND


def _composed_lockstep_run(out: Path, duration: float) -> dict:
    proc = subprocess.run(
        [sys.executable, '-m', 'coni_tracker.tools.demo', '--scenario', 'high_dynamic',
         '--duration', str(duration), '--out', str(out), '--quiet'],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    recorded = json.loads((out / 'recorded.json').read_text())
    assert recorded['exit_codes'] == {'onboard': 0, 'sim': 0}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_composed_lockstep_is_identical_beside_two_cpu_hogs(tmp_path):
    """The default deployment (the three onboard nodes in one process, composed_node
    --no-sim) in lockstep: every tick answered and the same result, bit for bit, on an idle
    machine and beside two processes that keep both cores busy."""
    duration = 4.0
    idle = _composed_lockstep_run(tmp_path / 'idle', duration)
    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(2)]
    try:
        loaded = _composed_lockstep_run(tmp_path / 'loaded', duration)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    for metrics in (idle, loaded):
        assert metrics['steps'] == metrics['steps_expected'] == round(duration / 0.01)
        assert metrics['warnings'] == []
        assert metrics['rmse'] < RMSE_BOUND
    for key in ('rmse', 'max_error', 'violations', 'mode_fraction'):
        assert loaded[key] == idle[key], key


STUCK_NODE = '''
import sys, time
from rclpy.node import Node
from coni_tracker.nodes.process import run

class Stuck(Node):
    NODE_NAME = 'stuck'

    def __init__(self):
        super().__init__('stuck')
        self.create_timer(0.1, lambda: print('up', flush=True))

    def destroy_node(self):      # a teardown that never finishes
        time.sleep(120)

sys.exit(run(Stuck))
'''


def test_a_stuck_teardown_does_not_keep_the_process():
    from coni_tracker.nodes.process import SHUTDOWN_GRACE
    proc = subprocess.Popen([sys.executable, '-c', STUCK_NODE], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == 'up'
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert SHUTDOWN_GRACE - 0.5 < time.monotonic() - t0 < SHUTDOWN_GRACE + 5.0
    assert proc.returncode == 0
    assert 'after the stop (stuck in rclpy or DDS): exiting' in err and 'Traceback' not in err


BUSY_NODE = '''
import sys
from std_msgs.msg import Float64
from rclpy.node import Node
from coni_tracker.nodes.process import run

class Busy(Node):
    NODE_NAME = 'busy'

    def __init__(self):
        super().__init__('busy')
        self.pub = self.create_publisher(Float64, 'busy', 10)
        self.n = 0
        self.create_timer(0.0005, self.tick)

    def tick(self):
        self.pub.publish(Float64(data=float(self.n)))
        self.get_logger().debug('tick')
        self.n += 1
        if self.n == 200:
            print('up', flush=True)

sys.exit(run(Busy))
'''


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_signal_stops_the_callbacks_before_the_context_goes(sig):
    """A timer publishing at 2 kHz and a signal: the spin ends, the node is torn down, then
    the context: no callback runs on a dead context (no 'Exception in ... callback',
    no FATAL)."""
    for _ in range(3):
        proc = subprocess.Popen([sys.executable, '-c', BUSY_NODE], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == 'up'
        time.sleep(0.3)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        assert 'Exception' not in err and 'FATAL' not in err and 'Traceback' not in err, err


def _children_of(pid: int) -> list[int]:
    """pids of the processes whose parent is `pid` (from /proc)."""
    out = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / 'stat').read_text()
            except OSError:
                continue
            if int(stat.rsplit(')', 1)[1].split()[1]) == pid:
                out.append(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return False
    return stat.rsplit(')', 1)[1].split()[0] != 'Z'


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='prctl is Linux only')
def test_the_nodes_die_with_a_killed_demo(tmp_path):
    """SIGKILL of coni-tracker-demo (no clean-up runs in it) leaves no node process behind."""
    demo = subprocess.Popen([sys.executable, '-m', 'coni_tracker.tools.demo', '--duration', '60',
                             '--out', str(tmp_path), '--quiet'], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60.0
        while len(_children_of(demo.pid)) < 2:       # the onboard process and the simulator
            assert demo.poll() is None and time.monotonic() < deadline
            time.sleep(0.2)
        nodes = _children_of(demo.pid)
        demo.kill()
        demo.wait()
        deadline = time.monotonic() + 10.0
        while any(_alive(p) for p in nodes) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not [p for p in nodes if _alive(p)]
    finally:
        if demo.poll() is None:
            demo.kill()


KILLED_DEMO_BAG = 2_000_000
"""[bytes] of MCAP on disk before the demo is killed: about 3 simulated seconds."""


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='prctl is Linux only')
def test_analyze_repairs_and_analyses_the_bag_of_a_killed_demo(tmp_path):
    """SIGKILL of coni-tracker-demo mid-run: what the recorder flushed is analysed."""
    demo = subprocess.Popen([sys.executable, '-m', 'coni_tracker.tools.demo', '--duration', '30',
                             '--out', str(tmp_path), '--quiet'], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    mcap = tmp_path / 'bag' / 'bag.mcap'
    try:
        deadline = time.monotonic() + 180.0
        while not (mcap.exists() and mcap.stat().st_size > KILLED_DEMO_BAG):
            assert demo.poll() is None and time.monotonic() < deadline
            time.sleep(0.2)
        nodes = _children_of(demo.pid)
        demo.kill()
        demo.wait()
    finally:
        if demo.poll() is None:
            demo.kill()
    deadline = time.monotonic() + 10.0
    while any(_alive(p) for p in nodes) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [p for p in nodes if _alive(p)]
    for pid in left:                       # never leave them running after the test
        os.kill(pid, signal.SIGKILL)
    # the kernel's SIGTERM (die_with_parent) and any further signal stop every node
    assert not left, f'node processes {left} still running 10 s after the demo was killed'
    proc = subprocess.run([sys.executable, '-m', 'coni_tracker.tools.analyze', str(mcap.parent),
                           '--out', str(tmp_path / 'analysis')], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.startswith(f'coni-tracker-analyze: reindexed {mcap.parent}: kept ')
    metrics = json.loads(proc.stdout.strip().splitlines()[-1])
    assert 100 < metrics['steps'] < metrics['steps_expected'] == round(30.0 / 0.01)
    assert metrics['warnings'][0].startswith('the bag ends ')
    assert metrics['rmse'] < RMSE_BOUND
    assert (tmp_path / 'analysis' / 'error.png').exists()
