"""coni-tracker-launch: start the nodes as separate processes without `ros2 launch`.

    coni-tracker-launch sim      [--params-file F] [--scenario S] [--mode lockstep|realtime]
    coni-tracker-launch onboard  [--params-file F]
    coni-tracker-launch px4      [--params-file F] [--bridge-params-file B]

`sim` is launch/sim.launch.py (simulator + the three nodes on simulated time), `onboard` is
launch/onboard.launch.py (the three nodes on the system clock), `px4` is launch/px4.launch.py
(the three nodes and mavlink_bridge_node, config/mavlink_bridge.yaml). Each node runs
`python -m <module> --ros-args --params-file F ...`, inherits the environment (ROS_DOMAIN_ID,
ROS_AUTOMATIC_DISCOVERY_RANGE) and the terminal. On Ctrl-C or SIGTERM every node gets SIGINT
(what `ros2 launch` sends), then SIGTERM and SIGKILL if it has not exited after a timeout.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from coni_tracker.runtime import PARENT_ENV

NODES = {
    # name: module (the console script of the same name is `ros2 run coni_tracker <exe>`)
    'imu_preprocessor': 'coni_tracker.nodes.imu_preprocessor_node',
    'ukf': 'coni_tracker.nodes.ukf_node',
    'mpc': 'coni_tracker.nodes.mpc_node',
    'sim': 'sim_bridge.sim_node',
    'mavlink_bridge': 'coni_tracker.nodes.mavlink_bridge_node',
}
ONBOARD = ('imu_preprocessor', 'ukf', 'mpc')


def config_dir() -> Path:
    """The package's config/ (source tree, else <prefix>/share/coni_tracker/config)."""
    here = Path(__file__).resolve().parents[2] / 'config'
    if (here / 'ros_params.yaml').exists():
        return here
    for prefix in [*os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep), sys.prefix]:
        candidate = Path(prefix) / 'share' / 'coni_tracker' / 'config'
        if prefix and (candidate / 'ros_params.yaml').exists():
            return candidate
    return here


def default_params_file() -> Path:
    return config_dir() / 'ros_params.yaml'


@dataclass
class NodeProcess:
    name: str
    popen: subprocess.Popen
    log: Path | None = None
    returncode: int | None = field(default=None)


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
              args: tuple[str, ...] = (), nice: int = 0) -> NodeProcess:
        """Start node `name` (module `NODES[name]`, or `module` with program `args`: then the
        node names are the module's own, e.g. the composed process). `nice` < 0 raises its
        scheduling priority (root only; otherwise it runs at the normal one, said once)."""
        remap = [] if module else ['-r', f'__node:={name}']
        cmd = [sys.executable, '-m', module or NODES[name], *args, '--ros-args', *remap,
               *ros_args]
        log = out = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            log = self.log_dir / f'{name}.log'
            out = log.open('w')
        popen = subprocess.Popen(cmd, env=self.env, stdout=out, stderr=subprocess.STDOUT
                                 if out else None, start_new_session=self.new_session)
        if out is not None:
            out.close()
        if nice:          # before the child starts its threads: they inherit the priority
            try:
                os.setpriority(os.PRIO_PROCESS, popen.pid, nice)
            except OSError as exc:
                if not self.priority_refused:
                    print(f'coni-tracker: {name} runs at the normal priority ({exc.strerror}: '
                          'raising it needs root or CAP_SYS_NICE)', file=sys.stderr)
                self.priority_refused = True
        self.procs[name] = NodeProcess(name, popen, log)
        return self.procs[name]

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
        return {p.name: p.returncode for p in procs}

    def tail(self, name: str, lines: int = 20) -> str:
        p = self.procs.get(name)
        if p is None or p.log is None or not p.log.exists():
            return ''
        return '\n'.join(p.log.read_text(errors='replace').splitlines()[-lines:])


def launch_overrides(which: str, mode: str = 'lockstep', scenario: str | None = None) -> dict:
    """The per-node settings of launch/sim.launch.py (which='sim'), onboard.launch.py or
    px4.launch.py (the MPC waits for the autopilot to fly its setpoints)."""
    sim_time = which == 'sim'
    out = {name: {'ros__parameters': {'use_sim_time': sim_time}} for name in ONBOARD}
    out['mpc']['ros__parameters']['lockstep'] = sim_time and mode == 'lockstep'
    if which == 'px4':
        out['mpc']['ros__parameters']['engagement'] = 'autopilot'
    if which == 'sim':
        out['sim'] = {'ros__parameters': {'mode': mode}}
        if scenario:
            out['sim']['ros__parameters']['scenario'] = scenario
    return out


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
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    params = args.params_file or default_params_file()
    if not params.exists():
        print(f'coni-tracker-launch: error: {params}: no such file', file=sys.stderr)
        return 2
    group = ProcessGroup()
    overrides = launch_overrides(args.which, args.mode, args.scenario)
    with tempfile.NamedTemporaryFile('w', prefix='coni_tracker_launch_', suffix='.yaml',
                                     delete=False) as f:
        yaml.safe_dump(overrides, f)
    # the launcher's settings come last: node-specific entries of a later file win
    base = ['--params-file', str(params), '--params-file', f.name]
    stop = {'requested': False}

    def on_term(signum, frame):
        stop['requested'] = True
    signal.signal(signal.SIGTERM, on_term)
    try:
        for name in ONBOARD:
            group.start(name, base)
        if args.which == 'sim':
            group.start('sim', base)
        elif args.which == 'px4':
            bridge = args.bridge_params_file or config_dir() / 'mavlink_bridge.yaml'
            group.start('mavlink_bridge', ['--params-file', str(bridge)])
        while not stop['requested']:
            done = group.poll()
            if 'sim' in done or (done and args.which != 'sim'):
                break
            time.sleep(0.2)
    except KeyboardInterrupt:      # Ctrl-C: the terminal signalled the nodes as well
        stop['signalled'] = True
    codes = group.stop(signalled=stop.get('signalled', False))
    Path(f.name).unlink(missing_ok=True)
    bad = {n: c for n, c in codes.items() if c not in (0, -signal.SIGINT)}
    if bad:
        print(f'coni-tracker-launch: nodes exited with errors: {bad}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
