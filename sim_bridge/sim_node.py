"""sim_node: the closed-loop simulator (`sim_bridge.simulator.Simulator`) as a ROS node.

Subscribes /uav/cmd/rate_thrust (geometry_msgs/TwistStamped: FLU body rates, collective
mass-normalized thrust in twist.linear.z). Publishes the UGV IMU (/ugv/imu), the UAV state
relative to G (/uav/relative/odom), world-frame truth of both vehicles (/sim/ugv/odom,
/sim/uav/odom: nav_msgs/Odometry in `world`), the platform's true a_app_G and alpha_G
(/sim/ugv/accel), the scenario (/sim/scenario, latched YAML) and /clock (simulated time).

Modes:
  lockstep  the simulation advances one control period (`period`) each time the controller
            has answered the previous one (a setpoint stamped at or after the current time);
            results do not depend on machine load. A missing answer is waited for up to
            `lockstep_timeout` of wall time, then the previous setpoint is held (counted).
  realtime  the simulation advances in `realtime_step` steps paced by the wall clock
            (times `realtime_factor`); the latest setpoint is applied at each step.
/clock is published once per `period` of simulated time, after that period's messages.
Both start once `wait_for_subscribers` subscribers are matched on the IMU and relative-state
topics and a setpoint publisher exists, plus `start_delay` for the rest of the graph, and
finish at the scenario's end (`exit_at_end`: the process then exits after `linger`).

UAV link (`uav_link`):
  ros      setpoints from /uav/cmd/rate_thrust (above).
  mavlink  the simulated UAV sits behind a PX4-like MAVLink endpoint
           (`sim_bridge.px4_endpoint.Px4Endpoint`, docs/px4_endpoint.md) at `mavlink_url`: it
           starts armed in AUTO.LOITER (holding its initial position), takes SET_ATTITUDE_TARGET
           body rates + normalized thrust, switches to OFFBOARD when asked and streams
           telemetry as PX4's onboard link does (its default rates, changed by
           MAV_CMD_SET_MESSAGE_INTERVAL; on the simulated time grid, time_boot_ms = simulated
           time). It is polled every 2 ms of wall time. Lockstep
           advances one period per SET_ATTITUDE_TARGET stamped (time_boot_ms) at or after the
           awaited time (0.5 ms tolerance), in any mode: before OFFBOARD the endpoint flies its
           hold controller, but the stream still paces the simulation. The graph is ready when
           the companion's HEARTBEAT has arrived (instead of a setpoint publisher).
  external hybrid: only the UGV is simulated (same scenario, IMU model, relative-state noise);
           the UAV's world state comes from /uav/mavlink/odom (nav_msgs/Odometry: pose in the
           autopilot's local frame = the simulation's world W, ENU; twist in the body frame
           FLU, REP-105, as `world_odom` writes it), e.g. PX4 SITL or a real UAV through the
           MAVLink bridge, or, once it arrives, from /uav/mavlink/ground_truth (a simulated
           autopilot's own truth, e.g. PX4 SITL's SIH: the autopilot's estimate is then what
           it flies on, not what the relative sensor sees). Each message gives one
           relative-state sample (eqs.
           1.1-1.2) at its own stamp (the autopilot's sample time, mapped to this clock by
           the bridge), with the UGV truth of that time: the relative state is as old as the
           odometry, and the controller sees that age; /sim/uav/odom republishes it on the truth
           grid: the newest state stamped at or before each truth stamp, carried at constant
           velocity to it (at most 0.2 s; a simulation running behind the autopilot's stream
           does not take a state from its future). Real time
           on the system clock only (an autopilot flies in real time: a simulated clock that
           slips when the machine is busy would stall the controller while the UAV flies on):
           every stamp, /clock included, is the ROS system time, scenario time 0 at the start,
           and the simulation is paced by that clock (not the monotonic one, which a clock
           adjustment leaves apart from the stamps) and never slips behind it. The graph is
           ready once odometry has arrived. The simulator's own UAV is not integrated.

TF (where tf2_msgs is importable: an apt ROS install; the PyPI wheels lack it): /tf_static
`ugv` -> `ugv_imu` (the scenario's lever arm and mounting) and /tf `world` -> `ugv`, `world` ->
`uav` (each UAV's frame) from truth at `truth_rate`, for RViz; without tf2_msgs, no TF.

Several UAVs (a scenario with `uavs:`, uav_link ros only): each UAV NAME has its own topics
under NAME/ (NAME/uav/relative/odom, NAME/sim/uav/odom, the setpoint NAME/uav/cmd/rate_thrust;
frame id NAME/uav), where the stack under the namespace /NAME finds them; the IMU, the UGV
truth and /clock are shared. Lockstep advances once every UAV has answered the awaited time.

One node, one module: its interface (declared in `__init__`, its parameters typed in
`sim_config.py`), its lockstep and real-time pacing and its UAV links share the simulator's
state; the physics is `sim_bridge.simulator`'s.
"""
from __future__ import annotations

