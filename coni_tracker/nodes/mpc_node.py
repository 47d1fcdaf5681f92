"""mpc_node: the CGS-MPC controller at 1 / mpc.dt, publishing /uav/cmd/rate_thrust.

Subscribes /uav/relative/odom (nav_msgs/Odometry in `ugv`), the platform preview
/ugv/platform/preview/{twist,accel} + /ugv/platform/confidence and /uav/reference
(geometry_msgs/PoseStamped in `ugv`; default: the `reference_*` parameters). Publishes the
setpoint (geometry_msgs/TwistStamped, frame `uav`: twist.angular = FLU body rates [rad/s],
twist.linear.z = collective mass-normalized thrust [m/s^2], x = y = 0), the per-step
telemetry (/uav/mpc/telemetry, sensor_msgs/JointState of `topics.TELEMETRY_FIELDS`) and the
effective config (/uav/mpc/config, latched YAML).

Control ticks are the multiples t_k = k dt of the node clock: under use_sim_time the period
each /clock message falls in; on the system clock, each firing of the wall timer is the tick
after the previous one, t_k = t_{k-1} + dt, unless it comes TIMER_SLACK periods late or more
(then the tick is the multiple of dt at or before the firing, and the ticks in between are
missed): a firing the machine delays by a few ms is that tick, taken late, not a missed one.
Each firing re-arms the timer for the next multiple of dt, so the firings stay on the grid.
The UKF node publishes its preview for the IMU sample of each k dt (`ukf.closes_tick`), so the
two agree on the ticks whatever the phase of the timer. A due tick is stepped as soon as its inputs
have arrived (the relative state at t_k and the platform preview from the IMU sample at t_k,
judged from each stream's period) or when the wait budget runs out (`input_wait` of wall time;
`lockstep_timeout` in lockstep mode, where the simulator waits for the setpoint). A stream that
is stale is not waited for: the controller then runs on what it has (static-gravity model or
hold setpoint, `CgsMpcController.step`), and says so.

Engagement (`engagement`): `none` flies the MPC from the first tick (a simulator that flies
every setpoint); `autopilot` waits for the autopilot to fly the setpoints
(/uav/mavlink/engaged, /uav/mavlink/landed from mavlink_bridge_node, std_msgs/Bool latched)
and takes off or takes over through `coni_tracker.engagement.FlightSupervisor`: idle setpoints
before, spool-up on the ground, approach, track.

One node, one module: its interface (declared in `__init__`), the tick's state machine
(the grid, waiting for a tick's inputs, restarts on a new time base) and its telemetry and
diagnostics share the same state and read best together; the controller itself is the core's.
"""
from __future__ import annotations

import math
import sys
import time
from collections import Counter

import numpy as np
import yaml
from geometry_msgs.msg import (
    AccelWithCovarianceStamped,
    PoseStamped,
    QuaternionStamped,
    TwistStamped,
    TwistWithCovarianceStamped,
)
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, String
from visualization_msgs.msg import MarkerArray

from coni_tracker.controller import CgsMpcController
from coni_tracker.engagement import FlightSupervisor
from coni_tracker.frames import GRAVITY, rot_to_quat
from coni_tracker.nodes import interface
from coni_tracker.nodes.base import DiagnosedNode
from coni_tracker.nodes.conversions import (
    estimate_from_msgs,
    estimate_is_valid,
    finite,
    reference_from_pose,
    relative_state_from_odom,
    scene_markers,
    sec_to_stamp,
    set_quat,
    setpoint_to_msg,
    stamp_ns,
    stamp_to_sec,
)
from coni_tracker.nodes.diagnostics import OK, WARN
from coni_tracker.nodes.monitors import HalfPairs, InputMonitor
from coni_tracker.nodes.params import ConfigParameters, StartupError, declare
from coni_tracker.nodes.process import run
from coni_tracker.params import to_dict
from coni_tracker.stamps import REBASED, REFUSED, StampOrder
from coni_tracker.types import PlatformEstimate

_EPS = 1e-6
_RATE_KEYS, _U_KEYS, _D_KEYS = ('rates_p', 'rates_q', 'rates_r'), ('u_G_x', 'u_G_y', 'u_G_z'), \
    ('d_G_x', 'd_G_y', 'd_G_z')
