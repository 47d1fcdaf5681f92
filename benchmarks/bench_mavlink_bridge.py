"""Added latency of mavlink_bridge_node: ROS setpoint in -> SET_ATTITUDE_TARGET datagram out.

    python benchmarks/bench_mavlink_bridge.py [--duration 30] [--rate 100]

Starts the bridge as its own process (udpin on a free loopback port), plays the autopilot with
pymavlink (1 Hz heartbeat) and publishes /uav/cmd/rate_thrust at `rate` Hz from this process.
Each setpoint carries a unique stamp, which the bridge writes into time_boot_ms; the datagram's
arrival is matched to its publication time (one monotonic clock, one machine).

Prints the forwarded fraction, the latency the bridge adds (setpoint callback entry -> sendto
returned, measured by the bridge and reported per 1 s window in its /diagnostics: the median of
the window medians and the worst window p99) and the end-to-end latency (publish in this
process -> datagram received here: median / p99 / max), which also holds the DDS hop and the
executor's dispatch that every ROS subscriber of the setpoint pays, on the direct path too.
Targets for the added latency: median <= 1 ms, p99 <= 5 ms, >= 99.5 % forwarded.
The last line is JSON.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import threading
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=30.0, help='seconds of setpoints')
    ap.add_argument('--rate', type=float, default=100.0, help='setpoint rate [Hz]')
    args = ap.parse_args(argv)
    os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(102, 200))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped

    from coni_tracker.nodes import interface
    from coni_tracker.px4 import mav
    from coni_tracker.runtime import limit_blas_threads

    limit_blas_threads()
    port = mav.free_udp_port()
    bridge = subprocess.Popen([sys.executable, '-m', 'coni_tracker.nodes.mavlink_bridge_node',
                               '--ros-args', '-p', f'url:=udpin:127.0.0.1:{port}',
                               '--log-level', 'warn'])
    peer = mav.mavutil.mavlink_connection(f'udpout:127.0.0.1:{port}', source_system=1,
                                          source_component=1)
    arrivals: dict[int, float] = {}
    stop = threading.Event()

    def autopilot():
        next_hb = 0.0
        while not stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                peer.mav.heartbeat_send(mav.mavlink.MAV_TYPE_QUADROTOR,
                                        mav.mavlink.MAV_AUTOPILOT_PX4, 1, 0, 3)
                next_hb = now + 1.0
            peer.select(0.01)
            while (m := peer.recv_msg()) is not None:
                if m.get_type() == 'SET_ATTITUDE_TARGET':
                    arrivals.setdefault(m.time_boot_ms, time.monotonic())

    rclpy.init()
    node = rclpy.create_node('bench_mavlink_bridge')
    pub = node.create_publisher(TwistStamped, interface.SETPOINT, interface.COMMAND_QOS)
    diag: list[tuple[float, float]] = []     # per 1 s diagnostics window: (median, p99)

    def on_diag(msg):
        for s in msg.status:
            if 'mavlink_bridge' in s.name:
                v = {kv.key: kv.value for kv in s.values}
                if 'forward latency ms p99' in v and int(v.get('forwarded', '0')) > 0:
                    diag.append((float(v['forward latency ms median']),
                                 float(v['forward latency ms p99'])))
    node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, on_diag, 10)
    thread = threading.Thread(target=autopilot, daemon=True)
    thread.start()
    published: dict[int, float] = {}
    try:
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if pub.get_subscription_count() == 0:
            print('the bridge did not come up', file=sys.stderr)
            return 1
        time.sleep(2.0)                      # the bridge hears the heartbeat: link up
        period = 1.0 / args.rate
        n = int(args.duration * args.rate)
        t0 = time.monotonic()
        msg = TwistStamped()
        msg.twist.linear.z = 9.80665
        for k in range(n):
            target = t0 + k * period
            while (now := time.monotonic()) < target:
                rclpy.spin_once(node, timeout_sec=max(0.0, min(target - now, 0.002)))
            ms = 10_000 + k * 10                   # unique stamps (10 ms apart)
            msg.header.stamp.sec, msg.header.stamp.nanosec = ms // 1000, (ms % 1000) * 1_000_000
            published[ms] = time.monotonic()
            pub.publish(msg)
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        stop.set()
        thread.join(timeout=2.0)
        bridge.terminate()
        bridge.wait(timeout=10)
        node.destroy_node()
        rclpy.try_shutdown()
    lat = np.array([(arrivals[k] - t) * 1e3 for k, t in published.items() if k in arrivals])
    fraction = len(lat) / max(len(published), 1)
    load = os.getloadavg()[0]
    print(f'setpoints published: {len(published)} at {args.rate:g} Hz, forwarded: {len(lat)} '
          f'({100 * fraction:.2f} %, target >= 99.5 %)')
    report = {'published': len(published), 'forwarded_fraction': fraction,
              'load_avg_1min': load, 'cpus': os.cpu_count()}
    if diag:
        med, p99 = np.median([d[0] for d in diag]), max(d[1] for d in diag)
        print(f'added by the bridge, setpoint callback -> sendto (its diagnostics, {len(diag)} '
              f'windows of 1 s): median {med:.3f} ms (target <= 1), worst window p99 '
              f'{p99:.3f} ms (target <= 5)')
        report.update(bridge_median_ms=med, bridge_p99_ms=p99)
    if len(lat):
        print(f'end to end, ROS publish (other process) -> datagram received: median '
              f'{np.median(lat):.2f} ms, p99 {np.percentile(lat, 99):.2f} ms, max '
              f'{lat.max():.2f} ms (includes the DDS hop and executor dispatch that any ROS '
              f'subscriber of the setpoint pays, e.g. sim_node on the direct path)')
        report.update(e2e_median_ms=float(np.median(lat)),
                      e2e_p99_ms=float(np.percentile(lat, 99)), e2e_max_ms=float(lat.max()))
    print(f'load average {load:.2f} on {os.cpu_count()} cores')
    print(json.dumps(report))
    return 0


if __name__ == '__main__':
    sys.exit(main())
