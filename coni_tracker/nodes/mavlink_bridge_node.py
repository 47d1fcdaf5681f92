"""mavlink_bridge_node: the controller's setpoints to PX4 over MAVLink 2, its state back to ROS.

Subscribes /uav/cmd/rate_thrust (geometry_msgs/TwistStamped: FLU body rates, mass-normalized
collective thrust [m/s^2] in twist.linear.z) and forwards each valid setpoint at once as a
SET_ATTITUDE_TARGET (`coni_tracker.px4.bridge`). Publishes:
  /uav/mavlink/odom    nav_msgs/Odometry: pose in the autopilot's local frame as ENU
                       (`world_frame`), twist in the body frame FLU (`body_frame`), at most one
                       per poll: the newest ODOMETRY (or LOCAL_POSITION_NED with the latest
                       ATTITUDE_QUATERNION), stamped with its sample time on the node clock
                       (the autopilot's stamp mapped by `AutopilotClock`)
  /uav/mavlink/mode    std_msgs/String, latched: PX4 mode ('OFFBOARD', 'AUTO.LOITER', ...)
  /uav/mavlink/armed   std_msgs/Bool, latched
  /uav/mavlink/engaged std_msgs/Bool, latched: the autopilot flies our setpoints (OFFBOARD and
                       armed); what mpc_node's `engagement: autopilot` waits for
  /uav/mavlink/landed  std_msgs/Bool, latched: the autopilot's land detector
                       (EXTENDED_SYS_STATE); not published before it reports
  /uav/mavlink/ground_truth  nav_msgs/Odometry as /uav/mavlink/odom, from a simulated
                       autopilot's ground truth (HIL_STATE_QUATERNION, e.g. PX4 SITL with SIH,
                       when `stream_rates` asks for it); stamped on arrival
  /diagnostics         link state, the autopilot's address (a UDP link locks onto it, see
                       `coni_tracker.px4.link`), message and dropped-datagram counts,
                       forwarded / invalid setpoints, latency
Services (std_srvs/Trigger; success = the command was sent, the log shows its ACK):
  /uav/mavlink/{offboard,arm,disarm,land,hold}
Parameters: one per field of `coni_tracker.px4.config.BridgeConfig` (config/mavlink_bridge.yaml
restates the defaults), read at start-up; `hover_throttle` can also be set at run time.

A managed (lifecycle) node, as ROS drivers are: configure opens the MAVLink link (and starts
reading it: state, odometry, services), activate forwards the setpoints, deactivate stops
forwarding them (the autopilot then sees its offboard stream end: its own loss failsafe,
COM_OF_LOSS_T on PX4), cleanup and shutdown close the link. With `autostart` (the default)
it configures and activates itself at start (a bad parameter: exit 2); `autostart: false`
waits in `unconfigured` for `ros2 lifecycle set /mavlink_bridge configure`, then `activate`.
"""
from __future__ import annotations

import sys
import time

import numpy as np
from geometry_msgs.msg import QuaternionStamped, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger

from coni_tracker.frames import attitude_frd_ned_to_flu_enu, frd_to_flu, ned_to_enu, quat_to_rot
from coni_tracker.nodes import interface
from coni_tracker.nodes.base import DiagnosedNode
from coni_tracker.nodes.conversions import stamp_ns, stamp_to_sec, world_odom
from coni_tracker.nodes.diagnostics import ERROR, OK, WARN
from coni_tracker.nodes.params import StartupError, declare, declare_config
from coni_tracker.nodes.process import run
from coni_tracker.params import ConfigError, replace
from coni_tracker.px4.bridge import Px4Bridge
from coni_tracker.px4.config import BridgeConfig
from coni_tracker.px4.mav import load_signing_key
from coni_tracker.px4.thrust import ThrustModel

