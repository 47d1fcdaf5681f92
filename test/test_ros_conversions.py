"""Message <-> core conversion (coni_tracker.nodes.conversions) without a running graph."""
import math

import numpy as np
import pytest

pytest.importorskip('rclpy')
pytest.importorskip('geometry_msgs.msg')

from coni_tracker.config import PreprocessConfig
from coni_tracker.frames import quat_to_rot, rot_to_quat, rpy_to_rot
from coni_tracker.nodes import conversions as cv
from coni_tracker.params import replace
from coni_tracker.preprocessing import ImuPreprocessor
from coni_tracker.types import (
    ImuSample,
    PlatformEstimate,
    PlatformMeasurement,
    RelativeState,
    Setpoint,
)

RNG = np.random.default_rng(3)


def random_spd(n):
    A = RNG.standard_normal((n, n))
    return A @ A.T + n * np.eye(n)


def test_stamps_are_exact_in_nanoseconds():
    for t in (0.0, 0.005, 0.01, 12.345678901, 1.7e9 + 0.25):
        stamp = cv.sec_to_stamp(t)
        assert cv.stamp_ns(stamp) == round(t * 1e9)
        assert cv.stamp_to_sec(stamp) == pytest.approx(t, abs=1e-6)   # float64 at 1.7e9 s
    # k * dt of the controller and the simulator's accumulated time give the same stamp
    assert cv.stamp_ns(cv.sec_to_stamp(30 * 0.01)) == cv.stamp_ns(cv.sec_to_stamp(
        sum([0.01] * 30)))


def test_imu_roundtrip_follows_rep145():
    s = ImuSample(t=1.5, gyro=np.array([0.1, -0.2, 0.3]), accel=np.array([0.5, 0.0, 9.81]))
    m = cv.imu_sample_to_msg(s, 'ugv_imu', gyro_var=0.0225, accel_var=0.0144)
    assert m.header.frame_id == 'ugv_imu'
    assert m.orientation_covariance[0] == -1.0         # no orientation estimate
    assert m.linear_acceleration.z == pytest.approx(9.81)  # specific force: +g up at rest
    assert np.diag(np.reshape(m.angular_velocity_covariance, (3, 3))) == pytest.approx(
        [0.0225] * 3)
    back = cv.imu_sample_from_msg(m)
    assert back.t == pytest.approx(1.5)
    assert back.gyro == pytest.approx(s.gyro)
    assert back.accel == pytest.approx(s.accel)


@pytest.mark.parametrize('lever_arm_in', ['preprocessor', 'ukf'])
def test_measurement_pair_restores_the_specific_force_at_the_imu(lever_arm_in):
    """f_imu_G is not sent; the reader restores it exactly as ImuPreprocessor removed it."""
    cfg = replace(PreprocessConfig(), lever_arm=(0.4, -0.2, 0.3), mount_rpy=(0.1, -0.05, 0.3),
                  lever_arm_in=lever_arm_in)
    pre = ImuPreprocessor(cfg)
    R_IMU_G = rpy_to_rot(*cfg.mount_rpy).T
    checked = 0
    for k in range(60):
        t = k * 0.005
        omega = np.array([0.1 * math.sin(3 * t), 0.2, 1.0 + t])
        gyro = R_IMU_G @ omega + 0.05 * RNG.standard_normal(3)
        accel = R_IMU_G @ np.array([1.0, 0.5, 9.8]) + 0.1 * RNG.standard_normal(3)
        meas = pre.update(ImuSample(t, gyro, accel))
        if meas is None:
            continue
        imu, acc = cv.measurement_to_msgs(meas, 'ugv')
        assert imu.header.stamp == acc.header.stamp
        assert (imu.header.frame_id, acc.header.frame_id) == ('ugv', 'ugv')
        back = cv.measurement_from_msgs(imu, acc)
        assert back.t == pytest.approx(meas.t, abs=1e-9)
        for name in ('omega_G', 'alpha_G', 'a_app_G', 'f_imu_G'):
            assert getattr(back, name) == pytest.approx(getattr(meas, name), abs=1e-12)
        checked += 1
    assert checked > 50


