"""coni-tracker-analyze: tracking metrics and plots of a recorded run (rosbag2, MCAP or sqlite3).

    coni-tracker-analyze out/demo/bag --out out/demo

The metrics are coni-tracker-eval's (`coni_tracker.metrics.tracking_metrics`), from the
simulator's world-frame truth (/sim/ugv/odom, /sim/uav/odom, /sim/ugv/accel) and the MPC's
per-step telemetry (/uav/mpc/telemetry) at each control step t_k; the scenario (/sim/scenario) gives
the event times, the controller config (/uav/mpc/config) the reference and the tilt limit.
Runs without ROS: the bag is read with `rosbags`. The last stdout line is the metrics JSON.

A bag whose recorder was killed (an MCAP file without summary, or no metadata.yaml) is first
repaired in place as `ros2 bag reindex` does (coni_tracker.tools.reindex; one line on stderr
says what was kept and where the original is); `--reindex` only repairs.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml

from coni_tracker.config import ControllerConfig
from coni_tracker.metrics import tracking_metrics
from coni_tracker.nodes import conversions as cv
from coni_tracker.params import load
from coni_tracker.tools.reindex import needs_reindex, reindex
from coni_tracker.topics import (
    DIAGNOSTICS,
    MPC_CONFIG,
    MPC_TELEMETRY,
    PREVIEW_ACCEL,
    PREVIEW_TWIST,
    REFERENCE,
    RELATIVE_ODOM,
    SIM_SCENARIO,
    SIM_UAV_ODOM,
    SIM_UGV_ACCEL,
    SIM_UGV_ODOM,
    absolute,
    telemetry_values,
)

TOPICS = {
    'ugv': SIM_UGV_ODOM, 'uav': SIM_UAV_ODOM, 'ugv_accel': SIM_UGV_ACCEL,
    'status': MPC_TELEMETRY, 'scenario': SIM_SCENARIO, 'config': MPC_CONFIG,
    'preview_twist': PREVIEW_TWIST, 'preview_accel': PREVIEW_ACCEL,
    'relative': RELATIVE_ODOM, 'reference': REFERENCE,
    'diagnostics': DIAGNOSTICS,
}
"""What the analysis reads: names of `coni_tracker.topics`, a UAV stack's relative to its
namespace, the shared ones global."""

TILT_MARGIN = 0.02  # rad, as sim_bridge.closed_loop


def read_bag(path, topics=None, log_times: bool = False, namespace: str = '') -> dict[str, list]:
    """{topic: [deserialised message, ...]} of `topics` (names of `coni_tracker.topics`;
    default: the analysed ones), keyed by those names, in log order; with `log_times`,
    [(log time [s], message), ...]. `namespace`: the stack ran under it (its relative names
    are read from there, the global ones as they are)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    ns = '/' + namespace.strip('/')
    wanted = {absolute(t, ns): t for t in (TOPICS.values() if topics is None else topics)}
    out: dict[str, list] = defaultdict(list)
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, t_log, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            out[wanted[conn.topic]].append((1e-9 * t_log, msg) if log_times else msg)
    return out


def _f(values: dict, key: str) -> float:
    v = values.get(key)
    try:
        return float(v)
    except (TypeError, ValueError):
        return float('nan')


def _b(values: dict, key: str) -> bool:
    return values.get(key) == 1.0


def _by_step(msgs, dt: float, origin: float = 0.0) -> dict[int, object]:
    """Messages keyed by control step index k = round((stamp - origin) / dt) (last one wins)."""
    return {round((cv.stamp_to_sec(m.header.stamp) - origin) / dt): m for m in msgs}


def _latest_before(stamps: np.ndarray, t: float) -> int:
    """Index of the last stamp <= t (+1 ns), -1 if none."""
    return int(np.searchsorted(stamps, t + 1e-9, side='right')) - 1


