"""mavlink_bridge_node in-process against a scripted autopilot: topics, frames, services,
parameters."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip('rclpy')

import rclpy
import ros_support
from geometry_msgs.msg import TwistStamped
from mavlink_support import OFFBOARD, Autopilot, Sender, free_port, mavlink
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger

from coni_tracker.frames import (
    GRAVITY,
    attitude_flu_enu_to_frd_ned,
    quat_to_rot,
    rot_to_quat,
    rpy_to_rot,
)
from coni_tracker.nodes import interface
from coni_tracker.nodes.mavlink_bridge_node import MavlinkBridgeNode
from coni_tracker.nodes.params import StartupError
from coni_tracker.params import to_dict
from coni_tracker.px4.config import BridgeConfig

ROOT = Path(__file__).resolve().parents[1]
ros_support.isolate()


def make(ctx, **overrides):
    return MavlinkBridgeNode(context=ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])


def test_params_file_restates_the_defaults():
    data = yaml.safe_load((ROOT / 'config' / 'mavlink_bridge.yaml').read_text())
    assert data['/**/mavlink_bridge']['ros__parameters'] == to_dict(BridgeConfig())


@pytest.mark.parametrize('overrides, name', [
    ({'hover_throttle': 0.99}, 'hover_throttle'),
    ({'url': 'udpin:nonsense'}, 'url'),
    ({'signing_key_file': '/nonexistent/key'}, 'signing_key_file'),
    ({'watchdog_action': 'explode'}, 'watchdog_action'),
])
def test_bad_parameters_are_refused_naming_them(ctx, overrides, name):
    from rclpy.exceptions import ParameterException
    with pytest.raises((StartupError, ParameterException), match=name):
        make(ctx, **overrides).destroy_node()


def test_setpoints_out_state_in(ctx):
    port = free_port()
    node = make(ctx, url=f'udpin:127.0.0.1:{port}', hover_throttle=0.4)
    ap = Autopilot(port)
    io = rclpy.create_node('io', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(io)
    got = {'odom': [], 'mode': [], 'armed': []}
    io.create_subscription(Odometry, interface.MAVLINK_ODOM, got['odom'].append,
                           interface.SENSOR_SUB_QOS)
    io.create_subscription(String, interface.MAVLINK_MODE, got['mode'].append,
                           interface.LATCHED_QOS)
    io.create_subscription(Bool, interface.MAVLINK_ARMED, got['armed'].append,
                           interface.LATCHED_QOS)
    pub = io.create_publisher(TwistStamped, interface.SETPOINT, interface.COMMAND_QOS)
    arm = io.create_client(Trigger, f'{interface.MAVLINK_NS}/arm')
    try:
        ap.custom_mode, ap.armed = OFFBOARD, True
        ap.heartbeat()
        assert ros_support.spin_until(ex, lambda: node.bridge.link == 'up', 5.0)
        assert ros_support.spin_until(ex, lambda: pub.get_subscription_count() > 0, 5.0)
        # a setpoint in FLU, m/s^2 -> FRD, normalized
        msg = TwistStamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 250_000_000
        msg.twist.angular.x, msg.twist.angular.y, msg.twist.angular.z = 0.3, -0.2, 0.1
        msg.twist.linear.z = 1.25 * GRAVITY
        pub.publish(msg)
        sent = []
        assert ros_support.spin_until(
            ex, lambda: sent.extend(ap.read('SET_ATTITUDE_TARGET')) or sent, 5.0)
        m = sent[0]
        np.testing.assert_allclose([m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate],
                                   [0.3, 0.2, -0.1], atol=1e-6)
        assert m.thrust == pytest.approx(0.5) and m.time_boot_ms == 3250
        # the vehicle's state in NED/FRD -> Odometry in ENU/FLU
        R_ENU_FLU = rpy_to_rot(0.1, -0.05, 0.7)
        q = attitude_flu_enu_to_frd_ned(rot_to_quat(R_ENU_FLU))
        ap.conn.mav.attitude_quaternion_send(0, *q, 0.3, -0.2, 0.1)
        time.sleep(0.01)
        ap.conn.mav.local_position_ned_send(0, 1.0, 2.0, -3.0, 0.5, -0.5, 0.25)
        assert ros_support.spin_until(ex, lambda: got['odom'], 5.0)
        o = got['odom'][-1]
        assert (o.header.frame_id, o.child_frame_id) == ('world', 'uav')
        p = o.pose.pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], [2.0, 1.0, 3.0])
        oq = o.pose.pose.orientation
        np.testing.assert_allclose(quat_to_rot([oq.w, oq.x, oq.y, oq.z]), R_ENU_FLU,
                                   atol=1e-6)
        v_body = np.array([o.twist.twist.linear.x, o.twist.twist.linear.y,
                           o.twist.twist.linear.z])
        np.testing.assert_allclose(R_ENU_FLU @ v_body, [-0.5, 0.5, -0.25], atol=1e-6)
        w = o.twist.twist.angular
        np.testing.assert_allclose([w.x, w.y, w.z], [0.3, 0.2, -0.1], atol=1e-6)
        assert ros_support.spin_until(ex, lambda: got['mode'] and got['armed'], 5.0)
        assert got['mode'][-1].data == 'OFFBOARD' and got['armed'][-1].data is True
        # the link is locked onto the autopilot's address; another socket's datagrams count
        other = Sender(port)
        other.send(b'\xfd\xffjunk')
        _, _, values = node.diagnostics()
        assert values['autopilot address'] == f'127.0.0.1:{ap.conn.port.getsockname()[1]}'
        assert ros_support.spin_until(ex, lambda: node.bridge.stats.foreign_address == 1, 5.0)
        assert node.diagnostics()[2]['datagrams from other addresses'] == 1
        other.close()
        # a command service sends the COMMAND_LONG
        assert arm.wait_for_service(timeout_sec=5.0)
        future = arm.call_async(Trigger.Request())
        assert ros_support.spin_until(ex, future.done, 5.0)
        assert future.result().success
        cmds = []
        assert ros_support.spin_until(ex, lambda: cmds.extend(ap.read('COMMAND_LONG')) or cmds,
                                      5.0)
        assert cmds[0].command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        # the setpoints stopped: the watchdog trips and says so (info, warn and error lines
        # from the bridge all reach the node's logger)
        assert ros_support.spin_until(ex, lambda: node.bridge.watchdog == 'stopped', 5.0)
        node._log('error', 'test: an error line')
        node._log('info', 'test: an info line')
        # hover_throttle is settable at run time, validated
        assert node.set_parameters([Parameter('hover_throttle', value=0.6)])[0].successful
        assert node.bridge.throttle(GRAVITY) == pytest.approx(0.6)
        assert not node.set_parameters([Parameter('hover_throttle', value=1.5)])[0].successful
        assert not node.set_parameters([Parameter('url', value='udpin:x:1')])[0].successful
    finally:
        ex.shutdown()
        io.destroy_node()
        node.destroy_node()
        ap.close()


def test_the_bridge_is_a_lifecycle_node_configure_opens_the_link_activate_forwards(ctx):
    from lifecycle_msgs.msg import State, Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    port = free_port()
    node = make(ctx, url=f'udpin:127.0.0.1:{port}', autostart=False)
    ap = Autopilot(port)
    io = rclpy.create_node('io', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(io)
    get = io.create_client(GetState, f'/{node.get_name()}/get_state')
    change = io.create_client(ChangeState, f'/{node.get_name()}/change_state')
    pub = io.create_publisher(TwistStamped, interface.SETPOINT, interface.COMMAND_QOS)

    def call(client, request):
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(request)
        assert ros_support.spin_until(ex, future.done, 5.0)
        return future.result()

    def state() -> int:
        return call(get, GetState.Request()).current_state.id

    def transition(tid: int) -> bool:
        return call(change, ChangeState.Request(transition=Transition(id=tid))).success

    def forwarded_after_a_setpoint() -> int:
        msg = TwistStamped()
        msg.twist.linear.z = GRAVITY
        pub.publish(msg)
        sent = []
        ros_support.spin_until(ex, lambda: sent.extend(ap.read('SET_ATTITUDE_TARGET')) or sent,
                               1.0)
        return len(sent)

    try:
        assert state() == State.PRIMARY_STATE_UNCONFIGURED and node.bridge is None
        assert ros_support.spin_until(ex, lambda: pub.get_subscription_count() > 0, 5.0)
        assert forwarded_after_a_setpoint() == 0 and node.not_active >= 1
        assert node.diagnostics()[1].startswith('lifecycle unconfigured')
        assert transition(Transition.TRANSITION_CONFIGURE)
        assert state() == State.PRIMARY_STATE_INACTIVE
        ap.heartbeat()
        assert ros_support.spin_until(ex, lambda: node.bridge.link == 'up', 5.0)
        assert forwarded_after_a_setpoint() == 0          # inactive: the link only
        assert transition(Transition.TRANSITION_ACTIVATE)
        assert state() == State.PRIMARY_STATE_ACTIVE
        assert forwarded_after_a_setpoint() >= 1
        assert transition(Transition.TRANSITION_DEACTIVATE)
        ap.read()
        assert forwarded_after_a_setpoint() == 0
        assert transition(Transition.TRANSITION_CLEANUP)
        assert state() == State.PRIMARY_STATE_UNCONFIGURED and node.bridge is None
        assert transition(Transition.TRANSITION_CONFIGURE)   # the port was released
    finally:
        ex.shutdown()
        node.destroy_node()
        io.destroy_node()
        ap.close()


def test_a_bad_url_fails_configure_and_leaves_the_node_unconfigured(ctx):
    node = make(ctx, url='udpin:nonsense', autostart=False)
    try:
        from rclpy.lifecycle import TransitionCallbackReturn
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
        assert node.bridge is None and 'url' in node._configure_error
        assert node._state_machine.current_state[1] == 'unconfigured'
    finally:
        node.destroy_node()