def test_estimate_roundtrip_keeps_what_the_controller_uses():
    P = random_spd(9)
    est = PlatformEstimate(t=2.02, omega_G=np.array([0.0, 0.1, 1.2]),
                           alpha_G=np.array([0.0, 0.0, 2.0]),
                           a_app_G=np.array([2.5, 0.3, 9.8]), P=P, confidence=0.8)
    tw, ac = cv.estimate_to_msgs(est, 'ugv')
    C = np.reshape(tw.twist.covariance, (6, 6))
    assert np.diag(C)[:3] == pytest.approx([cv.UNKNOWN_VARIANCE] * 3)   # UGV velocity: unknown
    assert tw.twist.twist.linear.x == 0.0
    back = cv.estimate_from_msgs(tw, ac, 0.8)
    assert back.t == pytest.approx(2.02)
    assert back.omega_G == pytest.approx(est.omega_G)
    assert back.alpha_G == pytest.approx(est.alpha_G)
    assert back.a_app_G == pytest.approx(est.a_app_G)
    assert back.confidence == 0.8
    # diagonal blocks and the alpha / a_app cross term travel; tr(P) is exact
    for i, j in ((0, 0), (3, 3), (6, 6), (3, 6), (6, 3)):
        assert back.P[i:i + 3, j:j + 3] == pytest.approx(P[i:i + 3, j:j + 3])
    assert np.trace(back.P) == pytest.approx(np.trace(P))
    assert cv.estimate_is_valid(back)
    bad = PlatformEstimate(t=1.0, omega_G=np.array([np.nan, 0, 0]), alpha_G=np.zeros(3),
                           a_app_G=np.zeros(3))
    assert not cv.estimate_is_valid(bad)


def test_relative_odometry_carries_the_twist_in_the_child_frame():
    R_G_A = rpy_to_rot(0.2, -0.1, 1.0)
    rs = RelativeState(t=3.0, p_G_A=np.array([0.1, -0.2, 1.5]), v_G_A=np.array([1.0, 0.0, 0.2]),
                       q_G_A=rot_to_quat(R_G_A))
    m = cv.relative_state_to_odom(rs, 'ugv', 'uav', sigma_p=0.02, sigma_v=0.05, sigma_theta=0.01)
    assert (m.header.frame_id, m.child_frame_id) == ('ugv', 'uav')
    assert cv.vec(m.twist.twist.linear) == pytest.approx(R_G_A.T @ rs.v_G_A)   # in A
    assert np.reshape(m.pose.covariance, (6, 6))[0, 0] == pytest.approx(0.02 ** 2)
    back = cv.relative_state_from_odom(m)
    assert back.p_G_A == pytest.approx(rs.p_G_A)
    assert back.v_G_A == pytest.approx(rs.v_G_A)
    assert quat_to_rot(back.q_G_A) == pytest.approx(R_G_A)


def test_unusable_quaternion_gives_a_state_the_controller_refuses():
    from coni_tracker.config import ControllerConfig
    from coni_tracker.controller import CgsMpcController
    rs = RelativeState(t=1.0, p_G_A=np.zeros(3), v_G_A=np.zeros(3),
                       q_G_A=np.array([1.0, 0.0, 0.0, 0.0]))
    m = cv.relative_state_to_odom(rs, 'ugv', 'uav')
    m.pose.pose.orientation.w = 0.0                     # all-zero quaternion
    back = cv.relative_state_from_odom(m)
    assert np.all(np.isnan(back.v_G_A))
    ctrl = CgsMpcController(ControllerConfig(), [0.0, 0.0, 1.5])
    assert not ctrl.set_relative_state(back)
    assert ctrl.rejected == 1