def analyze(msgs: dict[str, list]) -> tuple[dict, dict, dict]:
    """(series, metrics, info) of one run from its messages by topic (see `read_bag`).

    The series has coni-tracker-eval's keys (one row per control step t_k, k = 0..n-1 with
    n = duration / dt), so `coni_tracker.tools.plots.plot_run` draws the same plots.
    """
    from sim_bridge.closed_loop import event_times
    from sim_bridge.scenario import from_mapping
    from sim_bridge.sensors import relative_from_world

    if not msgs.get(TOPICS['scenario']):
        raise ValueError(f'no {TOPICS["scenario"]} message: not a simulator run')
    scenario = from_mapping(yaml.safe_load(msgs[TOPICS['scenario']][-1].data))
    cfg_doc = (yaml.safe_load(msgs[TOPICS['config']][-1].data)
               if msgs.get(TOPICS['config']) else {})
    cfg = load(ControllerConfig, cfg_doc.get('controller', {}))
    p_ref0 = np.asarray(cfg_doc.get('reference', {}).get('position',
                                                       scenario.reference.position), float)
    dt = cfg.mpc.dt
    n = round(scenario.duration / dt)
    # stamps are scenario time, or system time from the start on (a real autopilot's run):
    # the UGV truth's first stamp is scenario time 0
    origin = min((cv.stamp_to_sec(m.header.stamp) for m in msgs.get(TOPICS['ugv'], [])),
                 default=0.0)
    ugv = _by_step(msgs[TOPICS['ugv']], dt, origin)
    uav = _by_step(msgs[TOPICS['uav']], dt, origin)
    acc = _by_step(msgs[TOPICS['ugv_accel']], dt, origin)
    status = _by_step(msgs[TOPICS['status']], dt, origin)
    steps = [k for k in range(n) if k in ugv and k in uav and k in status]
    if not steps:
        raise ValueError('no control step with both truth and MPC status')

    lead = cfg.ukf.preview_steps * dt if cfg.use_ukf else 0.0
    accels = {cv.stamp_ns(m.header.stamp): m for m in msgs.get(TOPICS['preview_accel'], [])}
    prev = [(tw, accels[cv.stamp_ns(tw.header.stamp)])
            for tw in msgs.get(TOPICS['preview_twist'], [])
            if cv.stamp_ns(tw.header.stamp) in accels]
    prev_t = np.array([cv.stamp_to_sec(tw.header.stamp) - lead - origin for tw, _ in prev])
    rel = msgs.get(TOPICS['relative'], [])
    rel_t = np.array([cv.stamp_to_sec(m.header.stamp) - origin for m in rel])
    refs = [m for m in msgs.get(TOPICS['reference'], []) if m.header.frame_id == 'ugv']
    ref_t = np.array([cv.stamp_to_sec(m.header.stamp) - origin for m in refs])

    rec = defaultdict(list)
    nan3 = np.full(3, np.nan)
    for k in steps:
        t, p_W_G, v_W_G, R_W_G, omega_G = cv.world_from_odom(ugv[k])
        t -= origin
        _, p_W_A, v_W_A, R_W_A, _ = cv.world_from_odom(uav[k])
        p_G_A, v_G_A, R_G_A = relative_from_world(p_W_G, v_W_G, R_W_G, omega_G, p_W_A, v_W_A,
                                                  R_W_A)
        s = telemetry_values(status[k])
        z_A = R_G_A[:, 2]
        rec['t'].append(t)
        rec['p_G_A'].append(p_G_A)
        rec['v_G_A'].append(v_G_A)
        i = _latest_before(rel_t, t)
        rec['p_meas'].append(cv.vec(rel[i].pose.pose.position) if i >= 0 else nan3)
        j = _latest_before(ref_t, t)
        rec['p_ref'].append(cv.vec(refs[j].pose.position) if j >= 0 else p_ref0)
        rec['u_G'].append([_f(s, f'u_G_{a}') for a in 'xyz'])
        rec['d_G'].append([_f(s, f'd_G_{a}') for a in 'xyz'])
        rec['thrust'].append(_f(s, 'thrust'))
        rec['rates'].append([_f(s, f'rates_{a}') for a in 'pqr'])
        rec['eta'].append(_f(s, 'eta'))
        rec['beta'].append(_f(s, 'beta_comp'))
        rec['q_pos'].append([_f(s, f'q_pos_{a}') for a in 'xyz'])
        rec['r'].append([_f(s, f'r_{a}') for a in 'xyz'])
        rec['tighten'].append(_f(s, 'tighten'))
        rec['compute_ms'].append(_f(s, 'compute_ms'))
        rec['latency_ms'].append(_f(s, 'latency_ms'))
        it = _f(s, 'iterations')
        rec['iterations'].append(0 if np.isnan(it) else int(it))
        rec['fallback'].append(_b(s, 'fallback'))
        rec['saturated'].append(_b(s, 'saturated'))
        rec['mode'].append(s['mode'])
        rec['tilt'].append(float(np.arctan2(np.hypot(z_A[0], z_A[1]), z_A[2])))
        rec['omega_G'].append(omega_G)
        a = acc.get(k)
        rec['alpha_G'].append(cv.vec(a.accel.angular) if a is not None else nan3)
        rec['a_app_G'].append(cv.vec(a.accel.linear) if a is not None else nan3)
        m = _latest_before(prev_t, t)
        if m >= 0:
            est = cv.estimate_from_msgs(prev[m][0], prev[m][1], 1.0)
            rec['omega_est'].append(est.omega_G)
            rec['alpha_est'].append(est.alpha_G)
            rec['a_app_est'].append(est.a_app_G)
        else:
            for key in ('omega_est', 'alpha_est', 'a_app_est'):
                rec[key].append(nan3)
    series = {k: np.asarray(v) for k, v in rec.items()}
    series['mode'] = np.asarray(rec['mode'], dtype=object)
    tan_tilt_max = np.tan(cfg.vehicle.tilt_max + TILT_MARGIN)
    violated = series['fallback'] | series['saturated'] | (np.tan(series['tilt']) > tan_tilt_max)
    series['violated'] = violated
    metrics = tracking_metrics(series['t'], series['p_G_A'], series['p_ref'], series['u_G'],
                               violated, series['compute_ms'], events=event_times(scenario))
    modes = series['mode']
    metrics.update({
        'steps': len(steps), 'steps_expected': n,
        'fallback_fraction': float(np.mean(series['fallback'])),
        'iterations_p99': float(np.percentile(series['iterations'], 99)),
        'mode_fraction': {m: float(np.mean(modes == m)) for m in ('mpc', 'static_gravity',
                                                                  'hold')},
        'rejected_messages': _rejected(msgs.get(TOPICS['diagnostics'], [])),
        'warnings': _warnings(len(steps), n, max(ugv) + 1, msgs.get(TOPICS['diagnostics'], []),
                              dt),
        'scenario': scenario.name, 'variant': cfg.variant, 'seed': scenario.seed,
        'noise_scale': scenario.noise.scale,
    })
    info = {'scenario': scenario, 'config': cfg, 'p_ref': p_ref0}
    return series, metrics, info


