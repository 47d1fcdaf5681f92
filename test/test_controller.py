"""CgsMpcController: preparing the QP between steps (`prepare`) changes nothing but when the
work is done."""
import numpy as np

from coni_tracker.config import ControllerConfig
from coni_tracker.controller import CgsMpcController
from coni_tracker.frames import E3, GRAVITY
from coni_tracker.types import PlatformEstimate, RelativeState

CFG = ControllerConfig()
DT = CFG.mpc.dt
P_REF = np.array([1.0, 0.0, 1.5])


def _inputs(k: int):
    """A turning, pitching platform and a UAV near the reference at step k (smooth in k)."""
    t = k * DT
    omega = np.array([0.3 * np.sin(2 * t), 0.2 * np.cos(3 * t), 1.5 * np.sin(t)])
    alpha = np.array([0.6 * np.cos(2 * t), -0.6 * np.sin(3 * t), 1.5 * np.cos(t)])
    a_app = GRAVITY * E3 + np.array([2.0 * np.sin(1.5 * t), 1.0 * np.cos(t), 0.5])
    P = np.diag(np.full(9, 1e-3 * (1.0 + np.sin(t) ** 2)))
    est = PlatformEstimate(t, omega, alpha, a_app, P, 0.9)
    p = P_REF + 0.05 * np.array([np.sin(4 * t), np.cos(5 * t), np.sin(3 * t)])
    rs = RelativeState(t, p, 0.1 * np.array([np.cos(4 * t), -np.sin(5 * t), 0.0]),
                       np.array([1.0, 0.0, 0.0, 0.0]))
    return est, rs


def _fly(ctrl: CgsMpcController, steps: int, prepare_between: bool, events=None):
    """Setpoints (thrust, rates) of `steps` steps and the modes flown, with a relative-state
    dropout (hold), a platform dropout (static gravity); events[k](ctrl) runs before step
    k's data."""
    out, modes = [], set()
    for k in range(steps):
        if events and k in events:
            events[k](ctrl)
        est, rs = _inputs(k)
        if not (120 <= k < 150):                        # 0.3 s without platform estimate
            ctrl.set_platform(est)
        if not (60 <= k < 75):                          # 0.15 s without relative state
            ctrl.set_relative_state(rs)
        sp = ctrl.step(k * DT)
        out.append(np.concatenate([[sp.thrust], sp.rates_A]))
        modes.add(ctrl.report.mode)
        if prepare_between:
            ctrl.prepare()
    return np.array(out), modes


def test_preparing_between_steps_gives_the_same_setpoints():
    """The node calls `prepare()` after each step; `eval` lets `step` prepare: the setpoints
    are identical, through a relative-state dropout (hold and back), a platform dropout
    (static-gravity fallback and back) and a reference change that arrives after the next
    step was prepared."""
    move = {200: lambda c: c.set_reference(P_REF + np.array([0.3, -0.2, 0.1]))}
    ahead = CgsMpcController(CFG, P_REF)
    lazy = CgsMpcController(CFG, P_REF)
    (a, modes), (b, _) = _fly(ahead, 260, True, move), _fly(lazy, 260, False, move)
    np.testing.assert_array_equal(a, b)
    assert np.isfinite(a).all() and modes == {'mpc', 'static_gravity', 'hold'}
    assert np.abs(a[1:, 0] - a[:-1, 0]).max() > 0.0


def test_the_prepared_step_only_solves():
    """After `prepare()` the step does not build the QP again: it reuses the prepared one."""
    ctrl = CgsMpcController(CFG, P_REF)
    _fly(ctrl, 3, True)
    prepared = ctrl._prepared
    assert prepared is not None
    est, rs = _inputs(3)
    ctrl.set_platform(est)
    ctrl.set_relative_state(rs)
    ctrl.step(3 * DT)
    assert ctrl.report.prepare_ms == prepared.qp.prepare_ms
    assert ctrl.report.compute_ms > 0 and ctrl.report.mode == 'mpc'


def test_prepare_every_builds_the_qp_on_every_other_step():
    """mpc.prepare_every 2: the QP is built on every other step, anew at once for a new
    reference or a mode change; the setpoints stay close to those of a QP built every step."""
    from dataclasses import replace
    cfg = {n: replace(CFG, mpc=replace(CFG.mpc, prepare_every=n)) for n in (1, 2)}
    each, every_other = CgsMpcController(cfg[1], P_REF), CgsMpcController(cfg[2], P_REF)
    built = {each: 0, every_other: 0}
    for ctrl in built:
        def counted(*args, _ctrl=ctrl, _build=ctrl.mpc.prepare):
            built[_ctrl] += 1
            return _build(*args)
        ctrl.mpc.prepare = counted
    moved = P_REF + np.array([0.3, -0.2, 0.1])
    move = {200: lambda c: c.set_reference(moved)}
    (a, _), (b, modes) = _fly(each, 260, True, move), _fly(every_other, 260, True, move)
    assert modes == {'mpc', 'static_gravity', 'hold'}
    assert built[each] >= 245                   # the steps flown on the MPC, and the restarts
    assert 0.5 * built[each] <= built[every_other] <= 0.55 * built[each]
    assert every_other._reusable.p_ref is moved or np.array_equal(
        every_other._reusable.p_ref, moved)
    assert np.isfinite(b).all()
    diff = np.abs(a - b).mean(axis=0) / np.abs(a).mean(axis=0)   # thrust, rates
    assert diff.max() < 0.05, diff