import math
import sys
import time
from collections import deque
from functools import partial

import numpy as np
import yaml
from geometry_msgs.msg import AccelStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import String

from coni_tracker.frames import rot_to_quat, rpy_to_rot
from coni_tracker.nodes import interface
from coni_tracker.nodes.base import DiagnosedNode
from coni_tracker.nodes.conversions import (
    finite,
    imu_sample_to_msg,
    platform_truth_msg,
    relative_state_to_odom,
    sec_to_stamp,
    setpoint_from_msg,
    transform_stamped,
    world_from_odom,
    world_odom,
)
from coni_tracker.nodes.diagnostics import OK, WARN
from coni_tracker.nodes.links import subscribed
from coni_tracker.nodes.params import StartupError, declare_config
from coni_tracker.nodes.process import run
from coni_tracker.params import ConfigError, to_dict
from coni_tracker.types import ImuSample, RelativeState, Setpoint
from sim_bridge.scenario import load_scenario
from sim_bridge.sensors import RelativeSensor, noise_streams, relative_from_world
from sim_bridge.sim_config import SimNodeConfig
from sim_bridge.simulator import Simulator

try:
    from tf2_msgs.msg import TFMessage
except ImportError:          # not among the PyPI wheels: no TF
    TFMessage = None

# sim_bridge.px4_endpoint (pymavlink) is imported in mavlink mode only

_EPS = 1e-9
MAVLINK_POLL = 0.002
"""Wall-clock period [s] of the MAVLink endpoint's poll timer."""
STAMP_TOLERANCE = 0.5e-3
"""Lockstep over MAVLink: time_boot_ms has 1 ms resolution."""
MAX_CATCH_UP = 20
"""Real-time mode: most simulation steps per timer callback when behind the wall clock; beyond
that the simulation slips (runs slower than real time) instead of bursting."""
MAX_TRUTH_EXTRAPOLATION = 0.2
"""external: longest time [s] the UAV's ground truth is carried forward to a truth stamp."""
UAV_STATE_HISTORY = 64
"""external: UAV states kept for the truth stamps (0.64 s at 100 Hz, longer than the
simulation runs behind the UAV's stream)."""


