"""Benchmark: does a normal-priority process stall a real-time one through the middleware?

    python benchmarks/bench_dds_stall.py [--seconds 150] [--hogs 2] [--transports default UDPv4]

For each Fast DDS transport setting (`default`: Fast DDS's own, shared memory + UDP; `UDPv4`:
what `coni_tracker.runtime.realtime_transports` picks for a node under --rt-priority) it
starts, on a random domain:
- a publisher process (TwistStamped at 100 Hz, RELIABLE KEEP_LAST 10 as the setpoint stream)
  and a subscriber process, every thread of both under SCHED_FIFO (`run_realtime`, as
  `--rt-priority` does);
- `--hogs` busy loops at the normal policy;
- a churn of ROS processes at the normal policy (one at nice -10 and one at nice 0, each with
  15 publishers and 15 subscriptions and a subscription of the stream, for 2 s, then the next
  pair): a simulator or a recorder starting and stopping beside the flight.
It counts publish calls that took over SLOW_PUBLISH and arrival gaps over SLOW_GAP at the
subscriber (nominal 10 ms). Needs root or CAP_SYS_NICE. The last line is JSON.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import time

SLOW_PUBLISH = 0.02     # [s]
SLOW_GAP = 0.03         # [s]
PERIOD = 0.01           # [s]
TOPIC = '/bench/stream'


def role_main(role: str, seconds: float) -> None:
    import rclpy
    from geometry_msgs.msg import TwistStamped

    from coni_tracker.nodes.interface import COMMAND_QOS
    from coni_tracker.runtime import run_realtime
    rclpy.init()
    node = rclpy.create_node(f'bench_{role}_{os.getpid()}')
    if role == 'churn':
        for i in range(15):
            node.create_publisher(TwistStamped, f'/bench/churn/p{i}', COMMAND_QOS)
            node.create_subscription(TwistStamped, f'/bench/churn/s{i}', lambda m: None,
                                     COMMAND_QOS)
        node.create_subscription(TwistStamped, TOPIC, lambda m: None, COMMAND_QOS)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        return
    events: list[float] = []
    if role == 'pub':
        pub = node.create_publisher(TwistStamped, TOPIC, COMMAND_QOS)

        def tick():
            t0 = time.monotonic()
            pub.publish(TwistStamped())
            if time.monotonic() - t0 > SLOW_PUBLISH:
                events.append(time.monotonic() - t0)
        node.create_timer(PERIOD, tick)
    else:
        last = [None]

        def on_message(_msg):
            t = time.monotonic()
            if last[0] is not None and t - last[0] > SLOW_GAP:
                events.append(t - last[0])
            last[0] = t
        node.create_subscription(TwistStamped, TOPIC, on_message, COMMAND_QOS)
    run_realtime(10)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    print(json.dumps(events), flush=True)


def measure(transports: str, seconds: float, hogs: int) -> dict:
    env = {**os.environ, 'ROS_DOMAIN_ID': str(random.randint(100, 200))}
    env.pop('FASTDDS_BUILTIN_TRANSPORTS', None)
    if transports != 'default':
        env['FASTDDS_BUILTIN_TRANSPORTS'] = transports
    me = [sys.executable, __file__, '--role']
    procs = {role: subprocess.Popen([*me, role, str(seconds + 2.0)], env=env, text=True,
                                    stdout=subprocess.PIPE) for role in ('sub', 'pub')}
    hog_procs = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
                 for _ in range(hogs)]
    churn_env = {k: v for k, v in env.items() if k != 'FASTDDS_BUILTIN_TRANSPORTS'}
    churns = 0
    try:
        time.sleep(2.0)
        end = time.monotonic() + seconds
        while time.monotonic() < end and all(p.poll() is None for p in procs.values()):
            pair = [subprocess.Popen(['nice', '-n', str(n), *me, 'churn', '2'], env=churn_env,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                    for n in (-10, 0)]
            for p in pair:
                p.wait()
            churns += 2
            time.sleep(0.5)
            print(f'  {transports}: {seconds - (end - time.monotonic()):.0f}/{seconds:g} s',
                  file=sys.stderr, flush=True)
        found = {}
        for role, p in procs.items():
            out, _ = p.communicate(timeout=30)
            if p.returncode != 0:
                raise RuntimeError(f'{role} process failed (exit {p.returncode}; root needed)')
            found[role] = json.loads(out.strip().splitlines()[-1])
    finally:
        for p in hog_procs + list(procs.values()):
            p.kill()
    return {'transports': transports, 'seconds': seconds, 'hogs': hogs, 'churn processes': churns,
            'slow publishes': len(found['pub']),
            'slow publish max ms': round(1e3 * max(found['pub'], default=0.0), 1),
            'subscriber gaps': len(found['sub']),
            'subscriber gap max ms': round(1e3 * max(found['sub'], default=0.0), 1)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seconds', type=float, default=150.0)
    p.add_argument('--hogs', type=int, default=2)
    p.add_argument('--transports', nargs='+', default=['default', 'UDPv4'])
    p.add_argument('--role', help=argparse.SUPPRESS)
    p.add_argument('role_seconds', nargs='?', type=float, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.role:
        role_main(args.role, args.role_seconds)
        return
    results = [measure(t, args.seconds, args.hogs) for t in args.transports]
    for r in results:
        print(f"{r['transports']:>8}: {r['slow publishes']} publish calls > "
              f"{1e3 * SLOW_PUBLISH:.0f} ms (max {r['slow publish max ms']} ms), "
              f"{r['subscriber gaps']} gaps > {1e3 * SLOW_GAP:.0f} ms at the subscriber (max "
              f"{r['subscriber gap max ms']} ms) in {r['seconds']:g} s beside {r['hogs']} busy "
              f"loops and {r['churn processes']} starting/stopping ROS processes")
    print(json.dumps(results))


if __name__ == '__main__':
    main()
