"""LTV MPC: discretisation, closed loop on its own model, compensation, constraints, fallback."""
import numpy as np
import pytest
from scipy.linalg import expm, solve_discrete_are

from coni_tracker.config import ControllerConfig
from coni_tracker.frames import E3, GRAVITY
from coni_tracker.mpc import DIRECT, LtvMpc, discretize, platform_model
from coni_tracker.params import replace
from coni_tracker.scheduling import GainScheduler
from coni_tracker.types import PlatformEstimate

CFG = ControllerConfig()
N = CFG.mpc.horizon


def _tile(v):
    return np.tile(np.asarray(v, dtype=float), (N, 1))


def _weights(cfg=CFG, eta_est=None):
    est = eta_est or PlatformEstimate(0.0, np.zeros(3), np.zeros(3), GRAVITY * E3)
    return GainScheduler(cfg.scheduling, cfg.adaptive_weights, cfg.mpc.dt,
                         cfg.mpc.terminal).update(est)


def test_discretisation_matches_matrix_exponential():
    omega, alpha, a_app = [0.3, -0.5, 2.0], [0.4, 0.1, -1.5], [1.0, -0.5, 10.0]
    model = platform_model(_tile(omega), _tile(alpha), a_app, None, CFG.scheduling, True)
    A, B, c, A_inv = discretize(model, 0.01)
    Ac = np.zeros((7 + 3, 7 + 3))  # [x (6), u (3), 1] augmented
    Ac[0:3, 3:6] = np.eye(3)
    Ac[3:6, 0:3], Ac[3:6, 3:6] = model.M[0], model.K[0]
    Ac[3:6, 6:9] = np.eye(3)
    Ac[3:6, 9] = model.g
    E = expm(Ac * 0.01)
    np.testing.assert_allclose(A[0], E[:6, :6], atol=1e-9)
    np.testing.assert_allclose(B[0], E[:6, 6:9], atol=1e-9)
    np.testing.assert_allclose(c[0], E[:6, 9], atol=1e-9)
    np.testing.assert_allclose(A_inv[0] @ A[0], np.eye(6), atol=1e-9)