def test_a_reused_output_message_equals_a_fresh_one():
    """The writers' `out` (a node's reused message) is overwritten completely."""
    from rclpy.serialization import serialize_message

    def ests():
        for t in (1.0, 1.01):
            yield PlatformEstimate(t=t, omega_G=RNG.standard_normal(3),
                                   alpha_G=RNG.standard_normal(3),
                                   a_app_G=RNG.standard_normal(3), P=random_spd(9))
    out = None
    for est in ests():
        out = cv.estimate_to_msgs(est, 'ugv', out)
        fresh = cv.estimate_to_msgs(est, 'ugv')
        assert [serialize_message(m) for m in out] == [serialize_message(m) for m in fresh]
    out = None
    for t in (1.0, 1.005):
        meas = PlatformMeasurement(t=t, omega_G=RNG.standard_normal(3),
                                   alpha_G=RNG.standard_normal(3),
                                   a_app_G=RNG.standard_normal(3), f_imu_G=np.zeros(3))
        out = cv.measurement_to_msgs(meas, 'ugv', out)
        fresh = cv.measurement_to_msgs(meas, 'ugv')
        assert [serialize_message(m) for m in out] == [serialize_message(m) for m in fresh]
    out = None
    for t in (2.0, 2.01):
        sp = Setpoint(t=t, thrust=float(RNG.uniform(5, 12)), rates_A=RNG.standard_normal(3))
        out = cv.setpoint_to_msg(sp, 'uav', out)
        assert serialize_message(out) == serialize_message(cv.setpoint_to_msg(sp, 'uav'))


def test_finite_takes_floats_and_arrays():
    assert cv.finite(1.0, np.ones(3), np.eye(3), 2)
    assert not cv.finite(float('nan'), np.ones(3))
    assert not cv.finite(1.0, np.array([0.0, np.inf]))
    assert not cv.finite(np.float64('nan'))


def test_setpoint_encoding_on_rate_thrust():
    sp = Setpoint(t=4.56, thrust=9.7, rates_A=np.array([0.1, -0.2, 0.05]))
    m = cv.setpoint_to_msg(sp, 'uav')
    assert m.header.frame_id == 'uav'
    assert (m.twist.linear.x, m.twist.linear.y, m.twist.linear.z) == (0.0, 0.0, 9.7)
    assert cv.vec(m.twist.angular) == pytest.approx(sp.rates_A)
    back = cv.setpoint_from_msg(m)
    assert back.t == pytest.approx(4.56)
    assert back.thrust == 9.7
    assert back.rates_A == pytest.approx(sp.rates_A)


def test_reference_pose_gives_position_and_yaw():
    from geometry_msgs.msg import PoseStamped
    m = PoseStamped()
    m.header.frame_id = 'ugv'
    cv.set_vec(m.pose.position, [0.5, 0.0, 2.0])
    cv.set_quat(m.pose.orientation, rot_to_quat(rpy_to_rot(0.0, 0.0, 0.7)))
    p, yaw = cv.reference_from_pose(m)
    assert p == pytest.approx([0.5, 0.0, 2.0])
    assert yaw == pytest.approx(0.7)
    cv.set_quat(m.pose.orientation, [math.nan, 0.0, 0.0, 0.0])
    assert math.isnan(cv.reference_from_pose(m)[1])


def test_world_odometry_roundtrip():
    R = rpy_to_rot(0.05, 0.02, -2.0)
    v_W, w_B = np.array([3.0, -1.0, 0.1]), np.array([0.0, 0.1, 1.0])
    m = cv.world_odom(7.0, [10.0, 5.0, 0.0], v_W, rot_to_quat(R), w_B, 'world', 'ugv')
    t, p, v, R_back, w = cv.world_from_odom(m)
    assert (t, m.header.frame_id, m.child_frame_id) == (7.0, 'world', 'ugv')
    assert p == pytest.approx([10.0, 5.0, 0.0])
    assert v == pytest.approx(v_W)
    assert R_back == pytest.approx(R)
    assert w == pytest.approx(w_B)


def test_readers_work_on_rosbags_messages():
    """coni-tracker-analyze reads bags without ROS: the readers only use attributes."""
    pytest.importorskip('rosbags')
    from rclpy.serialization import serialize_message
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    sp = Setpoint(t=1.25, thrust=9.5, rates_A=np.array([0.3, 0.2, 0.1]))
    raw = serialize_message(cv.setpoint_to_msg(sp, 'uav'))
    msg = ts.deserialize_cdr(raw, 'geometry_msgs/msg/TwistStamped')
    back = cv.setpoint_from_msg(msg)
    assert back.t == pytest.approx(1.25)
    assert back.rates_A == pytest.approx(sp.rates_A)
    est = PlatformEstimate(t=1.0, omega_G=np.ones(3), alpha_G=np.zeros(3),
                           a_app_G=np.array([0, 0, 9.8]), P=random_spd(9), confidence=0.5)
    tw, ac = cv.estimate_to_msgs(est, 'ugv')
    tw2 = ts.deserialize_cdr(serialize_message(tw), 'geometry_msgs/msg/TwistWithCovarianceStamped')
    ac2 = ts.deserialize_cdr(serialize_message(ac), 'geometry_msgs/msg/AccelWithCovarianceStamped')
    assert cv.estimate_from_msgs(tw2, ac2, 0.5).P == pytest.approx(
        cv.estimate_from_msgs(tw, ac, 0.5).P)


