"""coni-tracker-experiments: job plans, the Table 6 extra variants, tables on synthetic metrics,
failure handling, and one quick end-to-end run of the cases experiment."""
import csv
import math

import numpy as np
import pytest

from coni_tracker.config import VARIANTS, ControllerConfig
from coni_tracker.mpc import platform_model
from coni_tracker.scheduling import GainScheduler
from coni_tracker.tools import experiments as ex
from coni_tracker.tools import report, report_plots
from coni_tracker.types import PlatformEstimate

RNG = np.random.default_rng(3)


def estimate(rng=RNG):
    return PlatformEstimate(0.0, rng.normal(0, 1.5, 3), rng.normal(0, 3.0, 3),
                            np.array([0.0, 0.0, 9.81]) + rng.normal(0, 3.0, 3),
                            np.diag(rng.uniform(0.0, 2.0, 9)), rng.uniform(0.0, 1.0))


# --------------------------------------------------------------------------- variants


def test_comp_only_keeps_eta_fixed_under_any_platform_motion():
    cfg = ex.variant_config(ControllerConfig(), 'comp_only')
    assert (cfg.use_ukf, cfg.compensation) == (False, True)
    adaptive = GainScheduler(cfg.scheduling, cfg.adaptive_weights, cfg.mpc.dt, 'table')
    fixed = GainScheduler(cfg.scheduling, False, cfg.mpc.dt, 'table')
    for _ in range(20):
        est = estimate()
        wa, wf = adaptive.update(est), fixed.update(est)
        assert wa.eta == pytest.approx(cfg.scheduling.fixed_eta, abs=1e-12)
        assert wa.eta == pytest.approx(wf.eta, abs=1e-12)
        np.testing.assert_allclose(wa.r, wf.r)


def test_aw_only_model_has_no_fictitious_terms_only_static_gravity():
    cfg = ex.variant_config(ControllerConfig(), 'aw_only')
    assert (cfg.use_ukf, cfg.adaptive_weights) == (False, True)
    weights = GainScheduler(cfg.scheduling, True, cfg.mpc.dt, 'table').update(estimate())
    n = 5
    omega, alpha = RNG.normal(0, 1.5, (n, 3)), RNG.normal(0, 3.0, (n, 3))
    a_app = np.array([0.0, 0.0, 9.81]) + RNG.normal(0, 3.0, 3)
    d = RNG.normal(0, 0.5, 3)
    ours = platform_model(omega, alpha, a_app, weights, cfg.scheduling, cfg.compensation, d_G=d)
    plain = platform_model(omega, alpha, a_app, weights, cfg.scheduling, False, d_G=d)
    for term in ('M', 'K', 'g'):
        np.testing.assert_allclose(getattr(ours, term), getattr(plain, term), atol=1e-12)


def test_table5_variants_pass_through_and_unknown_labels_are_named():
    for name in VARIANTS:
        assert ex.variant_config(ControllerConfig(), name).variant == name
    with pytest.raises(ex.ConfigError, match='bogus'):
        ex.variant_config(ControllerConfig(), 'bogus')


# --------------------------------------------------------------------------- plans


def test_plans_cover_the_paper_experiments():
    plan = ex.Plan()
    sweep = ex.sweep_jobs(plan)
    assert len(sweep) == 1000 and {j.variant for j in sweep} == {'full', 'mpc_only'}
    points = [dict(j.sweep) for j in sweep]
    assert min(p['v'] for p in points) == 0.3 and max(p['v'] for p in points) == 2.1
    assert max(p['omega'] for p in points) == 1.0 and max(p['alpha'] for p in points) == 0.2
    ablation = ex.ablation_jobs(plan)
    assert {(j.scenario, j.variant, j.noise_scale) for j in ablation} >= {
        ('high_dynamic', 'aw_only', 1.0), ('low_dynamic', 'full', 4.0),
        ('case2_angular_velocity', 'no_aw', 1.0)}
    assert len(ablation) == len(set(ablation)) == 3 * (3 * 8 + 3 * 2)
    cases = ex.cases_jobs(plan)
    assert sum(j.series for j in cases) == 3 * 2       # seed 0 of full and mpc_only per case
    # the same run planned by two experiments is one job, whatever its series flag
    assert ex.Job('low_dynamic', 'full', series=True) == ex.Job('low_dynamic', 'full')
    # shared with ablation: full, mpc_only, full@x4 on the conditions; full on the cases
    assert len(set(ex.noise_jobs(plan)) & set(ablation)) == (3 * 3 + 3 * 1) * 3


# --------------------------------------------------------------------------- tables


def rec(scenario, variant, seed=0, scale=1.0, **metrics):
    base = {'rmse': 0.1, 'ss_rmse': 0.05, 'max_error': 0.2, 'u_smoothness': 0.3,
            'violations': 0.01, 'settle_time': 0.4, 'eta_mean': 0.5}
    return {'scenario': scenario, 'variant': variant, 'seed': seed, 'noise_scale': scale,
            'error': '', **base, **metrics}


