"""Message <-> core-type conversion: the only module that knows both (no graph needed).

Conventions:
  * core quaternions are [w, x, y, z]; geometry_msgs/Quaternion has fields x, y, z, w;
  * stamps are float seconds in the core and builtin_interfaces/Time in messages (`stamp_ns`
    gives the exact integer nanoseconds used to pair messages);
  * nav_msgs/Odometry: pose in header.frame_id, twist in child_frame_id (its definition), so
    the relative velocity v_G_A travels as R_A_G v_G_A and is rotated back on reception;
  * covariances: row-major, a block nobody estimates carries UNKNOWN_VARIANCE on its diagonal
    (sensor_msgs/Imu uses its own convention: element 0 = -1 means "not provided").

Readers (`*_from_*`) only read attributes, so they also work on messages deserialised by
`rosbags` (coni-tracker-analyze runs without ROS). Writers need the ROS message packages.
Readers never filter: a non-finite value is passed on as NaN for the core to refuse and count.
The writers on a node's per-sample path take `out`, message(s) of the right type that they
overwrite completely (a node reuses one per publisher: publish() serialises at once, and a
new message costs about as much as publishing it).
"""
from __future__ import annotations

import functools
import math

import numpy as np

from coni_tracker.frames import quat_to_rot, yaw_of
from coni_tracker.linalg import finite
from coni_tracker.types import (
    ImuSample,
    PlatformEstimate,
    PlatformMeasurement,
    RelativeState,
    Setpoint,
)

try:  # writers only: the readers below must work without a ROS install
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import (
        AccelStamped,
        AccelWithCovarianceStamped,
        TransformStamped,
        TwistStamped,
        TwistWithCovarianceStamped,
    )
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu
    from visualization_msgs.msg import Marker, MarkerArray
except ImportError:  # pragma: no cover - exercised only on machines without ROS messages
    Time = AccelStamped = AccelWithCovarianceStamped = TwistStamped = None
    TwistWithCovarianceStamped = TransformStamped = Odometry = Imu = Marker = MarkerArray = None

UNKNOWN_VARIANCE = 1e6
"""Diagonal of a covariance block that is not estimated (e.g. the UGV's linear velocity)."""

_NAN3 = np.full(3, np.nan)


