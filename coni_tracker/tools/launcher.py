"""coni-tracker-launch: what the launch files start, without `ros2 launch`.

    coni-tracker-launch sim      [--params-file F] [--scenario S] [--mode lockstep|realtime]
    coni-tracker-launch onboard  [--params-file F]
    coni-tracker-launch px4      [--params-file F] [--bridge-params-file B]
    ... [--separate] [--rt-priority N]

`sim` is launch/sim.launch.py (simulator + the onboard nodes on simulated time), `onboard` is
launch/onboard.launch.py (the onboard nodes on the system clock), `px4` is launch/px4.launch.py
(the onboard nodes and mavlink_bridge_node, config/mavlink_bridge.yaml). The onboard nodes run
in one process (`composed_node --no-sim`; `--separate`: three, as composed:=false). Each
process gets the params file, then the deployment's settings the launch file gives it
(config/launch/<which>.yaml, sim_<mode>.yaml for sim), inherits the environment
(ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE) and the terminal. On Ctrl-C or SIGTERM every
node gets SIGINT (what `ros2 launch` sends), then SIGTERM and SIGKILL if it has not exited
after a timeout. `--rt-priority N` runs the onboard processes' and the bridge's callbacks
under SCHED_FIFO at priority N (`coni_tracker.runtime.run_realtime`).
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from coni_tracker.paths import config_dir
from coni_tracker.runtime import PARENT_ENV, add_rt_priority_argument

NODES = {
    # name: module (the console script of the same name is `ros2 run coni_tracker <exe>`)
    'imu_preprocessor': 'coni_tracker.nodes.imu_preprocessor_node',
    'ukf': 'coni_tracker.nodes.ukf_node',
    'mpc': 'coni_tracker.nodes.mpc_node',
    'sim': 'sim_bridge.sim_node',
    'mavlink_bridge': 'coni_tracker.nodes.mavlink_bridge_node',
}
ONBOARD = ('imu_preprocessor', 'ukf', 'mpc')
COMPOSED = 'onboard'
"""The process name of the three onboard nodes in one process (the demo's logs/onboard.log)."""


def default_params_file() -> Path:
    return config_dir() / 'ros_params.yaml'


def set_priority(pid: int, nice: int, own_session: bool) -> None:
    """Give process `pid` the scheduling priority `nice` (< 0 needs root or CAP_SYS_NICE).

    Where the kernel groups processes by session for scheduling (autogroup,
    /proc/sys/kernel/sched_autogroup_enabled, the default of most desktop and server
    kernels), a process's nice orders it only against its own session's processes; one that
    leads its own session (`own_session`) gets the same nice for its group too
    (/proc/PID/autogroup, sched(7)), or it would compete with every other session's work on
    equal terms whatever its nice."""
    os.setpriority(os.PRIO_PROCESS, pid, nice)
    if own_session and _autogroup_enabled():
        with open(f'/proc/{pid}/autogroup', 'w') as group:
            group.write(str(nice))


def _autogroup_enabled() -> bool:
    try:
        return Path('/proc/sys/kernel/sched_autogroup_enabled').read_text().strip() == '1'
    except OSError:                   # not a Linux kernel with autogroup
        return False


@dataclass
class NodeProcess:
    name: str
    popen: subprocess.Popen
    log: Path | None = None
    returncode: int | None = field(default=None)
    copier: threading.Thread | None = None


def _copy_to_file(pipe, path: Path) -> None:
    """A node's output, from its pipe to its log file as it comes. The node writes to a pipe,
    never to the disk itself: a write that the file system holds up (a journal commit can take
    hundreds of ms on a busy disk) would stall its loop, under SCHED_FIFO too."""
    with path.open('wb') as f:
        for chunk in iter(lambda: pipe.read1(65536), b''):
            f.write(chunk)
            f.flush()
    pipe.close()


class ProcessGroup:
    """Node processes started with `start` and stopped together with `stop`."""

    def __init__(self, env: dict | None = None, log_dir: Path | None = None,
                 new_session: bool = False):
        self.env = dict(os.environ if env is None else env)
        self.env[PARENT_ENV] = str(os.getpid())       # the nodes die with this process
        self.log_dir = Path(log_dir) if log_dir else None
        self.new_session = new_session
        self.procs: dict[str, NodeProcess] = {}
        self.priority_refused = False

    def start(self, name: str, ros_args: list[str], module: str | None = None,
              args: tuple[str, ...] = (), nice: int = 0, rt_priority: int = 0,
              namespace: str = '') -> NodeProcess:
        """Start node `name` (module `NODES[name]`, or `module` with program `args`: then the
        node names are the module's own, e.g. the composed process). `nice` < 0 raises its
        scheduling priority (root only; otherwise it runs at the normal one, said once);
        `rt_priority` > 0 runs its callbacks under SCHED_FIFO (the node's --rt-priority).
        `namespace`: its nodes run under /namespace; the process is then NAMESPACE/name
        (its log NAMESPACE/name.log)."""
        remap = [] if module else ['-r', f'__node:={name}']
        if namespace:
            remap += ['-r', f'__ns:=/{namespace}']
        rt = ('--rt-priority', str(rt_priority)) if rt_priority else ()
        cmd = [sys.executable, '-m', module or NODES[name], *args, *rt, '--ros-args', *remap,
               *ros_args]
        key = f'{namespace}/{name}' if namespace else name
        log = None
        if self.log_dir is not None:
            log = self.log_dir / f'{key}.log'
            log.parent.mkdir(parents=True, exist_ok=True)
        popen = subprocess.Popen(cmd, env=self.env,
                                 stdout=subprocess.PIPE if log else None,
                                 stderr=subprocess.STDOUT if log else None,
                                 start_new_session=self.new_session)
        copier = None
        if log is not None:
            copier = threading.Thread(target=_copy_to_file, args=(popen.stdout, log),
                                      name=f'log-{key}', daemon=True)
            copier.start()
        if nice:          # before the child starts its threads: they inherit the priority
            try:
                set_priority(popen.pid, nice, own_session=self.new_session)
            except OSError as exc:
                if not self.priority_refused:
                    print(f'coni-tracker: {key} runs at the normal priority ({exc.strerror}: '
                          'raising it needs root or CAP_SYS_NICE)', file=sys.stderr)
                self.priority_refused = True
        self.procs[key] = NodeProcess(key, popen, log, copier=copier)
        return self.procs[key]

    def poll(self) -> dict[str, int]:
        """{name: return code} of the processes that have exited."""
        done = {}
        for p in self.procs.values():
            if p.returncode is None:
                p.returncode = p.popen.poll()
            if p.returncode is not None:
                done[p.name] = p.returncode
        return done

    def alive(self, name: str) -> bool:
        return name in self.procs and name not in self.poll()

    def cpu_seconds(self) -> dict[str, float]:
        """{name: CPU time [s] (user + system) so far} of the running processes (Linux
        /proc; empty elsewhere)."""
        tick = os.sysconf('SC_CLK_TCK') if hasattr(os, 'sysconf') else 100
        out = {}
        for p in self.procs.values():
            try:
                fields = Path(f'/proc/{p.popen.pid}/stat').read_text().rsplit(')', 1)[1].split()
            except OSError:
                continue
            out[p.name] = (int(fields[11]) + int(fields[12])) / tick   # utime, stime
        return out

    def stop(self, names=None, timeout: float = 5.0, signalled: bool = False
             ) -> dict[str, int]:
        """SIGINT, then SIGTERM, then SIGKILL (each after `timeout`); returns the exit codes.

        signalled: the processes got SIGINT already (Ctrl-C in their terminal): wait first.
        """
        procs = [self.procs[n] for n in (names or list(self.procs)) if n in self.procs]
        if signalled:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline and any(p.popen.poll() is None for p in procs):
                time.sleep(0.05)
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            running = [p for p in procs if p.popen.poll() is None]
            if not running:
                break
            for p in running:
                try:
                    p.popen.send_signal(sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline and any(p.popen.poll() is None for p in running):
                time.sleep(0.05)
        for p in procs:
            p.returncode = p.popen.wait()
            if p.copier is not None:
                p.copier.join(timeout)          # the log's last lines
        return {p.name: p.returncode for p in procs}

    def tail(self, name: str, lines: int = 20) -> str:
        p = self.procs.get(name)
        if p is None or p.log is None or not p.log.exists():
            return ''
        return '\n'.join(p.log.read_text(errors='replace').splitlines()[-lines:])


def uav_mpc_parameters(uav) -> dict:
    """The mpc parameters of a scenario's UAV (a `UavEntry`): its reference and, in a fleet,
    its body frame (the simulator's NAME/uav)."""
    from coni_tracker.topics import UAV_FRAME, within
    out = {'reference_position': [float(v) for v in uav.reference.position],
           'reference_yaw': float(uav.reference.yaw)}
    if uav.name:
        out['body_frame_id'] = within(uav.name, UAV_FRAME)
    return out


def uav_stacks(scenario: str, settings: Path, namespace: str = '') -> list[tuple[str, Path]]:
    """The onboard stacks a simulated `scenario` (name or YAML path) needs, as [(namespace,
    settings file)]: one UAV, one stack in `namespace` with `settings`; several (`uavs:`), one
    per UAV NAME in namespace/NAME, each with `settings` plus its mpc's reference_position,
    reference_yaw and body_frame_id (the simulator's frame NAME/uav), written to a file of its
    own in a temporary directory. sim.launch.py and `coni-tracker-launch sim` both use it."""
    import yaml

    from sim_bridge.scenario import load_scenario
    fleet = load_scenario(scenario).uavs
    if not fleet:
        return [(namespace, settings)]
    base = yaml.safe_load(Path(settings).read_text()) or {}
    folder = Path(tempfile.mkdtemp(prefix='coni_tracker_uavs_'))
    stacks = []
    for uav in fleet:
        ns = f'{namespace.strip("/")}/{uav.name}'.strip('/')
        data = {**base, f'/{ns}/mpc': {'ros__parameters': uav_mpc_parameters(uav)}}
        path = folder / f'{uav.name}.yaml'
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        stacks.append((ns, path))
    return stacks


def _scenario_in(params: Path) -> str:
    """The simulator's `scenario` in a params file (its sim section), else its default."""
    import yaml

    from sim_bridge.sim_config import SimNodeConfig
    for key, section in (yaml.safe_load(params.read_text()) or {}).items():
        if key.rsplit('/', 1)[-1] == 'sim' and isinstance(section, dict):
            value = (section.get('ros__parameters') or {}).get('scenario')
            if value:
                return str(value)
    return SimNodeConfig().scenario


def settings_file(which: str, mode: str = 'lockstep') -> Path:
    """The deployment's settings the launch file `which` applies after the params file."""
    return config_dir() / 'launch' / (f'sim_{mode}.yaml' if which == 'sim' else f'{which}.yaml')


def start_onboard(group: ProcessGroup, ros_args: list[str], separate: bool = False,
                  nice: int = 0, rt_priority: int = 0, namespace: str = '') -> list[str]:
    """The onboard nodes as one process (`COMPOSED`) or three, under /`namespace`; returns
    the process names."""
    if separate:
        return [group.start(name, ros_args, nice=nice, rt_priority=rt_priority,
                            namespace=namespace).name for name in ONBOARD]
    return [group.start(COMPOSED, ros_args, module='coni_tracker.nodes.composed',
                        args=('--no-sim',), nice=nice, rt_priority=rt_priority,
                        namespace=namespace).name]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='coni-tracker-launch', description=__doc__.splitlines()[0])
    p.add_argument('which', choices=('sim', 'onboard', 'px4'), help='what to start')
    p.add_argument('--params-file', type=Path, default=None,
                   help='ROS parameters (default: the package\'s config/ros_params.yaml)')
    p.add_argument('--bridge-params-file', type=Path, default=None,
                   help='px4: MAVLink bridge parameters (default: config/mavlink_bridge.yaml)')
    p.add_argument('--scenario', help='sim: scenario YAML or name (overrides the params file)')
    p.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep',
                   help='sim: simulator mode (default lockstep)')
    p.add_argument('--separate', action='store_true',
                   help="the three onboard nodes as three processes (default: one process)")
    add_rt_priority_argument(p, 'the onboard and bridge processes')
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    params = args.params_file or default_params_file()
    if not params.exists():
        print(f'coni-tracker-launch: error: {params}: no such file', file=sys.stderr)
        return 2
    group = ProcessGroup()
    # the deployment's settings come last: entries of a later file win
    settings = settings_file(args.which, args.mode)
    base = ['--params-file', str(params), '--params-file', str(settings)]
    stacks = [('', settings)]
    if args.which == 'sim':
        from coni_tracker.params import ConfigError
        try:
            stacks = uav_stacks(args.scenario or _scenario_in(params), settings)
        except ConfigError as exc:
            print(f'coni-tracker-launch: error: scenario: {exc}', file=sys.stderr)
            return 2
    stop = {'requested': False}

    def on_term(signum, frame):
        stop['requested'] = True
    signal.signal(signal.SIGTERM, on_term)
    try:
        for namespace, uav_settings in stacks:
            start_onboard(group, ['--params-file', str(params), '--params-file',
                                  str(uav_settings)], args.separate,
                          rt_priority=args.rt_priority, namespace=namespace)
        if args.which == 'sim':
            group.start('sim', base + (['-p', f'scenario:={args.scenario}'] if args.scenario
                                       else []))
        elif args.which == 'px4':
            bridge = args.bridge_params_file or config_dir() / 'mavlink_bridge.yaml'
            group.start('mavlink_bridge', ['--params-file', str(bridge)],
                        rt_priority=args.rt_priority)
        while not stop['requested']:
            done = group.poll()
            if 'sim' in done or (done and args.which != 'sim'):
                break
            time.sleep(0.2)
    except KeyboardInterrupt:      # Ctrl-C: the terminal signalled the nodes as well
        stop['signalled'] = True
    codes = group.stop(signalled=stop.get('signalled', False))
    bad = {n: c for n, c in codes.items() if c not in (0, -signal.SIGINT)}
    if bad:
        print(f'coni-tracker-launch: nodes exited with errors: {bad}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