def test_stats_skip_failed_runs_and_give_sample_std():
    recs = [rec('a', 'full', 0, rmse=0.08), rec('a', 'full', 1, rmse=0.10),
            {**rec('a', 'full', 2, rmse=9.0), 'error': 'RuntimeError: boom'}]
    mean, std, n = report.stats(report.select(recs, scenario='a'), 'rmse')
    assert (mean, n) == (pytest.approx(0.09), 2)
    assert std == pytest.approx(np.std([0.08, 0.10], ddof=1))
    assert report.pm(mean, std, n, scale=100.0) == '9.00 ± 1.41'
    assert report.stats([], 'rmse')[2] == 0 and report.pm(math.nan, math.nan, 0) == 'n/a'


def test_ablation_table_puts_table6_beside_ours():
    recs = [rec(c, v, s, k, rmse=0.01 * (i + 1) + 0.001 * s)
            for i, (v, k) in enumerate(report.TABLE6_ARMS.values())
            for c in report.CONDITIONS for s in (0, 1)]
    text = report.ablation_tables(recs, list(report.TABLE6_ARMS.values()))
    assert '| LowDynamic Disturb | paper Table 6 | 15.10 | 14.45 | 8.37 | 8.55 | 9.10 |' in text
    assert '1.05 ± 0.07' in text                     # MPC_Base: 1.0 and 1.1 cm
    assert '5.05 ± 0.07' in text                     # MPC_Noisy = full @ x4
    assert 'full@x4' in text
    missing = report.ablation_tables([], [('aw_only', 1.0)], unavailable={'aw_only': 'why'})
    assert '- aw_only: n/a (why)' in missing


def test_cgs_table_delta_is_relative_to_fixed_weights():
    recs = [rec('high_dynamic', 'full', rmse=0.08, u_smoothness=0.2, violations=0.01),
            rec('high_dynamic', 'no_aw', rmse=0.10, u_smoothness=0.4, violations=0.03)]
    row = next(ln for ln in report.cgs_table(recs, ['high_dynamic']).splitlines()
               if ln.startswith('| HighDynamic'))
    cells = [c.strip() for c in row.strip('|').split('|')]
    assert cells[1:4] == ['8.00', '10.00', '-20.0']
    assert cells[6] == '-50.0' and cells[9] == '-2.0'


def test_cases_table_compares_with_section_5_4_2():
    recs = [rec('case2_angular_velocity', 'mpc_only', rmse=0.46),
            rec('case2_angular_velocity', 'full', ss_rmse=0.1),
            rec('case3_angular_accel', 'no_ukf', max_error_steps=0.5),
            rec('case3_angular_accel', 'full', max_error_steps=0.2)]
    text = report.cases_tables(recs, ['full', 'no_ukf', 'mpc_only'])
    assert '| ratio | 4.6 | 4.60 |' in text
    assert '| reduction [%] | 62 | 60.0 |' in text
    assert 'baseline MPC at 2 rad/s: RMSE 0.55 m | mpc_only | rmse [m] | 0.55 | 0.460 |' in text
    assert '| case1_linear_accel | full | n/a |' in text      # no runs: n/a, not a crash


def test_noise_table_rise_and_paper_numbers():
    recs = [rec('low_dynamic', 'full', scale=k, rmse=r)
            for k, r in ((1.0, 0.10), (2.0, 0.11), (4.0, 0.125))]
    text = report.noise_table(recs, ['low_dynamic'], ['full'], (1.0, 2.0, 4.0))
    assert '| 10.00 | 11.00 | 12.50 | +10.0 | +25.0 | 8.55 → 9.1 (+6.4%) |' in text


def sweep_records():
    out = []
    for variant, gain in (('full', 1.0), ('mpc_only', 3.0)):
        for v in (0.3, 1.2, 2.1):
            for w in (0.1, 0.55, 1.0):
                for r in (0.5, 2.0):
                    out.append({**rec('sweep_base', variant, rmse=gain * 0.02 * v * w * r),
                                'v': v, 'omega': w, 'r': r, 'alpha': 0.0})
    return out


def test_sweep_grid_takes_the_worst_case_over_r_and_alpha():
    vs, ws, Z = report.sweep_grid(sweep_records(), 'full', how='max')
    assert Z.shape == (3, 3) and list(vs) == [0.3, 1.2, 2.1] and list(ws) == [0.1, 0.55, 1.0]
    assert Z[2, 2] == pytest.approx(0.02 * 2.1 * 1.0 * 2.0)
    _, _, M = report.sweep_grid(sweep_records(), 'full', how='mean')
    assert M[2, 2] == pytest.approx(0.02 * 2.1 * 1.25)
    s = report.sweep_summary(sweep_records(), 'full')
    assert s['n'] == 18 and s['max'] == pytest.approx(0.084)
    assert s['argmax'] == {'v': 2.1, 'omega': 1.0, 'r': 2.0, 'alpha': 0.0}
    rmse = np.array([r['rmse'] for r in sweep_records() if r['variant'] == 'full'])
    assert s['fraction_below'] == pytest.approx(np.mean(rmse < 0.05))