_Q_POS_KEYS, _R_KEYS = ('q_pos_x', 'q_pos_y', 'q_pos_z'), ('r_x', 'r_y', 'r_z')
"""Keys of the per-step telemetry's vector values."""
ENGAGEMENTS = ('none', 'autopilot')
TIMER_SLACK = 0.9
"""A wall-timer firing up to this many periods late is still the next tick (see above)."""
MIN_TIMER_DELAY = 1e-4
"""Shortest re-arm of the tick timer [s] (a tick already due fires at once)."""


class MpcNode(DiagnosedNode):
    NODE_NAME = 'mpc'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.params = ConfigParameters(
            self, ('variant', 'ukf', 'scheduling', 'vehicle', 'mpc', 'relative_filter', 'takeoff'),
            on_change=self._reconfigure)
        self.p_ref = np.array(declare(self, 'reference_position', [0.0, 0.0, 1.5],
                                      'default reference p_G_A (hover point in G) until a '
                                      '/uav/reference arrives', unit='m'), dtype=float)
        self.yaw_ref = declare(self, 'reference_yaw', 0.0, 'default reference yaw in G',
                               lo=-math.pi, hi=math.pi, unit='rad')
        self.frame_id = declare(self, 'frame_id', interface.UGV_FRAME,
                                'frame the relative state and reference must be in (G)',
                                read_only=True)
        self.body_frame_id = declare(self, 'body_frame_id', interface.UAV_FRAME,
                                     'frame_id of the setpoint (UAV body, FLU)', read_only=True)
        self.lockstep = declare(self, 'lockstep', False,
                                'wait for each tick\'s inputs up to lockstep_timeout (for a '
                                'simulator that waits for the setpoint)', read_only=True)
        self.input_wait = declare(self, 'input_wait', 0.004,
                                  'longest wait for a tick\'s inputs (wall time)',
                                  lo=0.0, hi=0.1, unit='s')
        self.lockstep_timeout = declare(self, 'lockstep_timeout', 1.0,
                                        'longest wait for a tick\'s inputs in lockstep mode '
                                        '(wall time)', lo=0.01, hi=60.0, unit='s')
        self.publish_telemetry = declare(self, 'publish_telemetry', True,
                                         'publish the per-step telemetry on '
                                         '/uav/mpc/telemetry')
        self.prediction_period = declare(
            self, 'prediction_period', 0.1, 'period of the MPC\'s predicted path on '
            '/uav/mpc/prediction (nav_msgs/Path) and of the scene on /uav/mpc/markers '
            '(visualization_msgs/MarkerArray), both in the UGV frame for RViz or Foxglove and '
            'published only while subscribed; 0: never', lo=0.0, hi=10.0, unit='s')
        self.publish_attitude = declare(
            self, 'publish_attitude', False, 'publish each MPC step\'s attitude target on '
            '/uav/cmd/attitude (before the setpoint, same stamp; for an attitude-target '
            'autopilot interface: mavlink_bridge_node setpoint_mode attitude)', read_only=True)
        self.body_rates_topic = declare(
            self, 'body_rates_topic', '', 'nav_msgs/Odometry of the UAV whose twist.angular is '
            'its measured body rate (FLU), e.g. /uav/mavlink/odom: the online actuation-delay '
            'estimate (controller.mpc.latency_estimate) fits it; empty: none', read_only=True)
        self.engagement = declare(self, 'engagement', 'none',
                                  'none: fly the MPC from the first tick (every setpoint is '
                                  'flown); autopilot: idle until /uav/mavlink/engaged, then '
                                  'take off or take over (coni_tracker.engagement)',
                                  choices=ENGAGEMENTS, read_only=True)
        if not (self.p_ref.shape == (3,) and finite(self.p_ref)):
            raise StartupError('parameter reference_position: expected 3 finite values')
        self.add_on_set_parameters_callback(self._check_reference)
        self.add_post_set_parameters_callback(self._on_node_params)
        self.use_sim_time = bool(self.get_parameter('use_sim_time').value)

        self.rel_in = InputMonitor('relative state', 0.1)
        self.plat_in = InputMonitor('platform', 0.2)
        self._autopilot = (False, None)             # (engaged, landed) as last reported
        self._build(self.params.cfg)
        self.confidence = 1.0
        self.platform_halves = HalfPairs()     # preview twist + accel of one estimate
        self.ref_accepted = self.ref_dropped = self.wrong_frame = 0
        self.restarts = 0
        self.plat_order = StampOrder()      # the platform estimates' time order
        self.steps = 0
        self.wait_timeouts = self.late = self.missed = 0
        self._pending: int | None = None            # tick index waiting for its inputs
        self._pending_wall = 0.0
        self._last_k: int | None = None             # index of the last tick stepped
        self._win = _new_window()
        self._setpoint_msg = None                   # reused for publishing
        self._phase = self.supervisor.phase

        self.pub_setpoint = self.create_publisher(TwistStamped, interface.SETPOINT,
                                                  interface.own(interface.COMMAND_QOS),
                                                  qos_overriding_options=interface.OVERRIDABLE)
        self.pub_attitude = (self.create_publisher(QuaternionStamped, interface.ATTITUDE_TARGET,
                                                   interface.COMMAND_QOS)
                             if self.publish_attitude else None)
        self._attitude_msg = QuaternionStamped()
        self._attitude_msg.header.frame_id = self.body_frame_id
        self._telemetry = JointState(name=list(interface.TELEMETRY_FIELDS))
        self._telemetry.header.frame_id = self.frame_id
        self._telemetry_index = {k: i for i, k in enumerate(interface.TELEMETRY_FIELDS)}
        self.pub_prediction = self.create_publisher(Path, interface.MPC_PREDICTION,
                                                    interface.COMMAND_QOS)
        self.pub_markers = self.create_publisher(MarkerArray, interface.MPC_MARKERS,
                                                 interface.COMMAND_QOS)
        self._relative = None                       # the newest accepted relative state
        self._next_prediction = -math.inf
        self.pub_telemetry = self.create_publisher(JointState, interface.MPC_TELEMETRY,
                                                   interface.COMMAND_QOS)
        self.pub_config = self.create_publisher(String, interface.MPC_CONFIG,
                                                interface.LATCHED_QOS)
        self.create_decoded_subscription(Odometry, interface.RELATIVE_ODOM, self._on_relative,
                                         interface.own(interface.SENSOR_SUB_QOS),
                                         qos_overriding_options=interface.OVERRIDABLE)
        if not self.link_in('preview', self._on_estimate):
            self.create_decoded_subscription(TwistWithCovarianceStamped, interface.PREVIEW_TWIST,
                                             self._on_preview_twist, interface.SENSOR_SUB_QOS)
            self.create_decoded_subscription(AccelWithCovarianceStamped, interface.PREVIEW_ACCEL,
                                             self._on_preview_accel, interface.SENSOR_SUB_QOS)
            self.create_decoded_subscription(Float64, interface.CONFIDENCE, self._on_confidence,
                                             interface.SENSOR_SUB_QOS)
        self.create_subscription(PoseStamped, interface.REFERENCE, self._on_reference,
                                 interface.COMMAND_QOS)
        if self.body_rates_topic:
            self.create_decoded_subscription(Odometry, self.body_rates_topic, self._on_body_rates,
                                             interface.SENSOR_SUB_QOS)
        if self.engagement == 'autopilot':
            self.create_subscription(Bool, interface.MAVLINK_ENGAGED, self._on_engaged,
                                     interface.LATCHED_QOS)
            self.create_subscription(Bool, interface.MAVLINK_LANDED, self._on_landed,
                                     interface.LATCHED_QOS)
        self._wait_timer = self.create_timer(self._budget(), self._on_wait_expired,
                                             clock=self._steady, autostart=False)
        self._tick_timer = None
        if self.use_sim_time:
            self.create_subscription(Clock, interface.CLOCK, self._on_clock,   # checked times
                                     interface.CLOCK_SUB_QOS)
        else:
            self._tick_timer = self.create_timer(self.cfg.mpc.dt, self._on_timer)
        self._publish_config()

    # -- configuration ------------------------------------------------------------------
    def _build(self, cfg) -> None:
        self.cfg = cfg
        self.controller = CgsMpcController(cfg, self.p_ref, self.yaw_ref)
        self.supervisor = FlightSupervisor(self.controller, self.engagement == 'autopilot')
        if self._autopilot[0]:
            self.supervisor.set_autopilot(*self._autopilot)
        self.rel_in.timeout = cfg.mpc.state_timeout
        self.plat_in.timeout = cfg.mpc.platform_timeout
        # the preview's stamp lies N_LA dt ahead of its IMU sample
        self.plat_in.lead = cfg.ukf.preview_steps * cfg.mpc.dt if cfg.use_ukf else 0.0

    def _reconfigure(self, cfg) -> None:
        dt_changed = cfg.mpc.dt != self.cfg.mpc.dt
        self.get_logger().info('controller settings changed: controller rebuilt')
        self._build(cfg)
        if dt_changed and self._tick_timer is not None:
            self.destroy_timer(self._tick_timer)
            self._tick_timer = self.create_timer(cfg.mpc.dt, self._on_timer)
        self._publish_config()

    @staticmethod
    def _check_reference(params) -> SetParametersResult:
        for p in params:
            if p.name == 'reference_position':
                v = np.asarray(p.value, dtype=float)
                if v.shape != (3,) or not finite(v):
                    return SetParametersResult(successful=False,
                                               reason='reference_position: expected 3 '
                                                      'finite values [m]')
        return SetParametersResult(successful=True)

    def _on_node_params(self, params) -> None:
        for p in params:
            if p.name == 'reference_position':
                self.p_ref = np.asarray(p.value, dtype=float)
                self.supervisor.set_reference(self.p_ref, self.yaw_ref)
            elif p.name == 'reference_yaw':
                self.yaw_ref = float(p.value)
                self.supervisor.set_reference(self.p_ref, self.yaw_ref)
            elif p.name == 'input_wait':
                self.input_wait = float(p.value)
            elif p.name == 'lockstep_timeout':
                self.lockstep_timeout = float(p.value)
            elif p.name == 'publish_telemetry':
                self.publish_telemetry = bool(p.value)
            elif p.name == 'prediction_period':
                self.prediction_period = float(p.value)

    def _publish_config(self) -> None:
        doc = {'controller': to_dict(self.cfg), 'config_file': self.params.config_file,
               'reference': {'position': self.p_ref.tolist(), 'yaw': self.yaw_ref}}
        self.pub_config.publish(String(data=yaml.safe_dump(doc, sort_keys=False)))

    def _budget(self) -> float:
        return self.lockstep_timeout if self.lockstep else max(self.input_wait, 1e-4)

    # -- inputs ---------------------------------------------------------------------------
    def _on_relative(self, msg: Odometry) -> None:
        if msg.header.frame_id != self.frame_id:
            self.wrong_frame += 1
            self.rel_in.drop()
            self.get_logger().warning(f'relative state in frame {msg.header.frame_id!r}, '
                                      f'expected {self.frame_id!r}: dropped',
                                      throttle_duration_sec=5.0)
            return
        rs = relative_state_from_odom(msg)
        rebased = self.controller.state_order.rebased
        accepted = self.controller.set_relative_state(rs)
        if self.controller.state_order.rebased > rebased:   # its time went back for good
            self._restart('relative-state time went back for good')
            accepted = self.controller.set_relative_state(rs)
        if accepted:
            self._relative = rs
            self.rel_in.accept(rs.t, self.now())
        else:
            self.rel_in.drop()
            self.get_logger().warning('dropped a non-finite or out-of-order relative state',
                                      throttle_duration_sec=5.0)
        self._try_step()

    def _on_confidence(self, msg: Float64) -> None:
        if math.isfinite(msg.data) and 0.0 <= msg.data <= 1.0:
            self.confidence = float(msg.data)

    def _on_preview_twist(self, msg) -> None:
        self._platform_half(stamp_ns(msg.header.stamp), 0, msg)

    def _on_preview_accel(self, msg) -> None:
        self._platform_half(stamp_ns(msg.header.stamp), 1, msg)

    def _platform_half(self, key: int, index: int, msg) -> None:
        pair = self.platform_halves.add(key, index, msg)
        if pair is not None:
            self._on_estimate(estimate_from_msgs(*pair, self.confidence))

    def _on_estimate(self, est: PlatformEstimate) -> None:
        order = self.plat_order.accept(est.t) if estimate_is_valid(est) else REFUSED
        if order == REBASED:
            self._restart('platform-estimate time went back for good')
        elif order == REFUSED:
            self.plat_in.drop()
            self.get_logger().warning('dropped a non-finite or out-of-order platform estimate',
                                      throttle_duration_sec=5.0)
            return
        self.controller.set_platform(est)
        self.plat_in.accept(est.t, self.now())
        self._try_step()

    def _on_reference(self, msg: PoseStamped) -> None:
        if msg.header.frame_id != self.frame_id:
            self.ref_dropped += 1
            self.get_logger().warning(f'reference in frame {msg.header.frame_id!r}, expected '
                                      f'{self.frame_id!r}: ignored', throttle_duration_sec=5.0)
            return
        p, yaw = reference_from_pose(msg)
        before = self.controller.rejected
        self.supervisor.set_reference(p, yaw)
        if self.controller.rejected > before:
            self.ref_dropped += 1
            self.get_logger().warning('ignored a non-finite reference', throttle_duration_sec=5.0)
        else:
            self.ref_accepted += 1
            self.p_ref, self.yaw_ref = p, yaw

    def _on_body_rates(self, msg: Odometry) -> None:
        w = msg.twist.twist.angular
        self.controller.set_body_rates(stamp_to_sec(msg.header.stamp), (w.x, w.y, w.z))

    def _on_engaged(self, msg: Bool) -> None:
        self._on_autopilot(bool(msg.data), self._autopilot[1])

    def _on_landed(self, msg: Bool) -> None:
        self._on_autopilot(self._autopilot[0], bool(msg.data))

    def _on_autopilot(self, engaged: bool, landed: bool | None) -> None:
        if engaged != self._autopilot[0]:
            self.get_logger().info('the autopilot flies the setpoints: taking over' if engaged
                                   else 'the autopilot no longer flies the setpoints: idle')
        self._autopilot = (engaged, landed)
        self.supervisor.set_autopilot(engaged, landed)

    # -- ticks ----------------------------------------------------------------------------
    def _on_clock(self, msg: Clock) -> None:
        self._tick(stamp_to_sec(msg.clock))

    def _newest(self) -> int | None:
        """Index of the newest tick taken or pending."""
        return self._pending if self._pending is not None else self._last_k

    def _on_timer(self) -> None:
        now, dt = self.now(), self.cfg.mpc.dt
        newest = self._newest()
        if newest is not None and -0.5 * dt < now - (newest + 1) * dt < TIMER_SLACK * dt:
            self._tick_at(newest + 1)
        else:
            self._tick(now)
        # re-armed for the next multiple of dt: the firings stay phase-locked to the grid
        newest = self._newest()
        if newest is not None and self._tick_timer is not None:
            delay = max((newest + 1) * dt - self.now(), MIN_TIMER_DELAY)
            self._tick_timer.timer_period_ns = int(delay * 1e9)
            self._tick_timer.reset()

    def _restart(self, why: str) -> None:
        """A new time base (restarted simulator, looping bag): start the controller afresh."""
        self.get_logger().warning(f'{why}: controller restarted')
        self.restarts += 1
        self._build(self.cfg)
        self.rel_in.reset()
        self.plat_in.reset()
        self.platform_halves.clear()
        self._pending = None
        self._last_k = None
        self._relative = None
        self._wait_timer.cancel()

    def _tick(self, now: float) -> None:
        """The tick of the period `now` falls in."""
        self._tick_at(math.floor(now / self.cfg.mpc.dt + _EPS))

    def _tick_at(self, k: int) -> None:
        """Tick k (at k dt): ticks are counted in integers, so a tick is taken once and the
        grid does not drift at system-clock epochs (where t + dt rounds)."""
        dt = self.cfg.mpc.dt
        if self._last_k is not None and k < self._last_k - round(1.0 / dt):
            self._restart(f'clock jumped back from {self._last_k * dt:.3f} s to '
                          f'{k * dt:.3f} s')
        newest = self._newest()
        if newest is not None and k <= newest:
            return
        if self._pending is not None:           # inputs still missing, next tick due: go
            self.late += 1
            self._step(self._pending)
        if self._last_k is not None:
            self.missed += max(k - self._last_k - 1, 0)
        self._pending = k
        self._pending_wall = time.monotonic()
        if not self._try_step():
            self._wait_timer.timer_period_ns = int(self._budget() * 1e9)
            self._wait_timer.reset()

    def _inputs_ready(self, k: int) -> bool:
        dt = self.cfg.mpc.dt
        t = k * dt
        if self.lockstep:
            # the simulator waits for this setpoint, so its time stands at the tick's (the
            # node clock may not have taken that /clock yet): a sample due more than half a
            # period after the tick comes only after the setpoint
            now, wait = max(self.now(), t), 0.5 * dt
        else:
            now, wait = self.now(), self._budget()
        return (self.rel_in.caught_up(t, now, wait) and self.plat_in.caught_up(t, now, wait))

    def _try_step(self) -> bool:
        if self._pending is None or not self._inputs_ready(self._pending):
            return False
        self._step(self._pending)
        return True

    def _on_wait_expired(self) -> None:
        self._wait_timer.cancel()
        if self._pending is not None:
            self.wait_timeouts += 1
            self._step(self._pending)

    def _step(self, k: int) -> None:
        self._wait_timer.cancel()
        self._pending = None
        t = k * self.cfg.mpc.dt
        ctrl = self.controller
        sp = self.supervisor.step(t)
        if not finite(sp.thrust, sp.rates_A):     # never expected: the core guarantees it
            sp = ctrl.mapper.hold(t, GRAVITY)
        if self.pub_attitude is not None and sp.R_A_Ad is not None:
            m = self._attitude_msg
            m.header.stamp = sec_to_stamp(t)
            set_quat(m.quaternion, rot_to_quat(sp.R_A_Ad))
            self.pub_attitude.publish(m)
        self._setpoint_msg = setpoint_to_msg(sp, self.body_frame_id, self._setpoint_msg)
        self.pub_setpoint.publish(self._setpoint_msg)
        wall = time.monotonic()
        self._last_k = k
        self.steps += 1
        rep = self.supervisor.report
        w = self._win
        w['steps'] += 1
        w['modes'][rep.mode] += 1
        w['compute_ms'].append(rep.compute_ms)
        w['wall'].append(wall)
        if wall - self._pending_wall <= self.cfg.mpc.dt:
            w['on_time'] += 1
        sol = rep.solution
        if sol is not None:
            w['solve_ms'].append(sol.solve_ms)
            w['fallbacks'] += int(sol.fallback)
        if rep.phase != self._phase:
            self.get_logger().info(f'phase: {rep.phase}')
            self._phase = rep.phase
        self.warn_once('hold', rep.mode == 'hold',
                       'no relative state: hold setpoint (hover thrust, zero rates)',
                       'relative state received: MPC active')
        self.warn_once('static', rep.mode == 'static_gravity',
                       'no platform estimate: MPC on the static-gravity model',
                       'platform estimate received: full non-inertial model')
        if self.publish_telemetry and self.pub_telemetry.get_subscription_count():
            self._publish_telemetry(t, sp, 1e3 * (wall - self._pending_wall))
        due = self._next_prediction
        if self.prediction_period > 0.0 and not due - 2 * self.prediction_period < t < due:
            self._next_prediction = t + self.prediction_period
            if rep.solution is not None and self.pub_prediction.get_subscription_count():
                self.pub_prediction.publish(self._prediction(t, rep.solution))
            if self.pub_markers.get_subscription_count():
                self.pub_markers.publish(scene_markers(t, self.frame_id, self.p_ref,
                                                       self._relative))
        ctrl.prepare()       # the next step's QP, now that the setpoint is out

    def _prediction(self, t: float, sol) -> Path:
        """The step's predicted positions p_G_A at t + dt, t + 2 dt, ... as a Path in G."""
        msg = Path()
        msg.header.stamp = sec_to_stamp(t)
        msg.header.frame_id = self.frame_id
        dt = self.cfg.mpc.dt
        poses = []
        for j, p in enumerate(sol.x_pred[:, :3].tolist(), start=1):
            pose = PoseStamped()
            pose.header.stamp = sec_to_stamp(t + j * dt)
            pose.header.frame_id = self.frame_id
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = p
            pose.pose.orientation.w = 1.0
            poses.append(pose)
        msg.poses = poses
        return msg

    def _publish_telemetry(self, t: float, sp, wait_ms: float) -> None:
        rep = self.supervisor.report
        sol, wts = rep.solution, rep.weights
        modes = interface.MPC_MODES
        values = {'mode': modes.index(rep.mode), 'phase': modes.index(rep.phase),
                  'compute_ms': rep.compute_ms, 'prepare_ms': rep.prepare_ms,
                  'latency_ms': wait_ms, 'thrust': sp.thrust, 'saturated': rep.saturated,
                  'tighten': rep.tighten}
        values.update(zip(_RATE_KEYS, sp.rates_A.tolist(), strict=True))
        values.update(zip(_U_KEYS, rep.u_G.tolist(), strict=True))
        values.update(zip(_D_KEYS, rep.d_G.tolist(), strict=True))
        if sol is not None:
            values.update({'solve_ms': sol.solve_ms, 'iterations': sol.iterations,
                           'fallback': sol.fallback})
        if wts is not None:
            values.update({'eta': wts.eta, 'beta_comp': wts.beta_comp})
            q_pos, r = np.asarray(wts.q_pos, dtype=float), np.asarray(wts.r, dtype=float)
            values.update(zip(_Q_POS_KEYS, q_pos.tolist(), strict=True))
            values.update(zip(_R_KEYS, r.tolist(), strict=True))
        msg, index = self._telemetry, self._telemetry_index
        position = [math.nan] * len(index)
        for key, value in values.items():
            position[index[key]] = float(value)
        msg.header.stamp = sec_to_stamp(t)
        msg.position = position
        self.pub_telemetry.publish(msg)

    # -- diagnostics ----------------------------------------------------------------------
    def diagnostics(self):
        now = self.now()
        w = self._win
        values = {}
        values.update(self.rel_in.window(now))
        values.update(self.plat_in.window(now))
        solve = np.asarray(w['solve_ms']) if w['solve_ms'] else np.zeros(1)
        comp = np.asarray(w['compute_ms']) if w['compute_ms'] else np.zeros(1)
        periods = np.diff(w['wall']) * 1e3 if len(w['wall']) > 2 else np.zeros(1)
        mode = self.supervisor.report.mode
        values.update({
            'mode': mode, 'phase': self.supervisor.phase,
            'steps (window)': w['steps'],
            'mode mpc / static_gravity / hold (window)':
                f"{w['modes']['mpc']} / {w['modes']['static_gravity']} / {w['modes']['hold']}",
            'solve ms median': float(np.median(solve)),
            'solve ms p99': float(np.percentile(solve, 99)),
            'solve ms max': float(np.max(solve)),
            'step ms median': float(np.median(comp)),
            'step ms max': float(np.max(comp)),
            'fallbacks (window)': w['fallbacks'],
            'period ms mean': float(np.mean(periods)),
            'period jitter ms (std)': float(np.std(periods)),
            'on time fraction (window)': w['on_time'] / w['steps'] if w['steps'] else 1.0,
            'input wait timeouts': self.wait_timeouts,
            'late steps': self.late,
            'missed ticks': self.missed,
            'time-base restarts': self.restarts,
            'rejected relative states': self.rel_in.dropped,
            'relative states in a wrong frame': self.wrong_frame,
            'rejected platform estimates': self.plat_in.dropped,
            'unpaired platform halves': self.platform_halves.unpaired,
            'references accepted / ignored': f'{self.ref_accepted} / {self.ref_dropped}',
            'actuation delay ms': 1e3 * self.controller.actuation_delay,
            'yaw actuation delay ms': 1e3 * (self.controller.yaw_actuation.delay or 0.0)
            if self.controller.yaw_actuation is not None else 0.0,
            'attitude gains 1/s': ' '.join(f'{k:.2f}' for k in self.controller.mapper.k_att),
            'loop latency ms': self.supervisor.report.latency_ms,
            'confidence c_ukf': self.confidence,
        })
        wts = self.supervisor.report.weights
        if wts is not None:
            values['eta'] = wts.eta
            values['beta_comp'] = wts.beta_comp
        self._win = _new_window()
        if self.steps == 0:
            return WARN, 'no control tick yet (no clock?)', values
        if mode in ('idle', 'spool'):
            return OK, f'{mode}: waiting for the autopilot' if mode == 'idle' else \
                'spool-up for take-off', values
        if mode == 'hold':
            return WARN, 'no relative state: holding (hover thrust, zero rates)', values
        if mode == 'static_gravity':
            return WARN, 'no platform estimate: static-gravity model', values
        if values['fallbacks (window)']:
            return WARN, 'MPC solver fallbacks', values
        return OK, 'mpc', values


def _new_window() -> dict:
    """Per-diagnostics-window accumulators of the control loop."""
    return {'modes': Counter(), 'solve_ms': [], 'compute_ms': [], 'fallbacks': 0,
            'wall': [], 'on_time': 0, 'steps': 0}


def main(args=None) -> int:
    return run(MpcNode, args)


if __name__ == '__main__':
    sys.exit(main())
