"""coni-tracker-demo: the full ROS 2 stack against the simulator, recorded to a rosbag2 (MCAP).

    coni-tracker-demo [--scenario FILE] [--duration S] [--out DIR] [--mode lockstep|realtime]
                      [--realtime-factor F] [--uav-link ros|mavlink] [--mavlink URL]

Starts the simulator and the three onboard nodes (one process, composed_node --no-sim; three
with --separate), talking over DDS (localhost discovery, a random free ROS_DOMAIN_ID), records
every topic to DIR/bag with a `BagRecorder`
in this process, shows the simulated-time progress, and at the end stops the nodes (SIGINT),
closes the bag and prints coni-tracker-eval's metrics computed from the bag (plots, metrics.json
and series.npz in DIR; node logs in DIR/logs; recorder message counts in DIR/recorded.json).
The last stdout line is the metrics JSON.

MAVLink: `--uav-link mavlink` puts the simulated UAV behind the simulator's PX4-like endpoint
and adds `mavlink_bridge_node` (the bridge reads MPC_THR_HOVER, enters OFFBOARD by itself);
`--mavlink URL` flies a real autopilot (PX4 SITL: udpin:127.0.0.1:14540) in hybrid mode: the
simulator runs only the UGV in real time and takes the UAV from the bridge's odometry. The UAV
takes off to the reference while the UGV waits (`--takeoff-time`, prepended at rest), flies the
scenario, then lands (MAV_CMD_NAV_LAND) and the demo waits for the disarm. An autopilot flies
in real time: in this mode every node runs on the system clock (no /clock, no lockstep), the
controller waits for the autopilot to fly its setpoints and takes off (mpc_node `engagement:
autopilot`), and the loop latency is compensated as measured.

Several UAVs (a scenario with `uavs:`): one onboard stack per UAV, each under the namespace
/NAME with its own reference; the bag holds each stack's topics under /NAME, the plots and
metrics of UAV NAME are in DIR/NAME, and the last line's `uavs` has each UAV's metrics, the
top level the worst UAV's (`worst_uav`) and `min_separation`, the least distance between two
UAVs [m] (from truth). The UAVs know nothing of each other: each stack tracks its own
reference, and a scenario keeps them apart by its references alone.

One module for one tool: its arguments, the set-up, the flight and the report are one
command's flow, each step a function of its own (`prepare`, `fly`, `report`).
"""
from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

from coni_tracker.nodes import interface
from coni_tracker.params import ConfigError
from coni_tracker.tools.launcher import (
    COMPOSED,
    ONBOARD,
    ProcessGroup,
    start_onboard,
    uav_mpc_parameters,
)

if TYPE_CHECKING:
    from sim_bridge.scenario import Scenario

FLIGHT_NICE = -10
"""Scheduling priority (nice) of the processes of a flight against an autopilot (the onboard
process(es), the bridge, the simulated UGV and its sensors): ahead of the recorder and of
everything else the computer runs."""
FLIGHT_RT_PRIORITY = 10
"""SCHED_FIFO priority of the onboard and bridge callbacks against an autopilot (their
--rt-priority): each tick runs the moment it is due, whatever else is ready to run."""
PX4_CONFIG = 'px4.yaml'
"""The controller config (in the package's config/) of --mavlink runs without --config:
PX4's rate limits, the actuation delay estimated online."""


ESTIMATION_TOPICS = (interface.MEASURED_IMU, interface.MEASURED_ACCEL, interface.PREVIEW_TWIST,
                     interface.PREVIEW_ACCEL, interface.ESTIMATE_TWIST, interface.ESTIMATE_ACCEL,
                     interface.CONFIDENCE)
"""The onboard nodes' intermediate outputs: one process publishes them only while another
process subscribes (the recorder with --record all)."""
VIEW_TOPICS = (interface.MPC_PREDICTION,)
"""Live views, built only while subscribed: recorded with --record all."""
FLIGHT_TOPICS = (interface.SETPOINT, interface.MPC_TELEMETRY, interface.MPC_CONFIG)
"""Outputs of the onboard nodes the recorder must have subscribed before the simulator starts
(with the estimation topics under --record all)."""


