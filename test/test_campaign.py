"""The Monte-Carlo campaign: cases within the documented ranges, runs on a real Dask cluster
(a `dask scheduler` and two `dask worker` processes), resumable, replayable by eval."""
import csv
import json
import math
import os
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sim_bridge.scenario import from_mapping
from sim_bridge.scenario_sampler import RANGES, factors, required_tilt, sample_case


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
@example(4174138)                  # a reference yaw that rounded to 3.1416, beyond pi
def test_every_sampled_case_is_a_valid_scenario_within_the_ranges(seed):
    r = RANGES
    case = sample_case(np.random.default_rng(seed), duration=20.0)
    scenario = from_mapping(case)
    assert sum(s.duration for s in scenario.ugv.segments) >= 20.0
    v, w = scenario.ugv.speed, scenario.ugv.yaw_rate
    for s in scenario.ugv.segments:            # the motion at every instant, not only the ends
        assert abs(s.accel) <= r.accel_max and abs(s.yaw_accel) <= r.yaw_accel_max
        assert r.segment[0] - 1e-3 <= s.duration <= r.segment[1] + 1e-3
        for tau in np.linspace(0.0, s.duration, 25):
            vt, wt = v + s.accel * tau, w + s.yaw_accel * tau
            assert r.speed[0] - 1e-3 <= vt <= r.speed[1] + 1e-3
            assert abs(wt) <= r.yaw_rate_max + 1e-3 and abs(vt * wt) <= r.lateral_max + 1e-2
        v, w = v + s.accel * s.duration, w + s.yaw_accel * s.duration
    terrain = scenario.ugv.terrain
    assert 0 <= terrain.roll <= r.terrain_max and 0 <= terrain.pitch <= r.terrain_max
    assert r.terrain_frequency[0] <= terrain.frequency <= r.terrain_frequency[1]
    assert np.linalg.norm(scenario.imu.lever_arm) <= r.lever_arm_max + 1e-3
    x, y, z = scenario.reference.position
    assert math.hypot(x, y) <= r.reference_offset_max + 1e-3
    assert r.reference_height[0] <= z <= r.reference_height[1]
    f = factors(case)
    assert f['max_speed'] <= r.speed[1] + 1e-3 and f['lever_arm'] <= r.lever_arm_max + 1e-3
    assert f['required_tilt'] <= r.tilt_max          # a multirotor can hold the reference


def _still(**ugv) -> dict:
    return {'duration': 4.0, 'reference': {'position': ugv.pop('reference', [0.0, 0.0, 2.0])},
            'ugv': {'segments': [{'duration': 4.0, **ugv.pop('segment', {})}], **ugv}}


@pytest.mark.parametrize('case, tilt', [
    (_still(speed=3.0), 0.0),                                            # cruising: hover
    (_still(segment={'accel': 2.0}), math.atan2(2.0, 9.80665)),          # accelerating
    (_still(yaw_rate=1.5, reference=[1.2, 0.0, 2.0]),                    # spinning, off axis
     math.atan2(1.5 ** 2 * 1.2, 9.80665)),
    (_still(speed=2.0, yaw_rate=1.0), math.atan2(2.0, 9.80665)),         # turning: v w
])
def test_the_required_tilt_is_that_of_the_reference_points_acceleration(case, tilt):
    assert required_tilt(case) == pytest.approx(tilt, abs=1e-6)


def test_terrain_rocking_under_a_high_reference_needs_more_than_a_multirotor_has():
    case = _still(terrain={'roll': 0.1, 'pitch': 0.1, 'frequency': 1.2},
                  reference=[0.0, 0.0, 2.5])
    assert required_tilt(case) > 0.6             # h theta (2 pi f)^2 = 14 m/s^2 and more


def test_the_same_seed_gives_the_same_case_and_cases_differ():
    a, b = (sample_case(np.random.default_rng([3, 7])) for _ in range(2))
    assert a == b
    assert sample_case(np.random.default_rng([3, 8])) != a