def test_csv_and_figures_from_synthetic_records(tmp_path):
    recs = sweep_records()
    recs[0]['_series'] = (np.zeros(3), np.zeros(3))
    path = report.write_csv(recs, tmp_path / 'x.csv')
    rows = list(csv.DictReader(open(path)))
    assert len(rows) == len(recs) and '_series' not in rows[0] and float(rows[0]['v']) == 0.3
    figures = report_plots.plot_sweep(recs, tmp_path)
    figures.append(report_plots.plot_ablation([rec(c, 'full') for c in report.CONDITIONS],
                                        [('full', 1.0), ('full', 4.0)], tmp_path / 'a.png'))
    t = np.linspace(0, 1, 11)
    figures.append(report_plots.plot_cases({('case1_linear_accel', 'full'): (t, t)},
                                     tmp_path / 'c.png'))
    assert all(p.stat().st_size > 1000 for p in figures)


# --------------------------------------------------------------------------- running


def test_failing_run_is_recorded_and_gives_exit_code_1(tmp_path, monkeypatch, capsys):
    bad = ex.Job('case1_linear_accel', 'bogus', duration=0.1)
    good = ex.Job('case1_linear_accel', 'mpc_only', duration=0.1)
    monkeypatch.setitem(ex.PLANNERS, 'cases', lambda plan: [bad, good])
    code = ex.main(['cases', '--jobs', '2', '--out', str(tmp_path), '--quiet'])
    assert code == 1
    rows = {r['variant']: r for r in csv.DictReader(open(tmp_path / 'cases.csv'))}
    assert 'bogus' in rows['bogus']['error'] and rows['mpc_only']['error'] == ''
    assert math.isfinite(float(rows['mpc_only']['rmse']))
    assert '1 run(s) failed' in capsys.readouterr().err
    assert 'Failed runs' in (tmp_path / 'cases.md').read_text()


def test_missing_scenario_is_a_config_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(ex.PLANNERS, 'cases', lambda plan: [ex.Job('no_such_scenario', 'full')])
    assert ex.main(['cases', '--out', str(tmp_path), '--quiet']) == 2
    assert 'no_such_scenario' in capsys.readouterr().err


def test_quick_cases_end_to_end(tmp_path):
    code = ex.main(['cases', '--quick', '--duration', '1.0', '--jobs', '2',
                    '--out', str(tmp_path), '--quiet'])
    assert code == 0
    rows = list(csv.DictReader(open(tmp_path / 'cases.csv')))
    assert len(rows) == 3 * 5
    assert {r['scenario'] for r in rows} == set(report.CASES)
    assert {r['variant'] for r in rows} == set(VARIANTS)
    for r in rows:
        assert r['error'] == ''
        for key in ('rmse', 'ss_rmse', 'max_error', 'settle_time', 'u_smoothness',
                    'violations', 'solve_ms_median', 'max_error_startup'):
            assert math.isfinite(float(r[key])), key
    md = (tmp_path / 'cases.md').read_text()
    for case in report.CASES:
        for variant in VARIANTS:
            assert f'| {case} | {variant} |' in md
    assert 'Section 5.4.2 claims vs ours' in md
    assert (tmp_path / 'cases_error.png').stat().st_size > 1000
    assert 'Typical operating conditions' in (tmp_path / 'results.md').read_text()


@pytest.mark.slow
def test_quick_all_end_to_end(tmp_path):
    assert ex.main(['all', '--quick', '--out', str(tmp_path), '--quiet']) == 0
    for name in ex.EXPERIMENTS:
        assert (tmp_path / f'{name}.csv').exists() and (tmp_path / f'{name}.md').exists()
    for fig in ('ablation_rmse.png', 'cases_error.png', 'sweep_heatmap.png', 'sweep_surface.png'):
        assert (tmp_path / fig).exists()


def test_step_metrics_leave_out_the_start_up_transient():
    from sim_bridge.scenario import load_scenario
    scenario = load_scenario('case1_linear_accel', {'duration': 5.0})   # steps at 2 s, 3 s
    t = np.arange(0.0, 5.0, 0.01)
    err = np.where(t < 0.3, 0.10, 0.01)
    err = np.where((t >= 2.05) & (t < 2.4), 0.20, err)                 # after the 2 s step
    p = np.asarray(scenario.reference.position) + err[:, None] * np.array([1.0, 0.0, 0.0])
    zeros = np.zeros(len(t))
    out = ex.after_first_step(scenario, {'t': t, 'p_G_A': p, 'u_G': np.zeros((len(t), 3)),
                                         'violated': zeros.astype(bool), 'compute_ms': zeros})
    assert out['max_error_startup'] == pytest.approx(0.10)
    assert out['max_error_steps'] == pytest.approx(0.20)
    assert out['settle_time_steps'] == pytest.approx(0.39, abs=0.011)