POLL_PERIOD = 0.005
"""Wall-clock period of reading the link and running the bridge's periodic logic [s]: it adds
up to this much to the age of the odometry."""
RUNTIME_SETTABLE = ('hover_throttle',)
COMMANDS = ('offboard', 'arm', 'disarm', 'land', 'hold')


class MavlinkBridgeNode(DiagnosedNode, LifecycleNode):
    NODE_NAME = 'mavlink_bridge'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.cfg = declare_config(self, BridgeConfig, settable=RUNTIME_SETTABLE)
        self.world_frame = declare(self, 'world_frame', interface.WORLD_FRAME,
                                   'frame id of the autopilot\'s local frame (as ENU)',
                                   read_only=True)
        self.body_frame = declare(self, 'body_frame', interface.UAV_FRAME,
                                  'frame id of the UAV body (FLU)', read_only=True)
        autostart = declare(self, 'autostart', True, 'configure (open the link) and activate '
                            '(forward setpoints) at start; false: wait for the lifecycle '
                            'transitions', read_only=True)
        self.bridge: Px4Bridge | None = None       # configured: the open link
        self.forwarding = False                    # active
        self.timer = None
        self._configure_error = ''
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)

        self.pub_odom = self.create_publisher(Odometry, interface.MAVLINK_ODOM,
                                              interface.SENSOR_PUB_QOS)
        self.pub_mode = self.create_publisher(String, interface.MAVLINK_MODE,
                                              interface.LATCHED_QOS)
        self.pub_armed = self.create_publisher(Bool, interface.MAVLINK_ARMED,
                                               interface.LATCHED_QOS)
        self.pub_engaged = self.create_publisher(Bool, interface.MAVLINK_ENGAGED,
                                                 interface.LATCHED_QOS)
        self.pub_landed = self.create_publisher(Bool, interface.MAVLINK_LANDED,
                                                interface.LATCHED_QOS)
        self.pub_truth = self.create_publisher(Odometry, interface.MAVLINK_TRUTH,
                                               interface.SENSOR_PUB_QOS)
        self._truth_count = 0
        self.sub = self.create_decoded_subscription(
            TwistStamped, interface.SETPOINT, self._on_setpoint,
            interface.own(interface.COMMAND_QOS), qos_overriding_options=interface.OVERRIDABLE)
        self._attitude: tuple[int, object] | None = None    # (stamp ns, quaternion) latest
        self.attitude_unpaired = 0
        self.not_active = 0                 # setpoints received while not active
        if self.cfg.setpoint_mode == 'attitude':
            self.create_decoded_subscription(QuaternionStamped, interface.ATTITUDE_TARGET,
                                             self._on_attitude_target, interface.COMMAND_QOS)
        self.command_services = [self.create_service(Trigger, f'{interface.MAVLINK_NS}/{name}',
                                             self._service(name)) for name in COMMANDS]
        self._published_state = None
        self._odom_count = 0
        if autostart:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise StartupError(self._configure_error)
            self.trigger_activate()

    # -- lifecycle ---------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Open the link (a bad url or signing key: FAILURE, the reason logged)."""
        key = None
        if self.cfg.signing_key_file:
            try:
                key = load_signing_key(self.cfg.signing_key_file,
                                       passphrase=self.cfg.signing_passphrase)
            except ValueError as exc:
                return self._configure_failed(f'parameter signing_key_file: {exc}')
        try:
            self.bridge = Px4Bridge(self.cfg, log=self._log, signing_key=key)
        except ValueError as exc:
            return self._configure_failed(f'parameter url: {exc}')
        self._published_state = None
        self._odom_count = self._truth_count = 0
        self.timer = self.create_timer(POLL_PERIOD, self._on_poll, clock=self._steady)
        self.get_logger().info(f'MAVLink bridge on {self.cfg.url} -> system '
                               f'{self.cfg.target_system}, signing '
                               f'{"on" if key else "off"}, auto_offboard '
                               f'{self.cfg.auto_offboard}, auto_arm {self.cfg.auto_arm}')
        return TransitionCallbackReturn.SUCCESS

    def _configure_failed(self, why: str) -> TransitionCallbackReturn:
        self._configure_error = why
        self.get_logger().error(f'configure failed: {why}')
        return TransitionCallbackReturn.FAILURE

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.forwarding = True
        self.get_logger().info('active: forwarding setpoints')
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.forwarding = False
        self.get_logger().info('inactive: setpoints are not forwarded')
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.forwarding = False
        self._close()
        return TransitionCallbackReturn.SUCCESS

    def _close(self) -> None:
        if self.timer is not None:
            self.destroy_timer(self.timer)
            self.timer = None
        if self.bridge is not None:
            self.bridge.close()
            self.bridge = None

    def _wall(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    def _log(self, level: str, text: str) -> None:
        # one call site per severity: rclpy refuses to change a call site's severity
        log = self.get_logger()
        if level == 'info':
            log.info(text)
        elif level == 'warn':
            log.warning(text)
        else:
            log.error(text)

    # -- parameters --------------------------------------------------------------------------
    def _validate(self, params) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in RUNTIME_SETTABLE}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            replace(self.cfg, **changes)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply(self, params) -> None:
        changes = {p.name: p.value for p in params if p.name in RUNTIME_SETTABLE}
        if changes:
            self.cfg = replace(self.cfg, **changes)
            if self.bridge is None:                 # configure builds it from self.cfg
                return
            c = self.cfg
            self.bridge.thrust_model = ThrustModel(c.hover_throttle, c.throttle_min,
                                                   c.throttle_max)
            self._log('info', f'thrust model: {self.bridge.thrust_model.describe()}')

    def _service(self, name: str):
        def handle(_request, response):
            if self.bridge is None:
                response.success, response.message = False, 'not configured (lifecycle)'
                return response
            why = self.bridge.command(self._wall(), name)
            response.success = not why
            response.message = why or f'{name} sent'
            return response
        return handle

    # -- data flow ---------------------------------------------------------------------------
    def _on_attitude_target(self, msg: QuaternionStamped) -> None:
        self._attitude = (stamp_ns(msg.header.stamp), msg.quaternion)

    def _on_setpoint(self, msg: TwistStamped) -> None:
        if not self.forwarding or self.bridge is None:
            self.not_active += 1
            return
        t_in = time.perf_counter()
        w = msg.twist.angular
        R_A_Ad = None
        if self._attitude is not None:       # attitude mode: the target of the same stamp
            stamp, q = self._attitude
            if stamp == stamp_ns(msg.header.stamp):
                R_A_Ad = self._target_rotation(q)
            else:
                self.attitude_unpaired += 1
        self.bridge.forward(self.now(), stamp_to_sec(msg.header.stamp), msg.twist.linear.z,
                            (w.x, w.y, w.z), received=t_in, R_A_Ad=R_A_Ad)

    def _target_rotation(self, q):
        """The rotation of a target quaternion, None (counted by the bridge) if it is not a
        finite unit quaternion."""
        a = np.array([q.w, q.x, q.y, q.z], dtype=float)
        n = float(np.linalg.norm(a))
        if not (np.isfinite(n) and abs(n - 1.0) < 1e-3):
            self.bridge.stats.invalid_attitude += 1
            return None
        return quat_to_rot(a / n)

    def _on_poll(self) -> None:
        b = self.bridge
        b.spin_once(self.now(), self._wall())
        v = b.vehicle
        state = (v.mode, v.armed, b.link, b.engaged, v.landed)
        if state != self._published_state:
            self._published_state = state
            self.pub_mode.publish(String(data=v.mode))
            self.pub_armed.publish(Bool(data=v.armed))
            self.pub_engaged.publish(Bool(data=b.engaged))
            if v.landed is not None:
                self.pub_landed.publish(Bool(data=v.landed))
        if v.positions != self._odom_count and v.q_NED_FRD is not None:
            self._odom_count = v.positions          # one Odometry per position sample
            self.pub_odom.publish(self._odometry(v.position_t, v))
        tr = b.truth
        if tr.samples != self._truth_count:
            self._truth_count = tr.samples
            self.pub_truth.publish(self._odometry(tr.t, tr))

    def _odometry(self, t: float, state) -> Odometry:
        """Odometry (ENU pose in `world_frame`, FLU twist) of a NED/FRD state."""
        return world_odom(t, ned_to_enu(state.p_NED), ned_to_enu(state.v_NED),
                          attitude_frd_ned_to_flu_enu(state.q_NED_FRD),
                          frd_to_flu(state.rates_FRD), self.world_frame, self.body_frame)

    # -- diagnostics -------------------------------------------------------------------------
    def diagnostics(self):
        lifecycle = self._state_machine.current_state[1]
        if self.bridge is None:
            return WARN, f'lifecycle {lifecycle}: no link', {
                'lifecycle state': lifecycle, 'url': self.cfg.url,
                'setpoints while not active': self.not_active}
        b, s, v = self.bridge, self.bridge.stats, self.bridge.vehicle
        lat = np.asarray(b.take_latencies() or [0.0])
        values = {
            'lifecycle state': lifecycle, 'setpoints while not active': self.not_active,
            'url': self.cfg.url, 'link': b.link, 'autopilot address': b.autopilot_address,
            'autopilot mode': v.mode, 'armed': v.armed,
            'engage': b.engage, 'watchdog': b.watchdog, 'signing': b.signing,
            'hover throttle': b.thrust_model.hover_throttle,
            'autopilot MPC_THR_HOVER': b.hover_from_autopilot if b.hover_from_autopilot
            is not None else 'unknown',
            'setpoints in': s.setpoints_in, 'forwarded': s.forwarded, 'invalid': s.invalid,
            'not forwarded (no link)': s.not_forwarded, 'throttle clipped': s.throttle_clipped,
            'setpoint mode': self.cfg.setpoint_mode, 'sent as attitude targets':
            s.attitude_targets, 'invalid attitude targets': s.invalid_attitude,
            'setpoints without an attitude target': self.attitude_unpaired,
            'descend setpoints': s.descend_sent, 'watchdog trips': s.watchdog_trips,
            'messages in': s.messages_in, 'foreign system messages': s.foreign,
            'bad messages': s.bad_messages,
            'datagrams from other addresses': s.foreign_address, 'send errors': s.send_errors,
            'link losses': s.link_losses,
            'commands sent': s.commands_sent, 'commands refused': s.commands_refused,
            'engaged': b.engaged, 'landed': v.landed if v.landed is not None else 'unknown',
            'odometry source': 'ODOMETRY' if v.odometry else 'LOCAL_POSITION_NED',
            'ground truth samples': b.truth.samples,
            'stream requests': s.stream_requests,
            **{f'{k} Hz': round(r, 1) for k, r in b.stream_rates.items()},
            'autopilot clock offset s': b.clock.offset if b.clock.offset is not None
            else 'unknown',
            'forward latency ms median': float(np.median(lat)),
            'forward latency ms p99': float(np.percentile(lat, 99)),
            'forward latency ms max': float(np.max(lat)),
        }
        if b.link != 'up':
            return WARN, f'autopilot link {b.link}', values
        if not self.forwarding:
            return WARN, f'lifecycle {lifecycle}: setpoints not forwarded', values
        if b.engage == 'failed':
            return ERROR, 'automatic engagement failed', values
        if b.watchdog in ('stopped', 'descend'):
            return WARN, f'setpoint watchdog: {b.watchdog}', values
        return OK, f'{v.mode}, {"armed" if v.armed else "disarmed"}', values

    def destroy_node(self):
        self._close()
        return super().destroy_node()


def main(args=None) -> int:
    return run(MavlinkBridgeNode, args)


if __name__ == '__main__':
    sys.exit(main())