def _last_values(diagnostics) -> dict[str, dict]:
    """{status name: {key: value}} of each node's last /diagnostics."""
    last = {}
    for msg in diagnostics:
        for st in msg.status:
            last[st.name] = {kv.key: kv.value for kv in st.values}
    return last


def _int(values: dict, key: str) -> int:
    try:
        return int(values.get(key, 0))
    except ValueError:
        return 0


MIN_TICK_FRACTION = 0.99
"""Below this fraction of control ticks answered a run is flagged (the loop did not keep up) ..."""
MAX_LATE_FRACTION = 0.01
"""... as it is when more than this fraction of the ticks were missed or taken late, or the
simulator lost more than this fraction of the run's time against the wall clock."""


def _warnings(steps: int, steps_expected: int, steps_recorded: int, diagnostics,
              dt: float) -> list[str]:
    """`run_warnings` over the `steps_recorded` control steps the bag holds truth for, and
    a warning first if that is fewer than the run's (a recording cut short, e.g. killed)."""
    recorded = min(steps_expected, steps_recorded)
    out = run_warnings(steps, recorded, diagnostics, recorded * dt)
    if recorded < steps_expected:
        out.insert(0, f'the bag ends {recorded * dt:.2f} s into the {steps_expected * dt:g} s '
                      'run (the recording stopped early)')
    return out