def port_number(text: str) -> int:
    value = int(text)
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f'{value} is not a port (0..65535)')
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='coni-tracker-demo', description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='high_dynamic',
                   help='scenario YAML or the name of a shipped one (default high_dynamic)')
    p.add_argument('--duration', type=float, help='simulated seconds (default: the scenario\'s)')
    p.add_argument('--out', type=Path, default=Path('out/demo'),
                   help='output directory (default out/demo); DIR/bag is replaced')
    p.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep',
                   help='lockstep (default: results independent of machine load) or realtime')
    p.add_argument('--realtime-factor', type=float, default=1.0,
                   help='realtime mode: simulated seconds per wall second (default 1)')
    p.add_argument('--config', type=Path, help='controller YAML (default: built-in defaults)')
    p.add_argument('--params-file', type=Path,
                   help='extra ROS parameters file, applied before the demo\'s own settings')
    p.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID (default: a random free one)')
    p.add_argument('--timeout', type=float, default=0.0,
                   help='give up after this many wall seconds (default: 20 x duration + 60)')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.add_argument('--uav-link', choices=('ros', 'mavlink'), default='ros',
                   help='mavlink: the setpoints reach the simulated UAV through '
                        'mavlink_bridge_node and the simulator\'s PX4-like endpoint')
    p.add_argument('--sim-hover-throttle', type=float, default=0.5,
                   help='--uav-link mavlink: the simulated vehicle\'s MPC_THR_HOVER')
    p.add_argument('--bridge-hover-throttle', type=float,
                   help='the bridge flies with this hover_throttle instead of reading '
                        'MPC_THR_HOVER (e.g. to try coni-tracker-thrust-cal)')
    p.add_argument('--mavlink', metavar='URL',
                   help='fly the autopilot at URL (hybrid: only the UGV is simulated, real '
                        'time); PX4 SITL: udpin:127.0.0.1:14540')
    p.add_argument('--setpoint-mode', choices=('rates', 'attitude'), default='rates',
                   help='MAVLink: what the bridge sends, body rates + thrust (default) or the '
                        'attitude target + thrust (the autopilot closes the attitude loop)')
    p.add_argument('--takeoff-time', type=float, default=8.0,
                   help='--mavlink: seconds at rest prepended to the scenario for the take-off')
    p.add_argument('--latency', type=float, metavar='S',
                   help='controller.mpc.latency for this run [s], the setpoint-to-actuation '
                        'delay, fixed (not estimated online); default: the config\'s')
    p.add_argument('--separate', action='store_true',
                   help='run the three onboard nodes as three processes (default: one process, '
                        'composed_node --no-sim, the recommended onboard deployment)')
    p.add_argument('--record', choices=('all', 'flight'),
                   help='all: every topic (the estimation plots need the onboard nodes\' '
                        'intermediate topics); flight: all but those and the predicted path '
                        '(they are then not published at all: the onboard CPU of a '
                        'deployment). Default: flight '
                        'with --mavlink, else all')
    p.add_argument('--foxglove', type=port_number, metavar='PORT',
                   help='serve a live view of the flight on ws://127.0.0.1:PORT for Foxglove '
                        '(Open connection -> Foxglove WebSocket; 0: a free port, printed)')
    p.add_argument('--land-timeout', type=float, default=30.0,
                   help='--mavlink: wall seconds to wait for the disarm after the landing')
    return p