# -- primitives --------------------------------------------------------------------------------
def stamp_to_sec(stamp) -> float:
    """builtin_interfaces/Time -> float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_ns(stamp) -> int:
    """builtin_interfaces/Time -> exact integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def sec_to_stamp(t: float):
    """Float seconds -> builtin_interfaces/Time (rounded to the nearest nanosecond)."""
    ns = round(float(t) * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def vec(v) -> np.ndarray:
    """geometry_msgs/Vector3 (or Point) -> (3,) array."""
    return np.array([v.x, v.y, v.z], dtype=float)


def set_vec(v, a) -> None:
    """Write a (3,) array into a geometry_msgs/Vector3 or Point."""
    v.x, v.y, v.z = float(a[0]), float(a[1]), float(a[2])


def quat(q) -> np.ndarray:
    """geometry_msgs/Quaternion -> [w, x, y, z]."""
    return np.array([q.w, q.x, q.y, q.z], dtype=float)


def set_quat(q, a) -> None:
    """Write [w, x, y, z] into a geometry_msgs/Quaternion."""
    q.w, q.x, q.y, q.z = float(a[0]), float(a[1]), float(a[2]), float(a[3])


@functools.lru_cache(maxsize=64)
def diag_covariance(diagonal: tuple[float, ...]) -> np.ndarray:
    """Row-major covariance with this diagonal, read-only and shared (messages only carry it:
    a stream's constant covariance is built once, not per message)."""
    out = np.diag(np.asarray(diagonal, dtype=float)).ravel()
    out.flags.writeable = False
    return out


def _unit_quat(q: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(q))
    if not (math.isfinite(n) and n > 0.5):
        return None
    return q / n


# -- UGV IMU (REP-145: raw gyro [rad/s] and specific force [m/s^2] in the IMU frame) ----------
def imu_sample_to_msg(s: ImuSample, frame_id: str, gyro_var: float = 0.0,
                      accel_var: float = 0.0):
    """ImuSample -> sensor_msgs/Imu without orientation (orientation_covariance[0] = -1)."""
    m = Imu()
    m.header.stamp = sec_to_stamp(s.t)
    m.header.frame_id = frame_id
    m.orientation_covariance[0] = -1.0
    set_vec(m.angular_velocity, s.gyro)
    set_vec(m.linear_acceleration, s.accel)
    m.angular_velocity_covariance = diag_covariance((float(gyro_var),) * 3)
    m.linear_acceleration_covariance = diag_covariance((float(accel_var),) * 3)
    return m


def imu_sample_from_msg(m) -> ImuSample:
    """sensor_msgs/Imu -> ImuSample (gyro, specific force; orientation is ignored)."""
    return ImuSample(t=stamp_to_sec(m.header.stamp), gyro=vec(m.angular_velocity),
                     accel=vec(m.linear_acceleration))


# -- preprocessed platform motion at the G origin --------------------------------------------
def measurement_to_msgs(meas: PlatformMeasurement, frame_id: str, out=None):
    """PlatformMeasurement -> (sensor_msgs/Imu, geometry_msgs/AccelStamped), same stamp.

    Imu: angular_velocity = omega_G, linear_acceleration = a_app_G (the IMU moved to the G
    origin, eq. 2.2), covariances unknown (zeros). AccelStamped: linear = f_imu_G (the specific
    force at the IMU, in G, before the lever-arm compensation: what a UKF with the lever arm in
    h(x) measures), angular = alpha_meas (the filtered gyro derivative). `out`: an
    (Imu, AccelStamped) pair to fill, made by this function (only stamp and values change).
    """
    stamp = sec_to_stamp(meas.t)
    if out is not None:
        imu, acc = out
        imu.header.stamp = acc.header.stamp = stamp
        imu.header.frame_id = acc.header.frame_id = frame_id
        set_vec(imu.angular_velocity, meas.omega_G)
        set_vec(imu.linear_acceleration, meas.a_app_G)
        set_vec(acc.accel.linear, meas.f_imu_G)
        set_vec(acc.accel.angular, meas.alpha_G)
        return imu, acc
    imu = Imu()
    imu.header.stamp = stamp
    imu.header.frame_id = frame_id
    imu.orientation_covariance[0] = -1.0
    set_vec(imu.angular_velocity, meas.omega_G)
    set_vec(imu.linear_acceleration, meas.a_app_G)
    acc = AccelStamped()
    acc.header.stamp = stamp
    acc.header.frame_id = frame_id
    set_vec(acc.accel.linear, meas.f_imu_G)
    set_vec(acc.accel.angular, meas.alpha_G)
    return imu, acc


def measurement_from_msgs(imu, accel) -> PlatformMeasurement:
    """(Imu, AccelStamped) of `measurement_to_msgs` -> PlatformMeasurement."""
    return PlatformMeasurement(
        t=stamp_to_sec(imu.header.stamp), omega_G=vec(imu.angular_velocity),
        alpha_G=vec(accel.accel.angular), a_app_G=vec(imu.linear_acceleration),
        f_imu_G=vec(accel.accel.linear))


# -- platform estimate / preview ---------------------------------------------------------------
_TWIST_COV0 = np.zeros((6, 6))
_TWIST_COV0[0:3, 0:3] = UNKNOWN_VARIANCE * np.eye(3)


def estimate_to_msgs(est: PlatformEstimate, frame_id: str, out=None):
    """PlatformEstimate -> (TwistWithCovarianceStamped, AccelWithCovarianceStamped).

    Twist: angular = omega_G with covariance P[omega]; linear (the UGV velocity, not
    estimated) = 0 with UNKNOWN_VARIANCE. Accel: linear = a_app_G, angular = alpha_G, with the
    6x6 covariance of [a_app, alpha] taken from P (including their cross-covariance).
    The omega-alpha and omega-a_app cross terms of P are not transported. `out`: a pair to
    fill, made by this function.
    """
    P = np.asarray(est.P, dtype=float)
    stamp = sec_to_stamp(est.t)
    if out is None:
        tw, ac = TwistWithCovarianceStamped(), AccelWithCovarianceStamped()
        tw.twist.covariance = _TWIST_COV0.flatten()     # a copy: filled in place below
    else:
        tw, ac = out
    tw.header.stamp = ac.header.stamp = stamp
    tw.header.frame_id = ac.header.frame_id = frame_id
    set_vec(tw.twist.twist.angular, est.omega_G)
    C = tw.twist.covariance.reshape(6, 6)          # views: written in place
    C[3:6, 3:6] = P[0:3, 0:3]
    set_vec(ac.accel.accel.linear, est.a_app_G)
    set_vec(ac.accel.accel.angular, est.alpha_G)
    D = ac.accel.covariance.reshape(6, 6)
    D[0:3, 0:3] = P[6:9, 6:9]
    D[3:6, 3:6] = P[3:6, 3:6]
    D[0:3, 3:6] = P[6:9, 3:6]
    D[3:6, 0:3] = P[3:6, 6:9]
    return tw, ac


def estimate_from_msgs(twist, accel, confidence: float) -> PlatformEstimate:
    """The inverse of `estimate_to_msgs` (P block-diagonal in omega | [alpha, a_app])."""
    C = np.asarray(twist.twist.covariance, dtype=float).reshape(6, 6)
    D = np.asarray(accel.accel.covariance, dtype=float).reshape(6, 6)
    P = np.zeros((9, 9))
    P[0:3, 0:3] = C[3:6, 3:6]
    P[6:9, 6:9] = D[0:3, 0:3]
    P[3:6, 3:6] = D[3:6, 3:6]
    P[6:9, 3:6] = D[0:3, 3:6]
    P[3:6, 6:9] = D[3:6, 0:3]
    return PlatformEstimate(t=stamp_to_sec(twist.header.stamp),
                            omega_G=vec(twist.twist.twist.angular),
                            alpha_G=vec(accel.accel.accel.angular),
                            a_app_G=vec(accel.accel.accel.linear), P=P,
                            confidence=float(confidence))


def estimate_is_valid(est: PlatformEstimate) -> bool:
    """Finite values, finite P and a confidence in [0, 1]."""
    return (finite(est.t, est.omega_G, est.alpha_G, est.a_app_G, est.P)
            and 0.0 <= est.confidence <= 1.0)


# -- UAV relative state (nav_msgs/Odometry in the UGV frame) ---------------------------------
def relative_state_to_odom(rs: RelativeState, frame_id: str, child_frame_id: str,
                           sigma_p: float = 0.0, sigma_v: float = 0.0,
                           sigma_theta: float = 0.0):
    """RelativeState -> Odometry: pose (p_G_A, q_G_A) in G; twist linear = R_A_G v_G_A (in A).

    The relative angular velocity is not measured: zero with UNKNOWN_VARIANCE.
    """
    m = Odometry()
    m.header.stamp = sec_to_stamp(rs.t)
    m.header.frame_id = frame_id
    m.child_frame_id = child_frame_id
    set_vec(m.pose.pose.position, rs.p_G_A)
    set_quat(m.pose.pose.orientation, rs.q_G_A)
    R_G_A = quat_to_rot(rs.q_G_A)
    set_vec(m.twist.twist.linear, R_G_A.T @ np.asarray(rs.v_G_A, dtype=float))
    m.pose.covariance = diag_covariance((float(sigma_p) ** 2,) * 3
                                        + (float(sigma_theta) ** 2,) * 3)
    m.twist.covariance = diag_covariance((float(sigma_v) ** 2,) * 3 + (UNKNOWN_VARIANCE,) * 3)
    return m


def relative_state_from_odom(m) -> RelativeState:
    """Odometry -> RelativeState (v_G_A = R_G_A v_A). An unusable quaternion (non-finite or
    |q| < 0.5) yields NaN velocity, which `CgsMpcController.set_relative_state` refuses."""
    q = quat(m.pose.pose.orientation)
    qn = _unit_quat(q)
    v_A = vec(m.twist.twist.linear)
    if qn is None:
        q_out, v_G = q, _NAN3.copy()
    else:
        q_out, v_G = qn, quat_to_rot(qn) @ v_A
    return RelativeState(t=stamp_to_sec(m.header.stamp), p_G_A=vec(m.pose.pose.position),
                         v_G_A=v_G, q_G_A=q_out)


# -- reference (geometry_msgs/PoseStamped in G) ------------------------------------------------
def reference_from_pose(m) -> tuple[np.ndarray, float]:
    """PoseStamped -> (p_ref_G, yaw_ref_G); yaw is NaN for an unusable quaternion."""
    qn = _unit_quat(quat(m.pose.orientation))
    yaw = float('nan') if qn is None else yaw_of(quat_to_rot(qn))
    return vec(m.pose.position), yaw


# -- setpoint on /uav/cmd/rate_thrust --------------------------------------------------------
def setpoint_to_msg(sp: Setpoint, frame_id: str, out=None):
    """Setpoint -> TwistStamped: angular = FLU body rates [rad/s], linear = (0, 0, thrust)
    with thrust the collective mass-normalized thrust [m/s^2]. `out`: a message to fill, made
    by this function."""
    m = TwistStamped() if out is None else out
    m.header.stamp = sec_to_stamp(sp.t)
    m.header.frame_id = frame_id
    set_vec(m.twist.angular, sp.rates_A)
    m.twist.linear.z = float(sp.thrust)
    return m


def setpoint_from_msg(m) -> Setpoint:
    """TwistStamped of `setpoint_to_msg` -> Setpoint (twist.linear.x/y are ignored)."""
    return Setpoint(t=stamp_to_sec(m.header.stamp), thrust=float(m.twist.linear.z),
                    rates_A=vec(m.twist.angular))


# -- simulator truth (nav_msgs/Odometry in world, AccelStamped in G) ------------------------
def world_odom(t: float, p_W, v_W, q_W_B, omega_B, frame_id: str, child_frame_id: str):
    """Body B in W: pose in W, twist in B (linear R_B_W v_W, angular the body rate)."""
    m = Odometry()
    m.header.stamp = sec_to_stamp(t)
    m.header.frame_id = frame_id
    m.child_frame_id = child_frame_id
    set_vec(m.pose.pose.position, p_W)
    set_quat(m.pose.pose.orientation, q_W_B)
    set_vec(m.twist.twist.linear, quat_to_rot(q_W_B).T @ np.asarray(v_W, dtype=float))
    set_vec(m.twist.twist.angular, omega_B)
    return m


def transform_stamped(t: float, parent: str, child: str, p_P_C, q_P_C):
    """geometry_msgs/TransformStamped of frame `child` in `parent` (origin p_P_C, rotation
    q_P_C wxyz), the element of a tf2_msgs/TFMessage."""
    m = TransformStamped()
    m.header.stamp = sec_to_stamp(t)
    m.header.frame_id = parent
    m.child_frame_id = child
    set_vec(m.transform.translation, p_P_C)
    set_quat(m.transform.rotation, q_P_C)
    return m


def world_from_odom(m):
    """Odometry of `world_odom` -> (t, p_W, v_W, R_W_B, omega_B)."""
    R_W_B = quat_to_rot(quat(m.pose.pose.orientation))
    return (stamp_to_sec(m.header.stamp), vec(m.pose.pose.position),
            R_W_B @ vec(m.twist.twist.linear), R_W_B, vec(m.twist.twist.angular))


def platform_truth_msg(t: float, a_app_G, alpha_G, frame_id: str):
    """AccelStamped truth of the platform: linear = a_app_G, angular = alpha_G (in G)."""
    m = AccelStamped()
    m.header.stamp = sec_to_stamp(t)
    m.header.frame_id = frame_id
    set_vec(m.accel.linear, a_app_G)
    set_vec(m.accel.angular, alpha_G)
    return m


SCENE_NS = 'coni_tracker'
"""Namespace of the scene markers; ids: 0 the reference, 1 the UAV, 2 the UGV."""


def scene_markers(t: float, frame_id: str, p_ref_G, state: RelativeState | None):
    """The scene in G as a visualization_msgs/MarkerArray (RViz, Foxglove): the reference (a
    green sphere at p_ref_G), the UAV (a blue arrow along its body x at p_G_A with q_G_A,
    stamped with the state's time; deleted while no relative state is known) and the UGV (a
    nominal 1.2 x 0.8 x 0.4 m grey box at G's origin). Each message replaces the previous one
    (same namespace and ids)."""
    def marker(mid: int, kind: int, scale, rgba, p=(0.0, 0.0, 0.0), q=(1.0, 0.0, 0.0, 0.0),
               stamp: float = t):
        m = Marker()
        m.header.stamp = sec_to_stamp(stamp)
        m.header.frame_id = frame_id
        m.ns, m.id, m.type, m.action = SCENE_NS, mid, kind, Marker.ADD
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(c) for c in p)
        set_quat(m.pose.orientation, np.asarray(q, dtype=float))
        m.scale.x, m.scale.y, m.scale.z = scale
        m.color.r, m.color.g, m.color.b, m.color.a = rgba
        return m
    markers = [marker(0, Marker.SPHERE, (0.15, 0.15, 0.15), (0.1, 0.8, 0.1, 0.8), p_ref_G)]
    if state is None:
        gone = marker(1, Marker.ARROW, (0.5, 0.08, 0.08), (0.2, 0.4, 1.0, 1.0))
        gone.action = Marker.DELETE
        markers.append(gone)
    else:
        markers.append(marker(1, Marker.ARROW, (0.5, 0.08, 0.08), (0.2, 0.4, 1.0, 1.0),
                              state.p_G_A, state.q_G_A, stamp=state.t))
    markers.append(marker(2, Marker.CUBE, (1.2, 0.8, 0.4), (0.5, 0.5, 0.5, 0.6)))
    return MarkerArray(markers=markers)