def run_warnings(steps: int, steps_expected: int, diagnostics, duration: float = 0.0
                 ) -> list[str]:
    """Why the figures of a run may not mean what they say: the controller answered too few
    ticks, missed or took late too many, or a real-time simulator slipped behind the wall
    clock (a machine too slow for it); `duration` [s] of the run."""
    out = []
    if steps < MIN_TICK_FRACTION * steps_expected:
        out.append(f'only {steps} of {steps_expected} control ticks have a setpoint '
                   f'({100 * steps / max(steps_expected, 1):.0f} %)')
    for values in _last_values(diagnostics).values():
        missed, late = _int(values, 'missed ticks'), _int(values, 'late steps')
        if missed + late > MAX_LATE_FRACTION * steps_expected:
            out.append(f'mpc: {missed} missed ticks, {late} steps taken late (inputs not in '
                       f'time)')
        slip = _float(values, 'slip [s]')
        if slip > MAX_LATE_FRACTION * duration:
            out.append(f'sim: {slip:.2f} s behind the wall clock (real time not kept)')
    if out:
        out.append('the loop did not keep up: use the lockstep mode or a lower '
                   '--realtime-factor')
    return out


def _float(values: dict, key: str) -> float:
    try:
        return float(values.get(key, 0.0))
    except ValueError:
        return 0.0


def _rejected(diagnostics) -> int:
    """Messages the nodes dropped as invalid, from each node's last /diagnostics."""
    last = _last_values(diagnostics)
    keys = ('rejected non-finite', 'rejected out-of-order', 'measurement dropped',
            'rejected relative states', 'rejected platform estimates', 'setpoints rejected')
    return sum(_int(values, key) for values in last.values() for key in keys)


def min_separation(bag, namespaces) -> float:
    """The least distance [m] between two UAVs of a fleet's run: their world truth
    (SIM_UAV_ODOM under each namespace) at the stamps they share; inf for fewer than two."""
    tracks = []
    for ns in namespaces:
        msgs = read_bag(bag, [SIM_UAV_ODOM], namespace=ns).get(SIM_UAV_ODOM, [])
        tracks.append({cv.stamp_ns(m.header.stamp): cv.vec(m.pose.pose.position) for m in msgs})
    least = math.inf
    for i, a in enumerate(tracks):
        for b in tracks[i + 1:]:
            shared = sorted(a.keys() & b.keys())
            if shared:
                d = np.linalg.norm([a[k] - b[k] for k in shared], axis=1)
                least = min(least, float(d.min()))
    return least


def write_outputs(series: dict, metrics: dict, info: dict, out: Path) -> list[Path]:
    """metrics.json, series.npz and coni-tracker-eval's plots in `out`."""
    from coni_tracker.tools.plots import plot_run
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'metrics.json').write_text(json.dumps(metrics, indent=2))
    np.savez_compressed(out / 'series.npz',
                        **{k: v for k, v in series.items() if v.dtype != object})
    scenario, cfg = info['scenario'], info['config']
    return plot_run(series, info['p_ref'], out, f'{scenario.name} [{cfg.variant}] (ROS)')


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='coni-tracker-analyze', description=__doc__.splitlines()[0])
    p.add_argument('bag', type=Path, help='rosbag2 directory (metadata.yaml + storage files)')
    p.add_argument('--out', type=Path, help='write metrics.json, series.npz and PNG plots here')
    p.add_argument('--reindex', action='store_true',
                   help='only rebuild the bag from its MCAP records (as `ros2 bag reindex`), '
                        'the original file kept as NAME.mcap.orig')
    p.add_argument('--namespace', default='', metavar='NS',
                   help='the namespace the UAV stack ran under (its topics /NS/uav/...)')
    args = p.parse_args(argv)
    try:
        if args.reindex or needs_reindex(args.bag):
            print(f'coni-tracker-analyze: {reindex(args.bag).describe()}', file=sys.stderr)
        if args.reindex:
            return 0
        series, metrics, info = analyze(read_bag(args.bag, namespace=args.namespace))
    except Exception as exc:  # any unreadable or unsuitable bag: one clear line, no traceback
        print(f'coni-tracker-analyze: error: {args.bag}: {exc}', file=sys.stderr)
        return 2
    if args.out:
        write_outputs(series, metrics, info, args.out)
    for line in metrics['warnings']:
        print(f'coni-tracker-analyze: warning: {line}', file=sys.stderr)
    print(json.dumps(metrics))
    return 0


if __name__ == '__main__':
    sys.exit(main())
