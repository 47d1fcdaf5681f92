"""A live view of a flight in Foxglove: a Foxglove WebSocket server fed from the ROS graph.

`LiveView(port, p_ref_G, namespace='')` is an rclpy node that serves, on ws://127.0.0.1:PORT
(the Foxglove SDK's WebSocket server, subprotocol foxglove.sdk.v1; in Foxglove: Open
connection -> Foxglove WebSocket), the UAV whose stack runs under /`namespace` (the ROS topics
below then read under it, the UGV's stay global):

  /tf                  foxglove.FrameTransforms: world -> ugv and world -> uav (the simulator's
                       truth, /sim/ugv/odom and /sim/uav/odom)
  /uav/pose            foxglove.PoseInFrame: the UAV relative to G (/uav/relative/odom), frame ugv
  /uav/reference       foxglove.PoseInFrame: the reference point in G (the scenario's, then
                       /uav/reference)
  /uav/prediction      foxglove.PosesInFrame: the MPC's predicted positions (/uav/mpc/prediction)
  /uav/tracking        JSON: t, the tracking error |p - p_ref| and its components [m]
  /uav/setpoint        JSON: t, collective thrust [m/s^2], FLU body rates [rad/s]

Its callbacks only convert and hand the message to the server, which sends it to the
connected clients; the messages carry their ROS stamps, the log time is the wall time.
"""
from __future__ import annotations

import foxglove
import numpy as np
from foxglove.channels import FrameTransformsChannel, PoseInFrameChannel, PosesInFrameChannel
from foxglove.messages import (
    FrameTransform,
    FrameTransforms,
    Pose,
    PoseInFrame,
    PosesInFrame,
    Quaternion,
    Timestamp,
    Vector3,
)
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node

from coni_tracker.nodes import interface
from coni_tracker.nodes.conversions import quat, reference_from_pose, stamp_to_sec, vec

TF_TOPIC = '/tf'


def _timestamp(stamp):
    return Timestamp(sec=int(stamp.sec), nsec=int(stamp.nanosec))


def _pose(p, q_wxyz):
    return Pose(position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                orientation=Quaternion(x=float(q_wxyz[1]), y=float(q_wxyz[2]),
                                       z=float(q_wxyz[3]), w=float(q_wxyz[0])))


class LiveView(Node):
    """The Foxglove server and the subscriptions that feed it (see the module docstring)."""

    def __init__(self, port: int, p_ref_G, *, host: str = '127.0.0.1', namespace: str = '',
                 **kwargs):
        super().__init__('live_view', **kwargs)
        ns = f'/{namespace}' if namespace else '/'     # the UAV stack's (fleet: one UAV's)
        self.server = foxglove.start_server(name='coni_tracker', host=host, port=port)
        self.port = self.server.port
        self.ch_tf = FrameTransformsChannel(TF_TOPIC)
        self.ch_pose = PoseInFrameChannel('/uav/pose')
        self.ch_ref = PoseInFrameChannel('/uav/reference')
        self.ch_pred = PosesInFrameChannel('/uav/prediction')
        self.ch_track = foxglove.Channel('/uav/tracking', message_encoding='json')
        self.ch_setpoint = foxglove.Channel('/uav/setpoint', message_encoding='json')
        self.p_ref_G = np.asarray(p_ref_G, dtype=float)
        sensor, command = interface.SENSOR_SUB_QOS, interface.COMMAND_QOS
        for topic in (interface.SIM_UGV_ODOM, interface.SIM_UAV_ODOM):
            self.create_subscription(Odometry, interface.absolute(topic, ns), self._on_world,
                                     command)
        self.create_subscription(Odometry, interface.absolute(interface.RELATIVE_ODOM, ns),
                                 self._on_relative, sensor)
        self.create_subscription(PoseStamped, interface.absolute(interface.REFERENCE, ns),
                                 self._on_reference, command)
        self.create_subscription(Path, interface.absolute(interface.MPC_PREDICTION, ns),
                                 self._on_prediction, command)
        self.create_subscription(TwistStamped, interface.absolute(interface.SETPOINT, ns),
                                 self._on_setpoint, command)

    def _on_world(self, m: Odometry) -> None:
        p, q = m.pose.pose.position, m.pose.pose.orientation
        self.ch_tf.log(FrameTransforms(transforms=[FrameTransform(
            timestamp=_timestamp(m.header.stamp), parent_frame_id=m.header.frame_id,
            child_frame_id=m.child_frame_id, translation=Vector3(x=p.x, y=p.y, z=p.z),
            rotation=Quaternion(x=q.x, y=q.y, z=q.z, w=q.w))]))

    def _on_relative(self, m: Odometry) -> None:
        p = vec(m.pose.pose.position)
        ts = _timestamp(m.header.stamp)
        self.ch_pose.log(PoseInFrame(timestamp=ts, frame_id=m.header.frame_id,
                                     pose=_pose(p, quat(m.pose.pose.orientation))))
        self.ch_ref.log(PoseInFrame(timestamp=ts, frame_id=m.header.frame_id,
                                    pose=_pose(self.p_ref_G, (1.0, 0.0, 0.0, 0.0))))
        e = p - self.p_ref_G
        self.ch_track.log({'t': stamp_to_sec(m.header.stamp), 'error': float(np.linalg.norm(e)),
                           'ex': float(e[0]), 'ey': float(e[1]), 'ez': float(e[2])})

    def _on_reference(self, m: PoseStamped) -> None:
        p, _ = reference_from_pose(m)
        if p.shape == (3,) and np.all(np.isfinite(p)):
            self.p_ref_G = p

    def _on_prediction(self, m: Path) -> None:
        poses = [_pose(vec(s.pose.position), (1.0, 0.0, 0.0, 0.0)) for s in m.poses]
        self.ch_pred.log(PosesInFrame(timestamp=_timestamp(m.header.stamp),
                                      frame_id=m.header.frame_id, poses=poses))

    def _on_setpoint(self, m: TwistStamped) -> None:
        w = m.twist.angular
        self.ch_setpoint.log({'t': stamp_to_sec(m.header.stamp), 'thrust': m.twist.linear.z,
                              'roll_rate': w.x, 'pitch_rate': w.y, 'yaw_rate': w.z})

    def destroy_node(self):
        self.server.stop()
        return super().destroy_node()


__all__ = ['LiveView']
