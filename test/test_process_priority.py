"""The node processes' scheduling and output: nice that holds across sessions (autogroup), the
every thread under SCHED_FIFO with --rt-priority, clear refusals, logs through a pipe."""
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from coni_tracker.runtime import (
    FASTDDS_TRANSPORTS_ENV,
    RT_PRIORITY_MAX,
    realtime_transports,
    run_realtime,
)
from coni_tracker.tools.launcher import ProcessGroup, set_priority

ROOT = os.geteuid() == 0
AUTOGROUP = Path('/proc/sys/kernel/sched_autogroup_enabled')


@pytest.mark.skipif(not ROOT, reason='a negative nice needs root')
@pytest.mark.skipif(not AUTOGROUP.exists() or AUTOGROUP.read_text().strip() != '1',
                    reason='the kernel does not group processes by session')
def test_a_session_leader_gets_the_nice_for_its_whole_group():
    child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(30)'],
                             start_new_session=True)
    try:
        set_priority(child.pid, -3, own_session=True)
        assert os.getpriority(os.PRIO_PROCESS, child.pid) == -3
        # the group's nice: what orders it against the other sessions' processes
        assert Path(f'/proc/{child.pid}/autogroup').read_text().split()[-1] == '-3'
    finally:
        child.kill()
        child.wait()


@pytest.mark.parametrize('priority', [0, -1, RT_PRIORITY_MAX + 1])
def test_real_time_priorities_out_of_range_are_refused(priority):
    with pytest.raises(ValueError, match='not in'):
        run_realtime(priority)


