"""Benchmark: IMU-sample-to-setpoint latency through the three nodes, real-time mode.

    python benchmarks/bench_ros_latency.py [--scenario high_dynamic] [--duration 20]

Starts imu_preprocessor_node, ukf_node, mpc_node and sim_node (mode realtime, 200 Hz IMU,
100 Hz control) as separate processes over Fast DDS (localhost, random domain), plus a probe
node in this process that subscribes /ugv/imu and /uav/cmd/rate_thrust. For each control tick
t_k the latency is (arrival of the setpoint stamped t_k) - (arrival of the IMU sample stamped
t_k), both at the probe (the middleware's reception time, so the probe's own executor does
not count), so no clocks are compared across processes: it is the time from the sample
leaving the simulator to the setpoint reaching a subscriber (IMU -> preprocessor -> UKF ->
MPC -> probe, four DDS hops and the three computations). The report also gives the same
difference of the writers' source times (simulator -> MPC publish, one host clock).
The probe takes its queued messages every PROBE_READ_EVERY seconds, without an executor
(0.02-0.03 CPU-s per simulated second): an executor woken by every message would compete
with the nodes for the cores at the moments they work and add to the figures it measures.

CPU: user + system time of each node process (from /proc) and of this probe over the
simulated run, per simulated second (less load-dependent than the latency).

Period jitter: the spread of the intervals between successive setpoints (nominal 10 ms). A
period is on time when its setpoint arrives within one control period of its IMU sample and no
tick was skipped. Targets: median <= 3 ms, p99 <= 10 ms, >= 98 % of periods on time.
Prints a report with bench_controller.py's host-speed yardsticks (the figures move with the
host's speed); the last line is JSON.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import random
import struct
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from bench_controller import host_reference

TARGETS = {'median_ms': 3.0, 'p99_ms': 10.0, 'on_time': 0.98}
CDR_STAMP = struct.Struct('<iI')   # std_msgs/Header.stamp (sec, nanosec), little-endian CDR
CPU_SAMPLE_EVERY = 50              # setpoints between CPU readings
PROBE_READ_EVERY = 0.1             # s between the probe's reads of its queues


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='high_dynamic')
    p.add_argument('--duration', type=float, default=20.0, help='simulated = wall seconds')
    p.add_argument('--warmup', type=float, default=1.0, help='seconds left out at the start')
    p.add_argument('--realtime-factor', type=float, default=1.0,
                   help='simulated seconds per wall second (below 1: CPU headroom)')
    p.add_argument('--composed', action='store_true',
                   help='the three nodes in one process (composed_node --no-sim), linked '
                        'in-process')
    args = p.parse_args()

    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    domain = random.randint(1, 101)
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu

    from coni_tracker.nodes import interface
    from coni_tracker.tools.launcher import ONBOARD, ProcessGroup
    from sim_bridge.scenario import load_scenario

    host_py_s, host_numpy_us = host_reference()     # before any node runs
    scenario = load_scenario(args.scenario, {'duration': args.duration})
    tmp = Path(tempfile.mkdtemp(prefix='bench_ros_latency_'))
    params = {
        '/**': {'ros__parameters': {'controller': {'preprocess': {
            'lever_arm': list(scenario.imu.lever_arm),
            'mount_rpy': list(scenario.imu.mount_rpy)}}}},
        '/**/imu_preprocessor': {'ros__parameters': {'use_sim_time': True}},
        '/**/ukf': {'ros__parameters': {'use_sim_time': True}},
        '/**/mpc': {'ros__parameters': {'use_sim_time': True, 'lockstep': False,
                                    'reference_position': list(scenario.reference.position)}},
        '/**/sim': {'ros__parameters': {'scenario': args.scenario, 'duration': args.duration,
                                    'mode': 'realtime', 'wait_for_subscribers': 1,
                                    'realtime_factor': args.realtime_factor,
                                    'start_delay': 1.0}},
    }
    (tmp / 'params.yaml').write_text(yaml.safe_dump(params))
    ros_args = ['--params-file', str(tmp / 'params.yaml')]

    rclpy.init(domain_id=domain, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    probe = Node('latency_probe')
    # {stamp ns: (reception, source) wall ns}, from the middleware's message info; the probe
    # takes the serialised messages (no deserialisation) and reads header.stamp from the CDR
    imu_rx: dict[int, tuple[int, int]] = {}
    sp_rx: dict[int, tuple[int, int]] = {}

    def recorder(into):
        def on_message(cdr: bytes, info):
            sec, nanosec = CDR_STAMP.unpack_from(cdr, 4)     # after the encapsulation header
            into.setdefault(sec * 1_000_000_000 + nanosec,
                            (info['received_timestamp'], info['source_timestamp']))
        return on_message
    # queues for 4 x PROBE_READ_EVERY of IMU samples (the faster stream): read in bursts
    depth = math.ceil(4 * PROBE_READ_EVERY * scenario.imu.rate)
    subs = [(probe.create_subscription(msg_type, topic, lambda _: None,
                                       QoSProfile(depth=depth, reliability=reliability),
                                       raw=True), recorder(into))
            for msg_type, topic, reliability, into in (
                (Imu, interface.UGV_IMU, ReliabilityPolicy.BEST_EFFORT, imu_rx),
                (TwistStamped, interface.SETPOINT, ReliabilityPolicy.RELIABLE, sp_rx))]

    def read_queued() -> None:
        """Take every message queued at the probe, without an executor (what an executor's
        subscription callback does; the probe's Python runs only here, and the reception
        times were stamped by the middleware on arrival)."""
        for sub, on_message in subs:
            with sub.handle:
                while (taken := sub.handle.take_message(sub.msg_type, True)) is not None:
                    on_message(*taken)
    group = ProcessGroup(log_dir=tmp / 'logs', new_session=True)
    try:
        if args.composed:
            group.start('onboard', ros_args, module='coni_tracker.nodes.composed',
                        args=('--no-sim',))
        else:
            for name in ONBOARD:
                group.start(name, ros_args)
        group.start('sim', ros_args)
        nodes = [n for n in group.procs if n != 'sim'] + ['sim']
        deadline = time.monotonic() + args.duration + 120.0
        cpu0 = cpu1 = None      # CPU seconds per process at the first and the latest setpoint
        n_sp = 0
        while group.alive('sim') and time.monotonic() < deadline:
            time.sleep(PROBE_READ_EVERY)
            read_queued()
            if len(sp_rx) >= n_sp + (CPU_SAMPLE_EVERY if n_sp else 1):
                n_sp = len(sp_rx)
                cpu = {n: cpu_seconds(group.procs[n].popen.pid) for n in nodes}
                cpu['probe'] = time.process_time()
                cpu0, cpu1 = cpu0 or (cpu, max(sp_rx)), (cpu, max(sp_rx))
    finally:
        codes = group.stop()
        probe.destroy_node()
        rclpy.try_shutdown()

    dt_ns = 10_000_000
    ticks = sorted(k for k in sp_rx if k >= args.warmup * 1e9 and k % dt_ns == 0)
    if len(ticks) < 10:
        print(f'too few setpoints ({len(sp_rx)}); logs in {tmp / "logs"}', file=sys.stderr)
        return 1
    both = [k for k in ticks if k in imu_rx]
    lat = np.array([sp_rx[k][0] - imu_rx[k][0] for k in both]) * 1e-6
    lat_src = np.array([sp_rx[k][1] - imu_rx[k][1] for k in both]) * 1e-6
    expected = range(ticks[0], ticks[-1] + dt_ns, dt_ns)
    rx = np.array([sp_rx[k][0] for k in ticks])
    periods = np.diff(rx) * 1e-6                             # wall ms between setpoints
    wall_period_ms = dt_ns / 1e6 / args.realtime_factor      # nominal
    on_time = sum(1 for k in expected if k in sp_rx and k in imu_rx
                  and (sp_rx[k][0] - imu_rx[k][0]) * 1e-6 <= wall_period_ms) / len(expected)
    sim_s = (cpu1[1] - cpu0[1]) * 1e-9
    cpu = {n: (cpu1[0][n] - cpu0[0][n]) / sim_s for n in cpu1[0]} if sim_s > 0 else {}
    probe_cpu = cpu.pop('probe', 0.0)
    report = {
        'samples': len(lat), 'ticks_expected': len(expected),
        'median_ms': float(np.median(lat)), 'p90_ms': float(np.percentile(lat, 90)),
        'p99_ms': float(np.percentile(lat, 99)), 'max_ms': float(np.max(lat)),
        'source_median_ms': float(np.median(lat_src)),
        'source_p99_ms': float(np.percentile(lat_src, 99)),
        'period_mean_ms': float(np.mean(periods)), 'period_std_ms': float(np.std(periods)),
        'period_p1_p99_ms': [float(np.percentile(periods, 1)), float(np.percentile(periods, 99))],
        'on_time': on_time, 'realtime_factor': args.realtime_factor,
        'composed': args.composed,
        'cpu_per_sim_s': cpu, 'cpu_total_per_sim_s': sum(cpu.values()),
        'probe_cpu_per_sim_s': probe_cpu,
        'node_exit_codes': codes, 'cpus': os.cpu_count(),
        'host_python_s': host_py_s, 'host_numpy_us': host_numpy_us,
        'load_avg_1min': os.getloadavg()[0],
    }
    print(f'IMU -> setpoint latency over {len(lat)} ticks: median {report["median_ms"]:.2f} ms, '
          f'p90 {report["p90_ms"]:.2f} ms, p99 {report["p99_ms"]:.2f} ms, max '
          f'{report["max_ms"]:.2f} ms (targets: median <= {TARGETS["median_ms"]}, p99 <= '
          f'{TARGETS["p99_ms"]})')
    print(f'controller period (nominal {wall_period_ms:g} ms wall): mean '
          f'{report["period_mean_ms"]:.2f} ms, std '
          f'{report["period_std_ms"]:.2f} ms, p1..p99 {report["period_p1_p99_ms"][0]:.2f}..'
          f'{report["period_p1_p99_ms"][1]:.2f} ms; on time {100 * on_time:.1f} % '
          f'(target >= {100 * TARGETS["on_time"]:.0f} %)')
    print(f'writer to writer (simulator IMU -> MPC setpoint): median '
          f'{report["source_median_ms"]:.2f} ms, p99 {report["source_p99_ms"]:.2f} ms')
    print('CPU seconds per simulated second: '
          + ', '.join(f'{n} {c:.2f}' for n, c in cpu.items())
          + f' (total {report["cpu_total_per_sim_s"]:.2f}; this probe {probe_cpu:.2f})')
    print(f'machine: {os.cpu_count()} CPUs, load average {report["load_avg_1min"]:.2f}, host '
          f'reference {host_py_s:.2f} s per 10^7 Python additions, {host_numpy_us:.1f} us per '
          f'small-numpy call (bench_controller.py); node logs in {tmp / "logs"}')
    print(json.dumps(report))
    return 0


def cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of a process so far (/proc/PID/stat; 0 once it is gone)."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


if __name__ == '__main__':
    sys.exit(main())