def test_discretisation_with_an_acceleration_lag_matches_matrix_exponential():
    """x = [p, v, a~]: v' = a~ + M p + K v, a~' = (u + g - a~) / tau (mpc.py)."""
    omega, alpha, a_app, tau = [0.3, -0.5, 2.0], [0.4, 0.1, -1.5], [1.0, -0.5, 10.0], 0.15
    model = platform_model(_tile(omega), _tile(alpha), a_app, None, CFG.scheduling, True,
                           lag=tau)
    A, B, c, A_inv = discretize(model, 0.01)
    Ac = np.zeros((13, 13))  # [x (9), u (3), 1] augmented
    Ac[0:3, 3:6] = np.eye(3)
    Ac[3:6, 0:3], Ac[3:6, 3:6], Ac[3:6, 6:9] = model.M[0], model.K[0], np.eye(3)
    Ac[6:9, 6:9], Ac[6:9, 9:12], Ac[6:9, 12] = -np.eye(3) / tau, np.eye(3) / tau, model.g / tau
    E = expm(Ac * 0.01)
    np.testing.assert_allclose(A[0], E[:9, :9], rtol=1e-5, atol=1e-9)    # (dt / tau)^5 / 120
    np.testing.assert_allclose(B[0], E[:9, 9:12], rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(c[0], E[:9, 12], rtol=1e-5, atol=1e-8)    # [m, m/s, m/s^2]
    np.testing.assert_allclose(A_inv[0] @ A[0], np.eye(9), atol=1e-12)


def test_closed_loop_on_a_lagged_plant_needs_the_lag_in_the_model():
    """A plant whose thrust acceleration lags the command by 0.2 s: the MPC that models the
    lag settles without overshoot; the one that does not rings."""
    tau, p_ref = 0.2, np.array([1.0, 0.0, 1.5])
    cfg_lag = replace(CFG, **{'vehicle.accel_lag': tau})
    plant = platform_model(_tile([0, 0, 0]), _tile([0, 0, 0]), [0, 0, GRAVITY], None,
                           CFG.scheduling, True, lag=tau)
    A, B, c, _ = discretize(plant, CFG.mpc.dt)
    out = {}
    for name, cfg in (('modelled', cfg_lag), ('ignored', CFG)):
        mpc = LtvMpc(cfg.mpc, cfg.vehicle)
        ctrl = platform_model(_tile([0, 0, 0]), _tile([0, 0, 0]), [0, 0, GRAVITY], None,
                              cfg.scheduling, True, lag=cfg.vehicle.accel_lag)
        x = np.array([0.0, 0.0, 1.5, 0, 0, 0, 0, 0, 0])        # a~ = 0: hovering
        xs = []
        for _ in range(400):
            sol = mpc.solve(x if ctrl.nx == 9 else x[:6], p_ref, ctrl, _weights(cfg))
            x = A[0] @ x + B[0] @ sol.u0 + c[0]
            xs.append(x[0])
        out[name] = np.array(xs)
    assert abs(out['modelled'][-1] - 1.0) < 1e-3
    assert out['modelled'].max() < 1.02                       # no overshoot
    assert out['ignored'].max() > 1.1                         # rings past the reference


def test_model_holds_the_fictitious_terms_with_their_signs():
    """Coriolis in K, centrifugal and Euler in M, apparent acceleration in g (eq. 3.1)."""
    w = np.array([0.0, 0.0, 2.0])
    model = platform_model(_tile(w), _tile([0, 0, 0.5]), [1.0, 0, GRAVITY], None,
                           CFG.scheduling, True)
    p, v = np.array([1.0, 0, 0]), np.array([1.0, 0, 0])
    np.testing.assert_allclose(model.K[0] @ v, -2 * np.cross(w, v))        # -> -y
    np.testing.assert_allclose(model.M[0] @ p, [4.0, -0.5, 0.0])           # outward, Euler
    np.testing.assert_allclose(model.g, [-1.0, 0.0, -GRAVITY])
    static = platform_model(_tile(w), _tile([0, 0, 0.5]), [1.0, 0, GRAVITY], None,
                            CFG.scheduling, False)
    assert not np.any(static.M) and not np.any(static.K)
    np.testing.assert_allclose(static.g, [0, 0, -GRAVITY])


def _closed_loop(cfg, plant_model, ctrl_model, steps=400, x0=None, p_ref=(1.0, 0.0, 1.5)):
    mpc = LtvMpc(cfg.mpc, cfg.vehicle)
    w = _weights(cfg)
    A, B, c, _ = discretize(plant_model, cfg.mpc.dt)
    x = np.array([1.0, 0.0, 1.5, 0, 0, 0]) if x0 is None else np.asarray(x0, float)
    us = []
    for _ in range(steps):
        sol = mpc.solve(x, np.array(p_ref), ctrl_model, w)
        us.append(sol.u0)
        x = A[0] @ x + B[0] @ sol.u0 + c[0]
    return x, np.array(us), mpc


def test_closed_loop_converges_on_a_rotating_platform_only_with_compensation():
    omega, alpha, a_app = [0, 0, 1.5], [0, 0, 0], [0.5, 0.0, GRAVITY]
    plant = platform_model(_tile(omega), _tile(alpha), a_app, None, CFG.scheduling, True)
    x, _, mpc = _closed_loop(CFG, plant, plant, x0=[0.6, 0.3, 1.2, 0, 0, 0])
    assert np.linalg.norm(x[:3] - [1.0, 0.0, 1.5]) < 1e-3
    assert mpc.fallbacks == 0
    blind = platform_model(_tile(omega), _tile(alpha), a_app, None, CFG.scheduling, False)
    x_blind, _, _ = _closed_loop(CFG, plant, blind)
    # centrifugal 2.25 m/s^2 and a_app 0.5 m/s^2 uncompensated: a clear steady offset
    assert np.linalg.norm(x_blind[:3] - [1.0, 0.0, 1.5]) > 0.01


def test_constraints_hold_for_a_large_initial_error():
    model = platform_model(_tile([0, 0, 0]), _tile([0, 0, 0]), [0, 0, GRAVITY], None,
                           CFG.scheduling, True)
    _, us, mpc = _closed_loop(CFG, model, model, steps=100, x0=[-4.0, 5.0, -2.0, 3, -3, 0])
    u_ref = np.array([0, 0, GRAVITY])
    tol = 1e-2
    assert np.all(np.abs(us - u_ref) <= CFG.mpc.u_delta_max + tol)
    t = np.tan(CFG.vehicle.tilt_max)
    assert np.all(np.abs(us[:, :2]) <= t * us[:, 2:3] + tol)
    assert np.all(np.linalg.norm(us, axis=1) <= CFG.vehicle.thrust_max + tol)
    assert np.all(us[:, 2] >= CFG.vehicle.thrust_min - tol)
    assert np.max(np.abs(us[0, :2])) > 0.9 * t * us[0, 2]  # the tilt limit is active
    assert mpc.fallbacks == 0


def test_failed_solve_falls_back_to_shifted_previous_and_is_counted():
    cfg = replace(CFG, **{'mpc.max_iter': 10, 'mpc.eps_abs': 1e-9, 'mpc.eps_rel': 1e-9})
    model = platform_model(_tile([0, 0, 1]), _tile([0, 0, 0]), [0, 0, GRAVITY], None,
                           cfg.scheduling, True)
    _, us, mpc = _closed_loop(cfg, model, model, steps=20, x0=[-2.0, 2.0, 0.0, 1, -1, 0])
    assert mpc.fallbacks > 0
    assert np.all(np.isfinite(us))


def test_terminal_weight_is_the_dare_solution():
    w = _weights()
    P = w.terminal
    dt = 0.01
    A = np.array([[1, dt], [0, 1]])
    B = np.array([[dt * dt / 2], [dt]])
    for i in range(3):
        ref = solve_discrete_are(A, B, np.diag([w.q_pos[i], w.q_vel[i]]), np.array([[w.r[i]]]))
        np.testing.assert_allclose(P[np.ix_([i, i + 3], [i, i + 3])], ref, rtol=5e-3)


@pytest.mark.parametrize('terminal', ['dare', 'table'])
def test_both_terminal_weights_track(terminal):
    cfg = replace(CFG, **{'mpc.terminal': terminal})
    model = platform_model(_tile([0, 0, 0.5]), _tile([0, 0, 0]), [0, 0, GRAVITY], None,
                           cfg.scheduling, True)
    x, _, _ = _closed_loop(cfg, model, model, steps=300, x0=[0.5, 0.5, 1.0, 0, 0, 0])
    assert np.linalg.norm(x[:3] - [1.0, 0.0, 1.5]) < 5e-3


def test_unreachable_feed_forward_stays_feasible():
    """A feed-forward beyond the vehicle (e.g. a noisy Euler term) must not make the QP
    infeasible: the box is centred on u_ref projected into the physical set."""
    model = platform_model(_tile([0, 0, 0]), _tile([15.0, -15.0, 0]), [0, 0, GRAVITY],
                           None, CFG.scheduling, True)
    mpc = LtvMpc(CFG.mpc, CFG.vehicle)
    sol = mpc.solve(np.array([0, 0, 1.5, 0, 0, 0]), np.array([0, 0, 1.5]), model, _weights())
    assert not sol.fallback and np.all(np.isfinite(sol.u0))
    t = np.tan(CFG.vehicle.tilt_max)
    assert np.all(np.abs(sol.u0[:2]) <= t * sol.u0[2] + 1e-2)


def test_direct_solve_is_the_qp_optimum_and_osqp_takes_over_when_a_constraint_binds():
    """Inactive constraints: the one-Cholesky solution equals OSQP's at tight tolerance.
    A large error saturates the tilt: the direct solution is refused and OSQP solves it."""
    model = platform_model(_tile([0.2, -0.1, 1.0]), _tile([0, 0, 0.5]),
                           [0.5, 0.2, GRAVITY], None, CFG.scheduling, True)
    osqp_cfg = replace(CFG, **{'mpc.eps_abs': 1e-9, 'mpc.eps_rel': 1e-9,
                               'mpc.max_iter': 100000})

    class OsqpEveryStep(LtvMpc):           # the reference: OSQP whatever the direct solve gives
        def _direct(self, *args):
            return None
    x0, p_ref = np.array([1.05, -0.03, 1.48, 0.1, 0.0, -0.05]), np.array([1.0, 0.0, 1.5])
    direct = LtvMpc(CFG.mpc, CFG.vehicle).solve(x0, p_ref, model, _weights())
    exact = OsqpEveryStep(osqp_cfg.mpc, osqp_cfg.vehicle).solve(x0, p_ref, model, _weights())
    assert direct.status == DIRECT and direct.iterations == 0
    assert exact.status != DIRECT and exact.iterations > 0
    np.testing.assert_allclose(direct.u0, exact.u0, atol=1e-5)
    np.testing.assert_allclose(direct.x_pred, exact.x_pred, atol=1e-6)

    mpc = LtvMpc(CFG.mpc, CFG.vehicle)
    far = mpc.solve(np.array([-4.0, 5.0, -2.0, 3, -3, 0]), p_ref, model, _weights())
    assert far.status != DIRECT and far.iterations > 0 and not far.fallback
    assert mpc.direct_solves == 0 and mpc.solves == 1
    t = np.tan(CFG.vehicle.tilt_max)
    assert np.max(np.abs(far.u0[:2])) > 0.9 * t * far.u0[2]


def _brute_force_qp(mpc, x0, p_ref, model, weights):
    """H, f of J(U) by rolling the model out for U = 0 and for each unit input."""
    A, B, c, _ = discretize(model, mpc.cfg.dt)
    n, L, nx = mpc.N, len(A), model.nx
    x_ref = np.concatenate([p_ref, np.zeros(nx - 3)])
    u_ref = model.equilibrium_input(p_ref)

    def rollout(U):
        x, xs = np.asarray(x0, float), []
        for j in range(n):
            k = min(j, L - 1)
            x = A[k] @ x + B[k] @ U[mpc.stage_input[j]] + c[k]
            xs.append(x)
        return np.array(xs)

    free = rollout(np.zeros((mpc.Nc, 3)))
    Gam = np.stack([rollout(np.eye(mpc.nu)[i].reshape(mpc.Nc, 3)) - free
                    for i in range(mpc.nu)], axis=-1)       # (n, 6, nu): x_j = free_j + Gam_j U
    W = np.diag(np.concatenate([weights.q_pos, weights.q_vel, np.zeros(nx - 6)]))
    P = np.zeros((nx, nx))                  # the terminal weight over [p, v]; a~ unweighted
    P[:6, :6] = weights.terminal
    W = [W] * (n - 1) + [P]
    H = sum(G.T @ Wj @ G for G, Wj in zip(Gam, W, strict=True))
    f = sum(G.T @ Wj @ (x - x_ref) for G, Wj, x in zip(Gam, W, free, strict=True))
    R = np.diag(weights.r)
    for j in range(n):
        S = np.zeros((3, mpc.nu))
        S[:, 3 * mpc.stage_input[j]:3 * mpc.stage_input[j] + 3] = np.eye(3)
        H = H + S.T @ R @ S
        f = f - S.T @ R @ u_ref[min(j, L - 1)]
    return H, f


@pytest.mark.parametrize('stages, horizons, lag', [
    (1, (60, 25), 0.0), (21, (60, 25), 0.0), (40, (60, 25), 0.0), (60, (60, 25), 0.0),
    (21, (60, 60), 0.0), (5, (30, 1), 0.0), (70, (60, 25), 0.0), (8, (5, 5), 0.0),
    (1, (60, 25), 0.2), (21, (60, 25), 0.05), (70, (60, 25), 0.1), (5, (30, 1), 0.2)])
def test_condensed_cost_equals_the_rolled_out_objective(stages, horizons, lag):
    """`LtvMpc.prepare` (head condensed stage by stage, tail as one quadratic form; the linear
    term as a map from [x0, g, 1]) against the objective built by brute-force rollouts, for
    models with 1 to more than N stages and control horizons 1, 25 and N, without and with an
    acceleration lag (state [p, v, a~]), and two initial states and affine terms on one
    prepared QP."""
    cfg = replace(CFG, **{'mpc.horizon': horizons[0], 'mpc.control_horizon': horizons[1],
                          'vehicle.accel_lag': lag})
    tau = np.arange(stages)[:, None] * 0.01
    omega = np.array([0.3, -0.4, 1.5]) + tau * np.array([0.5, 0.2, -2.0])
    mpc = LtvMpc(cfg.mpc, cfg.vehicle)
    p_ref, w = np.array([1.0, 0.0, 1.5]), _weights(cfg)
    prep = None
    for x0, a_app in (([0.9, 0.1, 1.3, 0.2, -0.1, 0.05, 0.3, -0.2, 0.1],
                       [0.8, -0.3, GRAVITY + 0.4]),
                      ([-0.4, 0.7, 2.1, -0.3, 0.4, 0.0, -1.0, 0.5, 0.4],
                       [-2.5, 1.0, GRAVITY - 1.5])):
        model = platform_model(omega, np.tile([0.5, 0.2, -2.0], (stages, 1)), a_app, None,
                               cfg.scheduling, True, lag=lag)
        x0 = x0[:model.nx]
        prep = prep or mpc.prepare(model, p_ref, w)        # g does not enter `prepare`
        H, f = prep.H, prep.linear_term(np.array(x0), model.g)
        H_ref, f_ref = _brute_force_qp(mpc, x0, p_ref, model, w)
        scale = np.abs(H_ref).max()
        np.testing.assert_allclose(H, H_ref, rtol=1e-8, atol=1e-9 * scale)
        np.testing.assert_allclose(f, f_ref, rtol=1e-8, atol=1e-9 * np.abs(f_ref).max())
        np.testing.assert_allclose(prep.H_chol.T @ prep.H_chol, H, rtol=2e-9,
                                   atol=1e-12 * scale)