@pytest.mark.skipif(not ROOT, reason='SCHED_FIFO needs root here')
def test_run_realtime_moves_every_thread_to_sched_fifo():
    # a thread that exists before the call (as the middleware's receive threads do) and one
    # started after it: both run under the policy, as the calling thread does
    code = ('import os, threading\n'
            'from coni_tracker.runtime import run_realtime\n'
            'seen = {}\n'
            'go = threading.Event()\n'
            'def probe(key):\n'
            '    go.wait()\n'
            '    seen[key] = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)\n'
            'before = threading.Thread(target=probe, args=("before",)); before.start()\n'
            'moved = run_realtime(5)\n'
            'after = threading.Thread(target=probe, args=("after",)); after.start()\n'
            'go.set(); before.join(); after.join()\n'
            'print(moved, os.sched_getscheduler(0) == os.SCHED_FIFO, '
            'seen["before"] == seen["after"] == (os.SCHED_FIFO, 5))\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert int(out[0]) >= 2 and out[1:] == ['True', 'True'], out


@pytest.mark.parametrize('rmw, preset, chosen', [
    (None, None, 'UDPv4'), ('rmw_fastrtps_cpp', None, 'UDPv4'),
    ('rmw_fastrtps_dynamic_cpp', None, 'UDPv4'),
    (None, 'SHM', None),                     # the user's own choice stands
    ('rmw_cyclonedds_cpp', None, None)])     # another middleware: nothing to choose
def test_a_real_time_process_takes_fast_dds_udp_transport_unless_told_otherwise(
        monkeypatch, rmw, preset, chosen):
    for name, value in (('RMW_IMPLEMENTATION', rmw), (FASTDDS_TRANSPORTS_ENV, preset)):
        if value is None:
            monkeypatch.delenv(name, raising=False)
        else:
            monkeypatch.setenv(name, value)
    assert realtime_transports() == chosen
    assert os.environ.get(FASTDDS_TRANSPORTS_ENV) == (chosen or preset)


@pytest.mark.parametrize('value', ['-1', '99', 'x'])
def test_a_bad_rt_priority_argument_is_a_usage_error(value):
    pytest.importorskip('rclpy')
    run = subprocess.run([sys.executable, '-m', 'coni_tracker.nodes.ukf_node', '--rt-priority',
                          value, '--ros-args', '-p', 'use_sim_time:=false'],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert '--rt-priority' in run.stderr and 'Traceback' not in run.stderr


@pytest.mark.skipif(not ROOT, reason='SCHED_FIFO needs root here')
def test_a_node_started_with_rt_priority_runs_its_callbacks_under_sched_fifo(tmp_path):
    pytest.importorskip('rclpy')
    import ros_support
    ros_support.isolate()
    group = ProcessGroup(log_dir=tmp_path, new_session=True)
    proc = group.start('ukf', [], nice=-2, rt_priority=3)
    try:
        deadline = time.monotonic() + 60.0
        log = tmp_path / 'ukf.log'

        def text() -> str:                   # the copier thread creates the file
            return log.read_text() if log.exists() else ''
        while 'SCHED_FIFO' not in text():
            assert proc.popen.poll() is None, text()
            assert time.monotonic() < deadline, text()
            time.sleep(0.2)
        tids = [int(t) for t in os.listdir(f'/proc/{proc.popen.pid}/task')]
        assert len(tids) > 5                     # the middleware's threads among them
        for tid in tids:                         # every one of them, not only the executor
            assert os.sched_getscheduler(tid) == os.SCHED_FIFO, tid
            assert os.sched_getparam(tid).sched_priority == 3
        assert os.getpriority(os.PRIO_PROCESS, proc.popen.pid) == -2
        if FASTDDS_TRANSPORTS_ENV not in os.environ:     # the shared-memory transport off
            assert 'Fast DDS on UDPv4 only' in text(), text()
    finally:
        codes = group.stop()
    assert codes['ukf'] in (0, -2), (tmp_path / 'ukf.log').read_text()


def test_a_node_writes_its_log_through_a_pipe_never_to_the_disk(tmp_path):
    pytest.importorskip('rclpy')
    group = ProcessGroup(log_dir=tmp_path)
    proc = group.start('ukf', [], args=('--rt-priority', '200'))     # a usage error, exit 2
    fd1 = os.readlink(f'/proc/{proc.popen.pid}/fd/1')
    proc.popen.wait(timeout=120)
    codes = group.stop()
    assert fd1.startswith('pipe:'), fd1
    assert codes == {'ukf': 2}
    assert 'is not in [0, 98]' in (tmp_path / 'ukf.log').read_text()
    assert 'is not in [0, 98]' in group.tail('ukf')



BUSY_NODE = """
import sys
from rclpy.node import Node
from coni_tracker.nodes.process import run

class Busy(Node):            # its callbacks run Python bytecode most of the time
    NODE_NAME = 'busy'
    def __init__(self):
        super().__init__('busy')
        self.create_timer(0.002, self.work)
    def work(self):
        x = 0
        for i in range(20000):
            x += i
        print('spinning', flush=True)

sys.exit(run(Busy, sys.argv[:1]))
"""


def test_signals_arriving_while_a_node_computes_stop_it():
    """SIGTERM and SIGINT one after the other while the main thread runs Python (a parent's
    death signal, then the launcher's and the user's): the process stops, its handler only
    setting a flag (`StopRequest`: a handler that takes a lock can wait forever for the code
    it interrupted, when the next signal lands inside it)."""
    pytest.importorskip('rclpy')
    import signal as sig

    import ros_support
    ros_support.isolate()
    for attempt in range(3):
        proc = subprocess.Popen([sys.executable, '-c', BUSY_NODE], stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, text=True)
        assert proc.stdout.readline().strip() == 'spinning'
        deadline = time.monotonic() + 2.0
        k = 0
        while proc.poll() is None and time.monotonic() < deadline:
            proc.send_signal(sig.SIGTERM if k % 2 else sig.SIGINT)
            k += 1
            time.sleep(20e-6)
        try:
            code = proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            pytest.fail(f'attempt {attempt}: still running 15 s after {k} signals')
        assert code in (0, -2, -15), code