def demo_params(scenario_arg: str, scenario, args) -> dict:
    """The ROS parameters of one demo run (the simulator's geometry for the controller)."""
    from coni_tracker.paths import config_dir
    config = args.config or (config_dir() / PX4_CONFIG if args.mavlink else None)
    config_file = str(config.resolve()) if config else ''
    lockstep = args.mode == 'lockstep'
    sim_time = not args.mavlink          # a real autopilot flies on the system clock
    params = {
        '/**': {'ros__parameters': {
            'config_file': config_file,
            'controller': {'preprocess': {'lever_arm': [float(v) for v in scenario.imu.lever_arm],
                                          'mount_rpy': [float(v) for v in scenario.imu.mount_rpy]}},
        }},
        '/**/imu_preprocessor': {'ros__parameters': {'use_sim_time': sim_time}},
        '/**/ukf': {'ros__parameters': {'use_sim_time': sim_time}},
        '/**/mpc': {'ros__parameters': {'use_sim_time': sim_time, 'lockstep': lockstep}},
        '/**/sim': {'ros__parameters': {
            'scenario': scenario_arg, 'duration': float(scenario.duration), 'mode': args.mode,
            'realtime_factor': float(args.realtime_factor),
            'wait_for_subscribers': 2, 'exit_at_end': True, 'start_delay': 1.0}},
    }
    for uav in scenario.fleet:            # each UAV's stack: its reference, its body frame
        if uav.name:
            params[f'/{uav.name}/mpc'] = {'ros__parameters': uav_mpc_parameters(uav)}
        else:
            params['/**/mpc']['ros__parameters'].update(uav_mpc_parameters(uav))
    if args.mavlink or args.uav_link == 'mavlink':
        params['/**/mpc']['ros__parameters'].update(
            engagement='autopilot', body_rates_topic=interface.MAVLINK_ODOM,
            publish_attitude=args.setpoint_mode == 'attitude')
        from coni_tracker.px4.config import BridgeConfig
        bridge = {'use_sim_time': sim_time, 'auto_offboard': True, 'auto_arm': True,
                  'setpoint_mode': args.setpoint_mode,
                  # a simulated autopilot's truth for the relative sensor (PX4 SITL SIH)
                  'stream_rates': [*BridgeConfig().stream_rates, 'HIL_STATE_QUATERNION:100']}
        sim = params['/**/sim']['ros__parameters']
        if args.mavlink:
            bridge['url'] = args.mavlink
            sim['uav_link'] = 'external'
        else:
            from coni_tracker.px4.mav import free_udp_port
            port = free_udp_port()
            bridge.update(url=f'udpin:127.0.0.1:{port}', hover_throttle_source='autopilot')
            sim.update(uav_link='mavlink', mavlink_url=f'udpout:127.0.0.1:{port}',
                       mavlink_hover_throttle=float(args.sim_hover_throttle))
        if args.bridge_hover_throttle is not None:
            bridge.update(hover_throttle_source='parameter',
                          hover_throttle=float(args.bridge_hover_throttle))
        params['/**/mavlink_bridge'] = {'ros__parameters': bridge}
    if args.latency is not None:
        params['/**/mpc']['ros__parameters']['controller'] = {
            'mpc': {'latency': float(args.latency), 'latency_estimate': False}}
    return params


def with_takeoff(scenario, seconds: float) -> dict:
    """The scenario as a mapping with `seconds` at rest prepended (hybrid take-off)."""
    from coni_tracker.params import to_dict
    data = to_dict(scenario)
    rest = {'duration': float(seconds), 'accel': 0.0, 'yaw_accel': 0.0}
    data['ugv']['segments'] = [rest, *data['ugv']['segments']]
    data['duration'] = float(scenario.duration + seconds)
    return data


def pick_domain(requested: int | None) -> int:
    """`requested`, else a random domain in 1..101 with no participant seen on it."""
    if requested is not None:
        return requested
    import rclpy
    for _ in range(10):
        domain = random.randint(1, 101)
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        node = rclpy.create_node('coni_tracker_domain_probe', context=ctx)
        time.sleep(0.6)
        busy = [n for n in node.get_node_names() if n != 'coni_tracker_domain_probe']
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        if not busy:
            return domain
    return domain