def test_a_run_that_did_not_keep_up_is_flagged():
    """coni-tracker-analyze / -demo warn when ticks were missed or the simulator fell behind."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from coni_tracker.tools.analyze import run_warnings

    def diag(**values):
        st = DiagnosticStatus(name='coni_tracker: x',
                              values=[KeyValue(key=k.replace('_', ' '), value=str(v))
                                      for k, v in values.items()])
        return DiagnosticArray(status=[st])

    assert run_warnings(1000, 1000, [diag(missed_ticks=0, late_steps=0)]) == []
    assert run_warnings(995, 1000, []) == []                # 99.5 % answered: fine
    short = run_warnings(980, 1000, [])
    assert '980 of 1000' in short[0] and 'lockstep' in short[-1]
    # only each node's last diagnostics count (they are cumulative); up to 1 % may be late
    assert run_warnings(1000, 1000, [diag(missed_ticks=20, late_steps=5),
                                     diag(missed_ticks=4, late_steps=5)]) == []
    late = run_warnings(1000, 1000, [diag(missed_ticks=0, late_steps=3),
                                     diag(missed_ticks=6, late_steps=5)])
    assert late[0].startswith('mpc: 6 missed ticks, 5 steps taken late')
    assert run_warnings(1000, 1000, [diag(**{'slip [s]': 0.05})], duration=10.0) == []
    behind = run_warnings(1000, 1000, [diag(**{'slip [s]': 0.3})], duration=10.0)
    assert behind[0].startswith('sim: 0.30 s behind')


def test_the_analyzer_reads_a_stack_recorded_under_a_namespace(tmp_path):
    """`coni-tracker-analyze --namespace uav3`: the stack's topics from /uav3, the shared ones
    from where they are, each keyed by its TOPICS name."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from coni_tracker.tools.analyze import TOPICS, read_bag
    store, string = get_typestore(Stores.ROS2_JAZZY), 'std_msgs/msg/String'
    texts = {'/uav3/uav/mpc/config': 'ours', '/uav/mpc/config': 'another stack',
             '/sim/scenario': 'shared', '/uav3/sim/scenario': 'not a topic of the stack'}
    with Writer(tmp_path / 'bag', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for i, (topic, text) in enumerate(texts.items()):
            conn = writer.add_connection(topic, string, typestore=store)
            writer.write(conn, i, store.serialize_cdr(store.types[string](data=text), string))
    ours = read_bag(tmp_path / 'bag', namespace='uav3')
    assert [m.data for m in ours[TOPICS['config']]] == ['ours']
    assert [m.data for m in ours[TOPICS['scenario']]] == ['shared']
    plain = read_bag(tmp_path / 'bag')
    assert [m.data for m in plain[TOPICS['config']]] == ['another stack']


def test_a_transform_places_the_child_frame_as_its_world_odometry_does():
    q = rot_to_quat(rpy_to_rot(0.1, -0.2, 0.7))
    tf = cv.transform_stamped(2.5, 'world', 'lead/uav', [1.0, -2.0, 3.0], q)
    odom = cv.world_odom(2.5, [1.0, -2.0, 3.0], np.zeros(3), q, np.zeros(3), 'world', 'lead/uav')
    assert (tf.header.frame_id, tf.child_frame_id) == ('world', 'lead/uav')
    assert cv.stamp_ns(tf.header.stamp) == cv.stamp_ns(odom.header.stamp) == 2_500_000_000
    t, r = tf.transform.translation, tf.transform.rotation
    np.testing.assert_array_equal([t.x, t.y, t.z], cv.vec(odom.pose.pose.position))
    np.testing.assert_array_equal([r.w, r.x, r.y, r.z], cv.quat(odom.pose.pose.orientation))
