"""The onboard core under bad input: no exception escapes, every setpoint is finite and within
the vehicle's limits, and one poisoned message of any kind (absurd finite values, non-finite
values, wrong shapes, stamps far in the future or the past) does not outlive itself: two
seconds after it, the setpoint is what it is in the same run without it.

The run: the UGV at rest, the UAV hovering at the reference 2 m above it; IMU at 200 Hz,
relative state and control at 100 Hz (`OnboardStack`, what coni-tracker-eval runs), with a
20-step horizon to keep the test short (the input handling does not depend on it).
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coni_tracker.config import load_controller_config
from coni_tracker.controller import OnboardStack
from coni_tracker.types import ImuSample, RelativeState

CFG = load_controller_config(overrides={'mpc.horizon': 20, 'mpc.control_horizon': 10})
P_REF = np.array([0.0, 0.0, 2.0])
DT = CFG.mpc.dt
GYRO, ACCEL = np.zeros(3), np.array([0.0, 0.0, 9.80665])
Q_LEVEL = np.array([1.0, 0.0, 0.0, 0.0])


def valid_imu(t):
    return ImuSample(t, GYRO, ACCEL)


def valid_state(t):
    return RelativeState(t, P_REF.copy(), np.zeros(3), Q_LEVEL.copy())


def within_limits(sp) -> bool:
    return CFG.vehicle.admits(sp.thrust, sp.rates_A)


def run(duration, inject=None):
    """Setpoints of the run; inject(stack, k) may feed bad input before tick k's valid data."""
    stack = OnboardStack(CFG, P_REF)
    out = []
    for k in range(round(duration / DT)):
        t = k * DT
        if inject is not None:
            inject(stack, k)
        stack.on_imu(valid_imu(t - 0.5 * DT))
        stack.on_imu(valid_imu(t))
        stack.on_relative_state(valid_state(t))
        sp = stack.step(t)
        assert within_limits(sp), (k, sp)
        out.append(sp)
    return out


POISON_AT, SETTLE = 60, 200           # ticks: the poison at 0.6 s, compared 2 s later
IMU_POISON = {
    'gyro 1e100': lambda t: ImuSample(t, [1e100, 0.0, 0.0], ACCEL),
    'accel 1e300': lambda t: ImuSample(t, GYRO, [1e300, 0.0, 9.81]),
    'gyro nan': lambda t: ImuSample(t, [math.nan, 0.0, 0.0], ACCEL),
    'accel inf': lambda t: ImuSample(t, GYRO, [0.0, math.inf, 9.81]),
    'gyro 3x3': lambda t: ImuSample(t, np.eye(3), ACCEL),
    'accel 2 values': lambda t: ImuSample(t, GYRO, [0.0, 9.81]),
    'stamp +1e6 s': lambda t: ImuSample(t + 1e6, GYRO, ACCEL),
    'stamp +1e300 s': lambda t: ImuSample(t + 1e300, GYRO, ACCEL),
    'stamp -1e6 s': lambda t: ImuSample(t - 1e6, GYRO, ACCEL),
    'stamp nan': lambda t: ImuSample(math.nan, GYRO, ACCEL),
    'implausible but finite gyro 1e4': lambda t: ImuSample(t, [0.0, 0.0, 1e4], ACCEL),
}
STATE_POISON = {
    'position 1e6 m': lambda t: RelativeState(t, [1e6, 0.0, 2.0], np.zeros(3), Q_LEVEL),
    'velocity 1e4 m/s': lambda t: RelativeState(t, P_REF, [1e4, 0.0, 0.0], Q_LEVEL),
    'quaternion x1e160': lambda t: RelativeState(t, P_REF, np.zeros(3), 1e160 * Q_LEVEL),
    'quaternion zero': lambda t: RelativeState(t, P_REF, np.zeros(3), np.zeros(4)),
    'position nan': lambda t: RelativeState(t, [math.nan, 0.0, 2.0], np.zeros(3), Q_LEVEL),
    'position 2 values': lambda t: RelativeState(t, [0.0, 2.0], np.zeros(3), Q_LEVEL),
    'stamp +1e6 s': lambda t: RelativeState(t + 1e6, P_REF, np.zeros(3), Q_LEVEL),
    'stamp +1e300 s': lambda t: RelativeState(t + 1e300, P_REF, np.zeros(3), Q_LEVEL),
    'stamp -1e6 s': lambda t: RelativeState(t - 1e6, P_REF, np.zeros(3), Q_LEVEL),
    'stamp string': lambda t: RelativeState('now', P_REF, np.zeros(3), Q_LEVEL),
}
REFERENCE_POISON = {'reference 1e6 m': ([1e6, 0.0, 2.0], 0.0), 'reference nan': (
    [math.nan, 0.0, 2.0], 0.0), 'reference 2 values': ([0.0, 2.0], 0.0),
    'yaw nan': (P_REF, math.nan)}


@pytest.fixture(scope='module')
def clean():
    return run((POISON_AT + SETTLE + 1) * DT)


def recovered(clean_sp, sp) -> bool:
    return (abs(sp.thrust - clean_sp.thrust) < 0.05
            and np.allclose(sp.rates_A, clean_sp.rates_A, atol=0.02))


POISONS = [('imu', k) for k in sorted(IMU_POISON)] + [('state', k) for k in sorted(STATE_POISON)]


@pytest.mark.parametrize('stream,kind', POISONS)
def test_one_poisoned_message_does_not_outlive_itself(clean, stream, kind):
    def inject(stack, k):
        if k == POISON_AT:
            t = k * DT - 0.25 * DT
            if stream == 'imu':
                stack.on_imu(IMU_POISON[kind](t))
            else:
                stack.on_relative_state(STATE_POISON[kind](t))
    sps = run((POISON_AT + SETTLE + 1) * DT, inject)
    assert recovered(clean[-1], sps[-1]), (stream, kind, sps[-1], clean[-1])


@pytest.mark.parametrize('kind', sorted(REFERENCE_POISON))
def test_a_poisoned_reference_is_refused(clean, kind):
    def inject(stack, k):
        if k == POISON_AT:
            before = stack.controller.rejected
            stack.controller.set_reference(*REFERENCE_POISON[kind])
            assert stack.controller.rejected == before + 1
    sps = run((POISON_AT + SETTLE + 1) * DT, inject)
    assert recovered(clean[-1], sps[-1]), (kind, sps[-1], clean[-1])


garbage_value = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=5),
    st.just(np.eye(3)), st.text(max_size=3), st.none())


@settings(max_examples=40, deadline=None)
@given(garbage=st.lists(st.tuples(st.sampled_from(['imu', 'state']), garbage_value,
                                  garbage_value, garbage_value, garbage_value),
                        min_size=50, max_size=300))
def test_garbage_between_valid_data_never_escapes_or_gives_a_bad_setpoint(garbage):
    """Random garbage messages mixed into a valid stream: nothing raises, every setpoint is
    finite and within the limits (checked in `run`), and tracking resumes."""
    per_tick = max(1, len(garbage) // 100)

    def inject(stack, k):
        for kind, a, b, c, d in garbage[k * per_tick:(k + 1) * per_tick]:
            if kind == 'imu':
                stack.on_imu(ImuSample(a, b, c))
            else:
                stack.on_relative_state(RelativeState(a, b, c, d))
    sps = run(3.0, inject)
    assert abs(sps[-1].thrust - 9.80665) < 0.5