def test_the_cases_span_the_ranges():
    cases = [factors(sample_case(np.random.default_rng([0, i]))) for i in range(300)]
    top = {k: max(c[k] for c in cases) for k in cases[0]}
    assert top['max_speed'] > 3.6 and top['max_yaw_rate'] > 1.7
    assert top['max_accel'] > 3.6 and top['max_yaw_accel'] > 2.7
    assert top['terrain'] > 0.09 and top['lever_arm'] > 0.5 and top['reference_offset'] > 1.3


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.fixture(scope='module')
def dask_cluster():
    pytest.importorskip('distributed')
    port = _free_port()
    address = f'tcp://127.0.0.1:{port}'
    bindir = os.path.dirname(sys.executable)
    env = {**os.environ, 'DASK_DISTRIBUTED__WORKER__DAEMON': 'False'}
    procs = [subprocess.Popen([os.path.join(bindir, 'dask'), 'scheduler', '--host',
                               '127.0.0.1', '--port', str(port), '--no-dashboard'],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)]
    try:
        from distributed import Client
        deadline = time.monotonic() + 60.0
        while True:                             # the scheduler up
            try:
                socket.create_connection(('127.0.0.1', port), timeout=1.0).close()
                break
            except OSError:
                assert time.monotonic() < deadline, 'the dask scheduler did not come up'
                time.sleep(0.3)
        for i in range(2):
            procs.append(subprocess.Popen(
                [os.path.join(bindir, 'dask'), 'worker', address, '--nthreads', '1',
                 '--nworkers', '1', '--no-dashboard', '--name', f'w{i}'],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env))
        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def _campaign(*args) -> tuple[int, dict, str]:
    run = subprocess.run([sys.executable, '-m', 'coni_tracker.tools.campaign', '--quiet',
                          *args], capture_output=True, text=True, timeout=600)
    lines = run.stdout.strip().splitlines()
    return run.returncode, json.loads(lines[-1]) if lines else {}, run.stderr


def test_a_campaign_runs_on_the_cluster_resumes_and_replays(dask_cluster, tmp_path):
    out = tmp_path / 'mc'
    args = ['--cases', '3', '--seed', '5', '--duration', '1.5', '--noise', '1,4',
            '--variants', 'full,mpc_only', '--scheduler', dask_cluster, '--out', str(out)]
    code, result, err = _campaign(*args)
    assert code == 0, err
    assert (result['cases'], result['ran'], result['reused'], result['failed']) == (12, 12, 0, 0)
    assert result['workers'] == 2                       # both workers of the cluster ran runs
    summary = result['summary']
    assert set(summary) == {'full', 'mpc_only'} and set(summary['full']) == {'1', '4'}
    q = summary['full']['4']
    assert 0 < q['p50'] <= q['p95'] <= q['max'] < 1.0
    rows = list(csv.DictReader((out / 'results.csv').open()))
    assert len(rows) == 12 and {'max_speed', 'lever_arm', 'rmse'} <= set(rows[0])
    report = (out / 'report.md').read_text()
    assert 'rmse_cdf.png' in report and (out / 'rmse_cdf.png').stat().st_size > 1000
    assert len(list((out / 'worst').glob('*.yaml'))) >= 1
    # a second identical call runs nothing new
    code, again, err = _campaign(*args)
    assert code == 0, err
    assert (again['ran'], again['reused'], again['summary']) == (0, 12, summary)
    # every case replays exactly with coni-tracker-eval
    row = max(rows, key=lambda r: float(r['rmse']))
    replay = subprocess.run([sys.executable, '-m', 'coni_tracker.tools.eval',
                             str(out / 'cases' / f'{row["case"]}.yaml'), '--variant',
                             row['variant'], '--noise-scale', row['noise'], '--quiet'],
                            capture_output=True, text=True, timeout=300, check=True)
    assert json.loads(replay.stdout.strip().splitlines()[-1])['rmse'] == float(row['rmse'])


@pytest.mark.parametrize('args, message', [
    (['--variants', 'full,bogus'], 'unknown bogus'),
    (['--noise', '1,x'], 'not a comma-separated list'),
    (['--cases', '0'], 'must be >= 1'),
    (['--duration', '0'], '--duration'),
])
def test_bad_arguments_are_refused_naming_them(tmp_path, args, message):
    code, _, err = _campaign('--cases', '1', '--out', str(tmp_path / 'o'), *args)
    assert code == 2 and message in err and 'Traceback' not in err


def test_an_out_that_is_a_file_is_refused(tmp_path):
    (tmp_path / 'f').write_text('x')
    code, _, err = _campaign('--cases', '1', '--out', str(tmp_path / 'f'))
    assert code == 2 and 'not a directory' in err