def _clean_bag_dir(bag: Path) -> None:
    if not bag.exists():
        return
    looks_like_bag = (bag / 'metadata.yaml').exists() or any(bag.glob('*.mcap'))
    if not looks_like_bag:
        raise SystemExit(f'coni-tracker-demo: error: {bag} exists and is not a bag; '
                         'choose another --out')
    shutil.rmtree(bag)


@dataclass
class Setup:
    """What a demo run flies: its files, scenario and processes."""
    out: Path
    bag: Path
    scenario: Scenario
    params_path: Path
    nodes: tuple[str, ...]

    @property
    def uavs(self) -> list[str]:
        """The UAVs' names, each its stack's namespace ('': one UAV, no namespace)."""
        return [u.name for u in self.scenario.fleet]


@dataclass
class Flight:
    """How the processes ran: the recorder's counts, their exit codes, CPU shares and the log
    tails of those that failed."""
    status: str
    codes: dict[str, int]
    counts: dict[str, int]
    cpu: dict[str, float]
    domain: int
    wall: float
    tails: dict[str, str]


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    setup = prepare(args)
    if isinstance(setup, int):
        return setup
    return report(args, setup, fly(args, setup))


def prepare(args) -> Setup | int:
    """Check the arguments, write DIR/params.yaml (and DIR/scenario.yaml with the take-off
    against an autopilot); an exit code on bad arguments."""
    from sim_bridge.scenario import load_scenario
    try:
        if args.duration is not None and not args.duration > 0.0:
            raise ConfigError(f'--duration {args.duration}: must be > 0 s')
        if args.params_file is not None and not args.params_file.is_file():
            raise ConfigError(f'--params-file {args.params_file}: no such file')
        if args.out.exists() and not args.out.is_dir():
            raise ConfigError(f'--out {args.out}: exists and is not a directory')
        overrides = {'duration': args.duration} if args.duration else None
        scenario = load_scenario(args.scenario, overrides)
        if args.config:
            from coni_tracker.config import load_controller_config
            load_controller_config(args.config)          # a bad file: one line, exit 2
        if args.latency is not None and not 0.0 <= args.latency <= 0.2:
            raise ConfigError(f'--latency {args.latency}: must lie in [0, 0.2] s')
        if scenario.uavs and (args.mavlink or args.uav_link != 'ros'):
            raise ConfigError(f'--scenario {args.scenario}: {len(scenario.uavs)} UAVs (uavs:) '
                              'fly with the simulator\'s UAVs over ROS only (no --mavlink, '
                              '--uav-link ros)')
    except ConfigError as exc:
        print(f'coni-tracker-demo: error: {exc}', file=sys.stderr)
        return 2
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    bag = out / 'bag'
    _clean_bag_dir(bag)
    scenario_arg = args.scenario
    nodes = ONBOARD if args.separate else (COMPOSED,)
    if args.mavlink or args.uav_link == 'mavlink':
        nodes = (*nodes, 'mavlink_bridge')
    if args.mavlink:
        if args.mode != 'realtime':
            print('coni-tracker-demo: --mavlink flies a real autopilot: real-time mode',
                  file=sys.stderr)
            args.mode = 'realtime'
        if args.realtime_factor != 1.0:
            print('coni-tracker-demo: error: --mavlink flies a real autopilot in real time: '
                  '--realtime-factor must be 1', file=sys.stderr)
            return 2
        path = out / 'scenario.yaml'
        path.write_text(yaml.safe_dump(with_takeoff(scenario, args.takeoff_time),
                                       sort_keys=False))
        scenario, scenario_arg = load_scenario(path), str(path.resolve())
    params_path = out / 'params.yaml'
    params = demo_params(scenario_arg, scenario, args)
    params_path.write_text(yaml.safe_dump(params, sort_keys=False))
    config_file = params['/**']['ros__parameters']['config_file']
    if config_file:
        print(f'coni-tracker-demo: controller config {config_file}', file=sys.stderr)
    return Setup(out, bag, scenario, params_path, nodes)


