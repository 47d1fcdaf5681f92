"""The attitude-target setpoint mode: the controller's target relative to the UAV, the bridge's
composition with the autopilot's attitude (FLU/ENU -> FRD/NED), the stand-in's PX4-like
attitude controller, and the mapping's target against its own rates."""
from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mavlink_support import free_port

from coni_tracker.config import VehicleConfig
from coni_tracker.frames import (
    GRAVITY,
    attitude_flu_enu_to_frd_ned,
    rot_to_quat,
    rotvec_to_rot,
    rpy_to_rot,
    vee,
)
from coni_tracker.mapping import SetpointMapper
from coni_tracker.params import load
from coni_tracker.px4.bridge import Px4Bridge
from coni_tracker.px4.config import BridgeConfig
from sim_bridge.px4_endpoint import AttitudeGains, Px4Endpoint, attitude_rates

angles = st.floats(-0.6, 0.6)


def _angle(R_a, R_b) -> float:
    """Rotation angle between two rotation matrices [rad]."""
    return float(np.arccos(np.clip((np.trace(R_a.T @ R_b) - 1.0) / 2.0, -1.0, 1.0)))


@pytest.fixture
def linked():
    """A bridge in attitude mode on udpin and the PX4 stand-in sending to it, link up."""
    port = free_port()
    bridge = Px4Bridge(load(BridgeConfig, {'url': f'udpin:127.0.0.1:{port}', 'stream_rates': [],
                                           'setpoint_mode': 'attitude'}))
    ep = Px4Endpoint(f'udpout:127.0.0.1:{port}')
    ep.poll(0.0)                                  # its first heartbeat
    for _ in range(100):
        time.sleep(0.005)
        bridge.spin_once(0.01)
        if bridge.link == 'up':
            break
    assert bridge.link == 'up'
    yield bridge, ep
    bridge.close()
    ep.close()


def _sent(bridge, ep, now, R_A_Ad, thrust=GRAVITY):
    """Forward one setpoint with target R_A_Ad; the stand-in's view of it."""
    assert bridge.forward(now, now, thrust, (0.3, -0.2, 0.1), R_A_Ad=R_A_Ad)
    for _ in range(200):
        time.sleep(0.002)
        if ep.poll(now):
            return ep
    raise AssertionError('the stand-in received no setpoint')


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])   # one link for all
@given(att=st.tuples(angles, angles, st.floats(-3.1, 3.1)), rel=st.tuples(angles, angles,
                                                                              angles))
def test_the_target_reaches_the_autopilot_as_its_attitude_times_the_relative_target(
        linked, att, rel):
    """R_W_Ad on the autopilot's side = R_W_A (its attitude) R_A_Ad, through FLU->FRD and
    ENU->NED on the bridge and back on the stand-in."""
    bridge, ep = linked
    R_W_A, R_A_Ad = rpy_to_rot(*att), rpy_to_rot(*rel)
    bridge.vehicle.q_NED_FRD = attitude_flu_enu_to_frd_ned(rot_to_quat(R_W_A))
    bridge.vehicle.attitude_t = 1.0
    _sent(bridge, ep, 1.0, R_A_Ad)
    assert ep.attitude_target is not None
    assert _angle(ep.attitude_target, R_W_A @ R_A_Ad) < 1e-6
    assert bridge.stats.attitude_targets >= 1


def test_rates_are_sent_without_a_target_or_a_recent_attitude(linked):
    bridge, ep = linked
    _sent(bridge, ep, 1.0, np.eye(3))              # no autopilot attitude heard yet
    assert ep.attitude_target is None
    assert np.allclose(ep.setpoint.rates_A, (0.3, -0.2, 0.1))
    bridge.vehicle.q_NED_FRD, bridge.vehicle.attitude_t = np.array([1.0, 0, 0, 0]), 1.0
    _sent(bridge, ep, 1.05, None)                   # a hold or take-off setpoint
    assert ep.attitude_target is None
    _sent(bridge, ep, 1.5, np.eye(3))               # the attitude 0.5 s old
    assert ep.attitude_target is None
    _sent(bridge, ep, 1.06, np.diag([1.0, 1.0, -1.0]))   # no rotation: rates, counted
    assert ep.attitude_target is None and bridge.stats.invalid_attitude == 1
    _sent(bridge, ep, 1.07, np.eye(3))
    assert ep.attitude_target is not None and bridge.stats.attitude_targets == 1


def test_the_px4_attitude_controller_is_zero_at_the_target_and_converges():
    R_d = rpy_to_rot(0.2, -0.3, 1.0)
    assert np.allclose(attitude_rates(R_d, R_d), 0.0, atol=1e-12)
    g = AttitudeGains()
    small = attitude_rates(np.eye(3), rpy_to_rot(0.01, 0.0, 0.0))
    assert small == pytest.approx([g.k_roll * 0.01, 0.0, 0.0], rel=1e-3, abs=1e-9)
    R, dt = rpy_to_rot(-0.5, 0.4, -2.0), 0.004      # body rates integrated on the body side
    tilt_err, err = [], []
    for _ in range(2500):              # 10 s: the yaw converges at about 1 / (0.4 k_yaw)
        R = R @ rotvec_to_rot(attitude_rates(R, R_d) * dt)
        tilt_err.append(float(np.arccos(np.clip(R[:, 2] @ R_d[:, 2], -1.0, 1.0))))
        err.append(_angle(R, R_d))
    assert err[-1] < 1e-3
    # the thrust axis first: after 1 s the tilt error is gone, the yaw error is not
    assert tilt_err[250] < 0.01 and err[250] > 0.3


@settings(max_examples=30, deadline=None)
@given(u=st.tuples(st.floats(-4, 4), st.floats(-4, 4), st.floats(5, 15)),
       att=st.tuples(angles, angles, st.floats(-3.1, 3.1)), yaw=st.floats(-3.1, 3.1))
def test_the_mapped_target_is_where_the_rates_steer(u, att, yaw):
    """The mapping's R_G_Ad: thrust axis along u, heading yaw; its attitude-error rates (no
    feed-forward) turn the body towards it."""
    cfg = VehicleConfig(platform_rate_ff=False)
    mapper = SetpointMapper(cfg)
    R_G_A = rpy_to_rot(*att)
    mapped = mapper.map(0.0, np.array(u), R_G_A, np.zeros(3), yaw)
    R_d = mapped.R_G_Ad
    assert np.allclose(R_d @ R_d.T, np.eye(3), atol=1e-9)
    assert np.allclose(R_d[:, 2], np.array(u) / np.linalg.norm(u))
    M = R_d.T @ R_G_A
    e_R = vee(M - M.T)
    rates = -mapper.k_att * e_R
    if np.any(np.abs(rates) >= mapper.rate_max):
        return                                         # clipped: direction only
    R_next = R_G_A @ rotvec_to_rot(rates * 1e-3)
    assert _angle(R_next, R_d) <= _angle(R_G_A, R_d) + 1e-9