class SimNode(DiagnosedNode):
    NODE_NAME = 'sim'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.cfg = c = declare_config(self, SimNodeConfig, settable=('lockstep_timeout',))
        self.lockstep_timeout = c.lockstep_timeout
        self.frames = {k: getattr(c, f'{k}_frame') for k in ('world', 'ugv', 'imu', 'uav')}
        self.add_post_set_parameters_callback(self._on_params)
        if self.get_parameter('use_sim_time').value:
            raise StartupError('parameter use_sim_time: the simulator publishes /clock and '
                               'must run on wall time')
        try:
            self.scenario = load_scenario(c.scenario, c.scenario_overrides())
        except ConfigError as exc:
            raise StartupError(f'parameter scenario: {exc}') from None
        self.sim = Simulator(self.scenario, fly_uav=c.uav_link != 'external')
        names = list(self.sim.flights)
        if len(names) > 1 and c.uav_link != 'ros':
            raise StartupError(f'parameter uav_link: {c.uav_link}: scenario '
                               f'{self.scenario.name} flies {len(names)} UAVs (uavs:), which '
                               'only uav_link ros does')
        self.uav_frames = {n: interface.within(n, c.uav_frame) for n in names}
        self.commands: dict[str, Setpoint | None] = dict.fromkeys(names)
        self._answered = dict.fromkeys(names, -math.inf)   # latest setpoint stamp per UAV
        self.endpoint = self._make_endpoint() if c.uav_link == 'mavlink' else None
        # external: the UAV states received, (t, p_W_A, v_W_A, R_W_A, omega_A, q_W_A) in time
        # order, the newest last
        self._uav_states: deque[tuple] = deque(maxlen=UAV_STATE_HISTORY)
        self.uav_odoms = 0
        self._uav_odom_wall = 0.0
        n = self.scenario.noise
        self._imu_var = ((n.scale * n.gyro) ** 2, (n.scale * n.accel) ** 2)
        self._rel_sigma = (n.scale * n.position, n.scale * n.velocity, n.scale * n.attitude)
        if self.cfg.uav_link == 'external':   # own noise streams: the simulator's stay untouched
            rng = noise_streams(self.scenario.seed)
            self._ext_sensor = RelativeSensor(*self._rel_sigma, rng['position'],
                                              rng['velocity'], rng['attitude'])
        self.setpoints = self.rejected = self.lockstep_timeouts = self.behind = 0
        self.slip = 0.0          # realtime: simulated time lost against the wall clock [s]
        self.state = 'waiting'
        self.finished = Future()
        self._ready_since: float | None = None
        self._awaiting: float | None = None      # lockstep: sim time whose setpoint we await
        self._await_wall = 0.0
        self._wall0 = self._start_wall = 0.0   # real-time anchor (slips when behind); start
        self._next_truth = 0
        self._next_clock = 0
        self._origin = 0.0       # stamp of scenario time 0: the system time at the start (external)
        self._end_wall: float | None = None
        self._period_wall: list[float] = []

        self.pub_imu = self.create_publisher(Imu, interface.UGV_IMU,
                                             interface.own(interface.SENSOR_PUB_QOS),
                                             qos_overriding_options=interface.OVERRIDABLE)
        within = interface.within
        self.pub_rel = {n: self.create_publisher(Odometry, within(n, interface.RELATIVE_ODOM),
                                                 interface.own(interface.SENSOR_PUB_QOS),
                                                 qos_overriding_options=interface.OVERRIDABLE)
                        for n in names}
        self.pub_ugv = self.create_publisher(Odometry, interface.SIM_UGV_ODOM,
                                             interface.COMMAND_QOS)
        self.pub_uav = {n: self.create_publisher(Odometry, within(n, interface.SIM_UAV_ODOM),
                                                 interface.COMMAND_QOS) for n in names}
        self.pub_accel = self.create_publisher(AccelStamped, interface.SIM_UGV_ACCEL,
                                               interface.COMMAND_QOS)
        self.pub_clock = self.create_publisher(Clock, interface.CLOCK, interface.CLOCK_PUB_QOS)
        self.pub_scenario = self.create_publisher(String, interface.SIM_SCENARIO,
                                                  interface.LATCHED_QOS)
        self.pub_tf = None
        if TFMessage is not None:
            self.pub_tf = self.create_publisher(TFMessage, interface.TF, interface.COMMAND_QOS)
            self.pub_tf_static = self.create_publisher(TFMessage, interface.TF_STATIC,
                                                       interface.LATCHED_QOS)
            imu = self.scenario.imu
            self.pub_tf_static.publish(TFMessage(transforms=[transform_stamped(
                0.0, self.frames['ugv'], self.frames['imu'], imu.lever_arm,
                rot_to_quat(rpy_to_rot(*imu.mount_rpy)))]))
        self._truth_pubs = [self.pub_ugv, self.pub_accel, *self.pub_uav.values(),
                            *([self.pub_tf] if self.pub_tf is not None else [])]
        self.sub_setpoint = {}
        self.sub_uav_odom = None
        if self.cfg.uav_link == 'ros':
            self.sub_setpoint = {n: self.create_decoded_subscription(
                TwistStamped, within(n, interface.SETPOINT),
                partial(self._on_setpoint, n), interface.COMMAND_QOS) for n in names}
        elif self.cfg.uav_link == 'external':
            self.sub_uav_odom = self.create_decoded_subscription(
                Odometry, interface.MAVLINK_ODOM, self._on_uav_odom, interface.SENSOR_SUB_QOS)
            self.create_decoded_subscription(Odometry, interface.MAVLINK_TRUTH, self._on_uav_truth,
                                             interface.SENSOR_SUB_QOS)
        self.uav_source = interface.MAVLINK_ODOM
        self.pub_scenario.publish(String(data=yaml.safe_dump(to_dict(self.scenario),
                                                             sort_keys=False)))
        self._control_timer = self.create_timer(0.05, self._on_control, clock=self._steady)
        self._rt_timer = None
        self._mavlink_timer = None
        if self.endpoint is not None:
            self._mavlink_timer = self.create_timer(MAVLINK_POLL, self._on_mavlink,
                                                    clock=self._steady)
        link = f', MAVLink endpoint at {c.mavlink_url}' if self.endpoint is not None else ''
        fleet = f', UAVs {", ".join(names)}' if len(names) > 1 else ''
        self.get_logger().info(f'scenario {self.scenario.name}: {self.scenario.duration:g} s, '
                               f'{self.cfg.mode} mode{link}{fleet}')

    def _make_endpoint(self):
        from sim_bridge.px4_endpoint import Px4Endpoint
        c = self.cfg
        key = None
        if c.mavlink_signing_key_file:
            from coni_tracker.px4.mav import load_signing_key
            try:
                key = load_signing_key(c.mavlink_signing_key_file)
            except ValueError as exc:
                raise StartupError(f'parameter mavlink_signing_key_file: {exc}') from None
        try:
            return Px4Endpoint(c.mavlink_url, signing_key=key,
                               hover_throttle=c.mavlink_hover_throttle,
                               offboard_loss_timeout=c.offboard_loss_timeout,
                               loss_action=c.loss_action, start_armed=True,
                               start_mode='AUTO.LOITER')
        except ValueError as exc:
            raise StartupError(f'parameter mavlink_url: {exc}') from None

    def destroy_node(self):
        if self.endpoint is not None:
            self.endpoint.close()
            self.endpoint = None
        return super().destroy_node()

    def _on_params(self, params) -> None:
        for p in params:
            if p.name == 'lockstep_timeout':
                self.lockstep_timeout = float(p.value)

    # -- start, watchdog, end --------------------------------------------------------------
    def _graph_ready(self) -> bool:
        if self.cfg.wait_for_subscribers == 0:
            return True
        if self.endpoint is not None:
            commander = self.endpoint.counters['peer heartbeats'] > 0
        elif self.cfg.uav_link == 'external':
            commander = bool(self._uav_states)
        else:
            commander = all(s.get_publisher_count() >= 1 for s in self.sub_setpoint.values())
        n = self.cfg.wait_for_subscribers
        return (self.pub_imu.get_subscription_count() >= n and commander
                and all(p.get_subscription_count() >= n for p in self.pub_rel.values()))

    def _on_control(self) -> None:
        now = time.monotonic()
        if self.state == 'waiting':
            if not self._graph_ready():
                self._ready_since = None
                return
            if self._ready_since is None:
                self._ready_since = now
            if now - self._ready_since >= self.cfg.start_delay:
                self._start()
        elif self.state == 'running' and self.cfg.mode == 'lockstep':
            if self._awaiting is not None and now - self._await_wall > self.lockstep_timeout:
                self.lockstep_timeouts += 1
                self.get_logger().warning(
                    f'no setpoint for t = {self._awaiting:.3f} s within '
                    f'{self.lockstep_timeout:g} s: holding the previous one',
                    throttle_duration_sec=5.0)
                self._lockstep_advance()
        elif self.state == 'done' and self.cfg.exit_at_end and not self.finished.done():
            if now - self._end_wall >= self.cfg.linger:
                self.finished.set_result(True)

    def _start(self) -> None:
        self.state = 'running'
        self._wall0 = self._start_wall = time.monotonic()
        if self.cfg.uav_link == 'external':
            self._origin = self.get_clock().now().nanoseconds * 1e-9
        self._publish(self.sim.advance_fleet({}, 0.0))
        if self.cfg.mode == 'lockstep':
            self._await(self.sim.t)
        else:
            self._rt_timer = self.create_timer(self.cfg.realtime_step, self._on_realtime,
                                               clock=self._steady)
        self.get_logger().info('simulation started')

    def _finish(self) -> None:
        self.state = 'done'
        self._awaiting = None
        self._end_wall = time.monotonic()
        if self._rt_timer is not None:
            self._rt_timer.cancel()
        wall = self._end_wall - self._start_wall
        setpoints, rejected = self._setpoint_counts()
        px4 = ''
        if self.endpoint is not None:
            ep = self.endpoint
            px4 = (f'; PX4 endpoint {ep.mode}, {"armed" if ep.armed else "disarmed"}, '
                   f'{ep.counters["failsafes"]} failsafes')
        self.get_logger().info(
            f'simulation finished: {self.sim.t:.2f} s simulated in {wall:.1f} s wall '
            f'(x{self.sim.t / max(wall, 1e-9):.2f}), {setpoints} setpoints, '
            f'{rejected} rejected, {self.lockstep_timeouts} lockstep timeouts{px4}')

    def _setpoint_counts(self) -> tuple[int, int]:
        if self.endpoint is None:
            return self.setpoints, self.rejected
        c = self.endpoint.counters
        return c['setpoints accepted'], c['setpoints rejected']

    # -- stepping ---------------------------------------------------------------------------
    def _on_setpoint(self, name: str, msg: TwistStamped) -> None:
        sp = setpoint_from_msg(msg)
        if not finite(sp.t, sp.thrust, sp.rates_A):
            self.rejected += 1
            self.get_logger().warning('dropped a non-finite setpoint', throttle_duration_sec=5.0)
            return
        self.setpoints += 1
        self.commands[name] = sp
        self._answered[name] = sp.t
        if (self.cfg.mode == 'lockstep' and self._awaiting is not None
                and min(self._answered.values()) >= self._awaiting - 1e-6):
            self._lockstep_advance()

    def _on_mavlink(self) -> None:
        """Poll the endpoint; in lockstep, each setpoint for the awaited time advances."""
        if self.endpoint is None:
            return
        for sp in self.endpoint.poll(self.sim.t, wall=time.monotonic()):
            if (self.state == 'running' and self.cfg.mode == 'lockstep'
                    and self._awaiting is not None
                    and sp.t >= self._awaiting - STAMP_TOLERANCE):
                self._lockstep_advance()

    def _uav_commands(self) -> dict[str, Setpoint | None]:
        """What each UAV flies next: its latest ROS setpoint, or the endpoint's command."""
        if self.endpoint is None:
            return self.commands
        return {'': self.endpoint.command(self.sim.t, self.sim.uav.truth())}

    def _on_uav_truth(self, msg: Odometry) -> None:
        """external: the UAV's true world state, from the autopilot's simulator."""
        if self.uav_source != interface.MAVLINK_TRUTH:
            self.uav_source = interface.MAVLINK_TRUTH
            self.destroy_subscription(self.sub_uav_odom)    # its estimate is not needed now
            self.get_logger().info('the UAV from the autopilot simulator\'s ground truth')
        self._take_uav(msg)

    def _on_uav_odom(self, msg: Odometry) -> None:
        """external: the UAV's world state (pose in W, twist in the body frame), unless its
        ground truth arrives."""
        if self.uav_source == interface.MAVLINK_ODOM:
            self._take_uav(msg)

    def _take_uav(self, msg: Odometry) -> None:
        try:
            t, p, v, R, omega = world_from_odom(msg)
            ok = finite(t, p, v, R, omega)
        except ValueError:                # a zero quaternion
            ok = False
        if not ok:
            self.rejected += 1
            self.get_logger().warning('dropped non-finite UAV odometry',
                                      throttle_duration_sec=5.0)
            return
        t -= self._origin                 # system time -> scenario time
        states = self._uav_states
        fresh = not states or t > states[-1][0]
        if not fresh:             # its time went back: the states kept are of another time base
            states.clear()
        states.append((t, p, v, R, omega, rot_to_quat(R)))
        self.uav_odoms += 1
        self._uav_odom_wall = time.monotonic()
        if fresh and self.state == 'running' and 0.0 <= t <= self.scenario.duration:
            rs = self._external_relative()
            self.pub_rel[''].publish(relative_state_to_odom(rs, self.frames['ugv'],
                                                            self.uav_frames[''],
                                                            *self._rel_sigma))

    def _external_relative(self) -> RelativeState:
        """external: the relative-state sample of the latest UAV odometry (eqs. 1.1-1.2) with
        the UGV truth at its stamp, with the scenario's noise (stamped in system time)."""
        t, p_W_A, v_W_A, R_W_A, _, _ = self._uav_states[-1]
        g = self.sim.ugv.state(t)
        p, v, R_G_A = relative_from_world(g.p_W_G, g.v_W_G, g.R_W_G, g.omega_G, p_W_A, v_W_A,
                                          R_W_A)
        return self._ext_sensor.measure(t + self._origin, p, v, rot_to_quat(R_G_A))

    def _await(self, t: float) -> None:
        self._awaiting = t
        self._await_wall = time.monotonic()

    def _lockstep_advance(self) -> None:
        self._period_wall.append(time.monotonic() - self._await_wall)
        self._awaiting = None
        step = min(self.cfg.period, self.scenario.duration - self.sim.t)
        self._publish(self.sim.advance_fleet(self._uav_commands(), step))
        if self.sim.t >= self.scenario.duration - _EPS:
            self._finish()
        else:
            self._await(self.sim.t)

    def _on_realtime(self) -> None:
        if self.state != 'running':
            return
        if self.cfg.uav_link == 'external':     # stamps are system time: keep to that clock
            target = self.get_clock().now().nanoseconds * 1e-9 - self._origin
        else:
            target = (time.monotonic() - self._wall0) * self.cfg.realtime_factor
        n = 0
        while self.sim.t + self.cfg.realtime_step <= target + _EPS and n < MAX_CATCH_UP:
            step = min(self.cfg.realtime_step, self.scenario.duration - self.sim.t)
            self._publish_clock(self.sim.t + step)   # the wall clock is there already
            self._publish(self.sim.advance_fleet(self._uav_commands(), step))
            n += 1
            if self.sim.t >= self.scenario.duration - _EPS:
                self._finish()
                return
        if n > 1:
            self.behind += n - 1
        c = self.cfg
        if self.sim.t + c.realtime_step <= target + _EPS and c.uav_link != 'external':
            lost = (target - self.sim.t) / c.realtime_factor         # too far behind: slip
            self._wall0 += lost
            self.slip += lost

    def _publish_clock(self, t: float) -> None:
        """/clock at t if t is on or past the next control period (once per period)."""
        if t + _EPS >= self._next_clock * self.cfg.period:
            self.pub_clock.publish(Clock(clock=sec_to_stamp(t + self._origin)))
            self._next_clock = math.floor(t / self.cfg.period + 1e-6) + 1

    def _publish(self, msgs) -> None:
        """/clock (unless published already), then the sensor messages (in time order) and
        truth on its grid: a controller ticking on /clock has its tick due before the tick's
        data arrives. In real-time mode /clock leaves before the physics step that leads to
        it (the wall clock is there), so its subscribers handle it while the step runs."""
        ugv = self.frames['ugv']
        t = self.sim.t
        self._publish_clock(t)
        for name, m in msgs:
            if isinstance(m, ImuSample):
                if self._origin:
                    m = ImuSample(m.t + self._origin, m.gyro, m.accel)
                self.pub_imu.publish(imu_sample_to_msg(m, self.frames['imu'], *self._imu_var))
                continue
            if self.cfg.uav_link != 'external':       # external: one per odometry message
                self.pub_rel[name].publish(relative_state_to_odom(
                    m, ugv, self.uav_frames[name], *self._rel_sigma))
        if t + _EPS >= self._next_truth / self.cfg.truth_rate and self._truth_wanted():
            self._publish_truth()
            self._next_truth = math.floor(t * self.cfg.truth_rate + 1e-6) + 1
        if self.endpoint is not None and self.endpoint.telemetry_due(t):
            self.endpoint.send_telemetry(t, self.sim.uav.truth())

    def _truth_wanted(self) -> bool:
        return subscribed(*self._truth_pubs)

    def _publish_truth(self) -> None:
        world = self.frames['world']
        t = self.sim.t + self._origin
        g = self.sim.ugv_truth()
        poses = []              # (child frame, p_W, q_W) for TF
        if self.cfg.uav_link != 'external':
            for name, flight in self.sim.flights.items():
                a = flight.uav.truth()
                self.pub_uav[name].publish(world_odom(t, a.p_W_A, a.v_W_A, a.q_W_A, a.omega_A,
                                                      world, self.uav_frames[name]))
                poses.append((self.uav_frames[name], a.p_W_A, a.q_W_A))
        elif self._uav_states:
            p, v, q, omega = self._uav_state_at(self.sim.t)
            self.pub_uav[''].publish(world_odom(t, p, v, q, omega, world, self.uav_frames['']))
            poses.append((self.uav_frames[''], p, q))
        self.pub_ugv.publish(world_odom(t, g.p_W_G, g.v_W_G, g.q_W_G, g.omega_G, world,
                                        self.frames['ugv']))
        if self.pub_tf is not None:
            poses.append((self.frames['ugv'], g.p_W_G, g.q_W_G))
            self.pub_tf.publish(TFMessage(transforms=[
                transform_stamped(t, world, child, p, q) for child, p, q in poses]))
        self.pub_accel.publish(platform_truth_msg(t, g.a_app_G, g.alpha_G,
                                                  self.frames['ugv']))

    def _uav_state_at(self, t: float):
        """external: the UAV's (p_W_A, v_W_A, q_W_A, omega_A) at scenario time t: the newest
        state stamped at or before t (the oldest kept, if all are later), carried at constant
        velocity to t, by at most MAX_TRUTH_EXTRAPOLATION. The autopilot's states arrive in
        bursts, and a held one read as truth beside the moving UGV would show errors that
        are not there (2 cm per 10 ms at 2 m/s); so would a state from after t, taken while
        the simulation runs behind the stream."""
        state = self._uav_states[0]
        for s in reversed(self._uav_states):
            if s[0] <= t:
                state = s
                break
        t_uav, p, v, _, omega, q = state
        dt = min(max(t - t_uav, -MAX_TRUTH_EXTRAPOLATION), MAX_TRUTH_EXTRAPOLATION)
        return p + v * dt, v, q, omega

    # -- diagnostics ------------------------------------------------------------------------
    def diagnostics(self):
        wall = time.monotonic() - self._start_wall if self.state != 'waiting' else 0.0
        periods = np.asarray(self._period_wall) * 1e3 if self._period_wall else np.zeros(1)
        self._period_wall = []
        setpoints, rejected = self._setpoint_counts()
        values = {
            'uav link': self.cfg.uav_link,
            'mode': self.cfg.mode, 'state': self.state, 'scenario': self.scenario.name,
            'sim time [s]': self.sim.t, 'duration [s]': self.scenario.duration,
            'realtime factor': self.sim.t / wall if wall > 0 else 0.0,
            'setpoints received': setpoints, 'setpoints rejected': rejected,
            'lockstep timeouts': self.lockstep_timeouts, 'catch-up steps': self.behind,
            'slip [s]': self.slip,
            'wall ms per period median': float(np.median(periods)),
            'wall ms per period max': float(np.max(periods)),
            'imu subscribers': self.pub_imu.get_subscription_count(),
            'relative-state subscribers': min(p.get_subscription_count()
                                              for p in self.pub_rel.values()),
        }
        failsafes = 0
        stale = False
        if self.cfg.uav_link == 'external':
            age = time.monotonic() - self._uav_odom_wall if self.uav_odoms else float('inf')
            values.update({'uav odometry received': self.uav_odoms,
                           'uav odometry age [s]': age, 'uav source': self.uav_source})
            stale = self.state == 'running' and age > 0.5
        if self.endpoint is not None:
            values.update({f'px4 {k}': v for k, v in self.endpoint.status().items()})
            failsafes = self.endpoint.counters['failsafes']
        if self.state == 'waiting':
            waiting = {'ros': 'subscribers', 'mavlink': 'subscribers and a HEARTBEAT',
                       'external': 'subscribers and UAV odometry'}[self.cfg.uav_link]
            return WARN, f'waiting for {waiting}', values
        if rejected or self.lockstep_timeouts:
            return WARN, 'setpoints missing or rejected', values
        if failsafes:
            return WARN, f'offboard loss failsafe ({failsafes}x)', values
        if stale:
            return WARN, 'UAV odometry stale', values
        return OK, self.state, values


def main(args=None) -> int:
    return run(SimNode, args)


if __name__ == '__main__':
    sys.exit(main())