def fly(args, setup: Setup) -> Flight:
    """Start the processes, record until the scenario (and against an autopilot, the landing)
    ends, stop them; Ctrl-C, SIGTERM and a failed process end the run early (`status`)."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    domain = pick_domain(args.domain_id)
    os.environ['ROS_DOMAIN_ID'] = str(domain)

    import rclpy
    from rosgraph_msgs.msg import Clock

    from coni_tracker.nodes.conversions import stamp_to_sec
    from coni_tracker.nodes.process import make_executor, spin_for
    from coni_tracker.tools.progress import progress_bar
    from coni_tracker.tools.recorder import BagRecorder

    def on_signal(signum, frame):
        raise KeyboardInterrupt
    for sig in (signal.SIGINT, signal.SIGTERM):     # also when started with SIGINT ignored
        signal.signal(sig, on_signal)

    scenario, nodes = setup.scenario, setup.nodes
    rclpy.init(domain_id=domain, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    record_all = (args.record or ('flight' if args.mavlink else 'all')) == 'all'
    recorder = BagRecorder(setup.bag, exclude=() if record_all else map(
        interface.absolute, (*ESTIMATION_TOPICS, *VIEW_TOPICS)))
    onboard_topics = [interface.absolute(t, f'/{ns}') for ns in setup.uavs for t in (
        (*ESTIMATION_TOPICS, *FLIGHT_TOPICS) if record_all else FLIGHT_TOPICS)]
    progress = {'t': 0.0, 'origin': None}

    def on_clock(m) -> None:           # /clock: scenario time (plus the start's system time
        t = stamp_to_sec(m.clock)      # when the UAV is a real autopilot's)
        if progress['origin'] is None:
            progress['origin'] = t if args.mavlink else 0.0
        progress['t'] = t - progress['origin']
    recorder.create_subscription(Clock, interface.CLOCK, on_clock, interface.CLOCK_SUB_QOS)
    executor = make_executor()                   # the EventsExecutor: ~6x less CPU per message
    executor.add_node(recorder)
    view = None
    group = ProcessGroup(log_dir=setup.out / 'logs', new_session=True)
    ros_args = []
    if args.params_file:
        ros_args += ['--params-file', str(args.params_file.resolve())]
    ros_args += ['--params-file', str(setup.params_path.resolve())]
    timeout = args.timeout or 20.0 * scenario.duration + 60.0
    print(f'coni-tracker-demo: {scenario.name}, {scenario.duration:g} s, {args.mode}, '
          f'ROS_DOMAIN_ID={domain}, bag {setup.bag}', file=sys.stderr)
    wall0 = time.monotonic()
    cpu: dict[str, float] = {}
    status = 'ok'
    try:
        if args.foxglove is not None:
            view = start_live_view(args.foxglove, scenario.fleet[0])
            executor.add_node(view)
        # against an autopilot the flight runs ahead of the recorder and of everything else
        # on the computer; the onboard nodes' and the bridge's callbacks ahead of all of them
        nice, rt = (FLIGHT_NICE, FLIGHT_RT_PRIORITY) if args.mavlink else (0, 0)
        for ns in setup.uavs:
            start_onboard(group, ros_args, args.separate, nice, rt, namespace=ns)
        if 'mavlink_bridge' in nodes:
            group.start('mavlink_bridge', ros_args, nice=nice, rt_priority=rt)
        while not recorder.subscribed(onboard_topics):
            spin_for(executor, 0.1)
            _check_children(group)
            if time.monotonic() - wall0 > 60.0:
                raise RuntimeError('the onboard nodes did not come up within 60 s')
        group.start('sim', ros_args, nice=nice)
        cpu0, own0, wall_run0 = group.cpu_seconds(), time.process_time(), time.monotonic()
        cpu_last = dict(cpu0)
        with progress_bar(total=round(scenario.duration, 2), unit='sim s', disable=args.quiet,
                          bar_format='{l_bar}{bar}| {n:.2f}/{total:.2f} sim s '
                                     '[{elapsed}<{remaining}]') as bar:
            while group.alive('sim'):
                spin_for(executor, 0.05)
                cpu_last.update(group.cpu_seconds())        # the simulator's last sample too
                bar.update(round(min(progress['t'], bar.total) - bar.n, 2))
                _check_children(group)
                if time.monotonic() - wall0 > timeout:
                    raise RuntimeError(f'no end of simulation within {timeout:g} s')
            bar.update(round(scenario.duration - bar.n, 2))
        cpu = _cpu_fractions(cpu0, cpu_last, time.process_time() - own0,
                             time.monotonic() - wall_run0)
        if group.poll().get('sim') != 0:
            raise RuntimeError(f'the simulator failed:\n{group.tail("sim")}')
        if args.mavlink:
            land_and_disarm(recorder, executor, args.land_timeout)
        end = time.monotonic() + 1.0           # in-flight messages and the last diagnostics
        while time.monotonic() < end:
            spin_for(executor, 0.05)
    except KeyboardInterrupt:
        status = 'interrupted'
    except RuntimeError as exc:
        status = f'error: {exc}'
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):  # a second Ctrl-C must not cut the clean-up
            signal.signal(sig, signal.SIG_IGN)
        codes = group.stop()
        recorder.close()
        counts = dict(recorder.counts)
        executor.shutdown()
        recorder.destroy_node()
        if view is not None:
            view.destroy_node()
        rclpy.try_shutdown()
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    return Flight(status, codes, counts, cpu, domain, time.monotonic() - wall0,
                  {name: group.tail(name) for name, code in codes.items() if code != 0})


def start_live_view(port: int, uav):
    """The Foxglove server of --foxglove (`coni_tracker.tools.live_view`) showing `uav` (a
    `UavEntry`; of several, the first); RuntimeError naming the option when the port is
    taken."""
    from coni_tracker.tools.live_view import LiveView
    try:
        view = LiveView(port, uav.reference.position, namespace=uav.name)
    except RuntimeError as exc:
        raise RuntimeError(f'--foxglove {port}: {exc}') from None
    which = f' of UAV {uav.name}' if uav.name else ''
    print(f'coni-tracker-demo: live view{which} on ws://127.0.0.1:{view.port} (Foxglove: Open '
          'connection -> Foxglove WebSocket)', file=sys.stderr, flush=True)
    return view


def report(args, setup: Setup, flight: Flight) -> int:
    """DIR/recorded.json, then the metrics from the bag (plots, metrics.json, series.npz);
    the exit code: 130 interrupted, 1 an error or a node that failed, else 0."""
    out, wall, cpu, counts = setup.out, flight.wall, flight.cpu, flight.counts
    (out / 'recorded.json').write_text(json.dumps(
        {'counts': counts, 'exit_codes': flight.codes, 'domain_id': flight.domain,
         'wall_s': wall, 'cpu': cpu, 'status': flight.status}, indent=2))
    failed = {n: c for n, c in flight.codes.items() if c != 0}
    print(f'coni-tracker-demo: {flight.status}; {sum(counts.values())} messages on '
          f'{len(counts)} topics in {wall:.1f} s wall; node exit codes {flight.codes}',
          file=sys.stderr)
    if flight.status != 'ok':
        return 130 if flight.status == 'interrupted' else 1
    for name, tail in flight.tails.items():
        print(f'--- {name} log (tail) ---\n{tail}', file=sys.stderr)
    metrics = analyze_flight(setup, out)
    metrics['wall_s'] = wall
    metrics['realtime_factor'] = setup.scenario.duration / wall
    metrics['cpu'] = cpu
    print(f"RMSE {100 * metrics['rmse']:.2f} cm, steady-state {100 * metrics['ss_rmse']:.2f} cm, "
          f"max {100 * metrics['max_error']:.2f} cm, violations "
          f"{100 * metrics['violations']:.1f} %, solve median {metrics['solve_ms']['median']:.2f}"
          f" ms; plots in {out}{'/<UAV>' if setup.scenario.uavs else ''}", file=sys.stderr)
    if cpu:
        print('coni-tracker-demo: CPU while the scenario ran (share of one core): ' + ', '.join(
            f'{name} {100 * share:.0f} %' for name, share in cpu.items()), file=sys.stderr)
    for line in metrics['warnings']:
        print(f'coni-tracker-demo: warning: {line}', file=sys.stderr)
    print(json.dumps(metrics))
    return 1 if failed else 0


def analyze_flight(setup: Setup, out: Path) -> dict:
    """The metrics of the bag (plots, metrics.json, series.npz in `out`); of several UAVs,
    each one's in out/NAME, `uavs: {NAME: metrics}`, the worst UAV's (highest RMSE) at the
    top level with `worst_uav`, and `min_separation` [m]."""
    from coni_tracker.tools.analyze import analyze, min_separation, read_bag, write_outputs
    if not setup.scenario.uavs:
        series, metrics, info = analyze(read_bag(setup.bag))
        write_outputs(series, metrics, info, out)
        return metrics
    per_uav = {}
    for name in setup.uavs:
        series, metrics, info = analyze(read_bag(setup.bag, namespace=name))
        write_outputs(series, metrics, info, out / name)
        per_uav[name] = metrics
        print(f'coni-tracker-demo: UAV {name}: RMSE {100 * metrics["rmse"]:.2f} cm, max '
              f'{100 * metrics["max_error"]:.2f} cm', file=sys.stderr)
    worst = max(per_uav, key=lambda name: per_uav[name]['rmse'])
    separation = min_separation(setup.bag, setup.uavs)
    print(f'coni-tracker-demo: least distance between two UAVs {separation:.2f} m',
          file=sys.stderr)
    return {**per_uav[worst], 'worst_uav': worst, 'min_separation': separation,
            'uavs': per_uav}


def land_and_disarm(node, executor, timeout: float) -> None:
    """Ask the bridge for MAV_CMD_NAV_LAND, then wait for the autopilot to disarm."""
    from std_msgs.msg import Bool
    from std_srvs.srv import Trigger

    from coni_tracker.nodes.process import spin_for
    armed = {'value': True}
    node.create_subscription(Bool, interface.MAVLINK_ARMED,
                             lambda m: armed.__setitem__('value', m.data), interface.LATCHED_QOS)
    client = node.create_client(Trigger, f'{interface.MAVLINK_NS}/land')
    if not client.wait_for_service(timeout_sec=5.0):
        raise RuntimeError('the bridge\'s land service is not available')
    deadline = time.monotonic() + timeout
    sent = False
    while armed['value'] and time.monotonic() < deadline:
        if not sent:
            future = client.call_async(Trigger.Request())
            executor.spin_until_future_complete(future, timeout_sec=5.0)
            result = future.result()
            sent = result is not None and result.success
            print(f'coni-tracker-demo: land: {result.message if result else "no answer"}',
                  file=sys.stderr)
        spin_for(executor, 0.1)
    if armed['value']:
        raise RuntimeError(f'the autopilot did not land and disarm within {timeout:g} s')
    print('coni-tracker-demo: landed and disarmed', file=sys.stderr)


def _cpu_fractions(before: dict, after: dict, own: float, wall: float) -> dict[str, float]:
    """{process: CPU time / wall time} over the scenario, this process as 'recorder'."""
    out = {name: (after[name] - before[name]) / wall for name in after if name in before}
    out['recorder'] = own / wall
    return out


def _check_children(group: ProcessGroup) -> None:
    """RuntimeError if a node process other than the simulator (which ends the run) exited."""
    for name, code in group.poll().items():
        if name != 'sim':
            raise RuntimeError(f'{name} exited with code {code}:\n{group.tail(name)}')


if __name__ == '__main__':
    sys.exit(main())
