"""Added latency of mavlink_bridge_node: ROS setpoint in -> SET_ATTITUDE_TARGET datagram out.

    python benchmarks/bench_mavlink_bridge.py [--duration 30] [--rate 100]
                                              [--attack truncated|flood|ports]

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

`--attack` sends bad traffic to the bridge's UDP port from other local sockets (a process of
its own) during the middle third of the run, and the figures are printed for the thirds
before, during and after it:
  truncated  MAVLink 2 frames cut short, 200 datagrams/s from one socket
  flood      random bytes (1-300 per datagram), 10000 datagrams/s from 64 sockets
  ports      a GCS HEARTBEAT once a second from each of 1000 sockets
It also prints how many datagrams the attacking sockets received from the bridge's port, and
the bridge's own counts (its last /diagnostics). The last line is JSON.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import random
import subprocess
import sys
import threading
import time

import numpy as np

from coni_tracker.frames import GRAVITY

ATTACKS = {'truncated': (1, 200.0), 'flood': (64, 10_000.0), 'ports': (1000, 1000.0)}
"""Attack kind -> (sockets, datagrams per second)."""
PHASES = ('before', 'during', 'after')


def attack(kind: str, port: int, pipe) -> None:
    """The attacking process: waits for (start, end, stop) on `pipe` (time.monotonic()), sends
    from `start` to `end`, counts what its sockets receive from the bridge's port until `stop`,
    sends back (datagrams sent, datagrams received from the bridge)."""
    import socket

    from coni_tracker.px4 import mav
    mavlink = mav.mavlink
    sockets, rate = ATTACKS[kind]
    rng = random.Random(1)
    gcs = bytes(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3).pack(
        mavlink.MAVLink(None, srcSystem=255, srcComponent=190)))
    px4 = bytes(mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0, 3).pack(
        mavlink.MAVLink(None, srcSystem=1, srcComponent=1)))
    if kind == 'truncated':      # a long frame's header alone, a heartbeat cut in its payload
        payloads = [bytes([0xFD, 255, 0, 0, 0, 1, 1, 33, 0, 0]), px4[:15]]
    elif kind == 'flood':
        payloads = [rng.randbytes(rng.randrange(1, 301)) for _ in range(256)]
    else:
        payloads = [gcs]
    socks = []
    for _ in range(sockets):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(('127.0.0.1', 0))
        sock.setblocking(False)
        socks.append(sock)
    start, end, stop = pipe.recv()
    sent = received = 0

    def drain():
        nonlocal received
        for sock in socks:
            while True:
                try:
                    _, source = sock.recvfrom(65536)
                except BlockingIOError:
                    break
                received += source[1] == port
    burst = 0.005                                # s between two bursts
    per_burst = rate * burst
    due = 0.0
    while (now := time.monotonic()) < stop:
        if start <= now < end:
            due += per_burst
            while due >= 1.0:
                payload = payloads[sent % len(payloads)]
                try:
                    socks[sent % len(socks)].sendto(payload, ('127.0.0.1', port))
                except BlockingIOError:
                    pass
                sent += 1
                due -= 1.0
        drain()
        time.sleep(burst)
    drain()
    pipe.send((sent, received))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=30.0, help='seconds of setpoints')
    ap.add_argument('--rate', type=float, default=100.0, help='setpoint rate [Hz]')
    ap.add_argument('--attack', choices=sorted(ATTACKS),
                    help='bad traffic from other local sockets in the middle third')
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
    attacker = pipe = None
    if args.attack:
        ctx = multiprocessing.get_context('spawn')
        pipe, child = ctx.Pipe()
        attacker = ctx.Process(target=attack, args=(args.attack, port, child), daemon=True)
        attacker.start()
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
    diag: list[tuple[float, float, float]] = []   # per 1 s window: (arrival, median, p99)
    last_diag: dict[str, str] = {}

    def on_diag(msg):
        for s in msg.status:
            if 'mavlink_bridge' in s.name:
                v = {kv.key: kv.value for kv in s.values}
                last_diag.update(v)
                if 'forward latency ms p99' in v and int(v.get('forwarded', '0')) > 0:
                    diag.append((time.monotonic(), float(v['forward latency ms median']),
                                 float(v['forward latency ms p99'])))
    node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, on_diag, 10)
    thread = threading.Thread(target=autopilot, daemon=True)
    thread.start()
    published: dict[int, float] = {}
    period = 1.0 / args.rate
    n = int(args.duration * args.rate)
    attacked = (0, 0)
    try:
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if pub.get_subscription_count() == 0:
            print('the bridge did not come up', file=sys.stderr)
            return 1
        time.sleep(2.0)                      # the bridge hears the heartbeat: link up
        t0 = time.monotonic()
        window = (t0 + args.duration / 3.0, t0 + 2.0 * args.duration / 3.0)
        if pipe is not None:
            pipe.send((*window, t0 + args.duration + 1.0))
        msg = TwistStamped()
        msg.twist.linear.z = GRAVITY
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
        if pipe is not None and pipe.poll(10.0):
            attacked = pipe.recv()
    finally:
        stop.set()
        thread.join(timeout=2.0)
        bridge.terminate()
        bridge.wait(timeout=10)
        if attacker is not None:
            attacker.terminate()
            attacker.join(timeout=5)
        node.destroy_node()
        rclpy.try_shutdown()
    load = os.getloadavg()[0]
    report = {'attack': args.attack, 'load_avg_1min': load, 'cpus': os.cpu_count()}
    phases = PHASES if args.attack else ('run',)
    for i, phase in enumerate(phases):
        lo, hi = (i * n) // len(phases), ((i + 1) * n) // len(phases)
        stamps = [10_000 + k * 10 for k in range(lo, hi)]
        lat = np.array([(arrivals[ms] - published[ms]) * 1e3 for ms in stamps
                        if ms in arrivals])
        fraction = len(lat) / max(len(stamps), 1)
        t_lo, t_hi = published[stamps[0]] + 1.0, published[stamps[-1]] + 1.0
        windows = [d for d in diag if t_lo <= d[0] <= t_hi]     # 1 s windows inside it
        r = {'published': len(stamps), 'forwarded_fraction': fraction}
        line = (f'{phase}: setpoints published: {len(stamps)} at {args.rate:g} Hz, '
                f'forwarded: {len(lat)} ({100 * fraction:.2f} %, target >= 99.5 %)')
        if windows:
            med, p99 = np.median([d[1] for d in windows]), max(d[2] for d in windows)
            line += (f'; added by the bridge, setpoint callback -> sendto (its diagnostics, '
                     f'{len(windows)} windows of 1 s): median {med:.3f} ms (target <= 1), '
                     f'worst window p99 {p99:.3f} ms (target <= 5)')
            r.update(bridge_median_ms=med, bridge_p99_ms=p99)
        if len(lat):
            line += (f'; end to end, ROS publish (other process) -> datagram received: median '
                     f'{np.median(lat):.2f} ms, p99 {np.percentile(lat, 99):.2f} ms, max '
                     f'{lat.max():.2f} ms')
            r.update(e2e_median_ms=float(np.median(lat)),
                     e2e_p99_ms=float(np.percentile(lat, 99)), e2e_max_ms=float(lat.max()))
        print(line)
        report[phase] = r
    if args.attack:
        counts = {k: last_diag.get(k, 'n/a') for k in (
            'link losses', 'bad messages', 'datagrams from other addresses')}
        print(f'attack {args.attack}: {attacked[0]} datagrams sent, {attacked[1]} received from '
              f'the bridge by the attacking sockets; bridge: ' + ', '.join(
                  f'{k} {v}' for k, v in counts.items()))
        report.update(attack_sent=attacked[0], attack_received=attacked[1], **counts)
    print('(end to end includes the DDS hop and executor dispatch that any ROS subscriber of '
          'the setpoint pays, e.g. sim_node on the direct path)')
    print(f'load average {load:.2f} on {os.cpu_count()} cores')
    print(json.dumps(report))
    return 0

if __name__ == '__main__':
    sys.exit(main())
