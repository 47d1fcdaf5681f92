"""sim_node with uav_link:=mavlink, in-process, against a pymavlink companion on loopback.

The companion answers every ATTITUDE_QUATERNION (sent at 100 Hz of simulated time) with a
SET_ATTITUDE_TARGET stamped at its time_boot_ms (hover throttle, zero rates), like a bridge
forwarding a lockstepped controller. The simulation must advance on that stream alone, start
only after the companion's HEARTBEAT, refuse OFFBOARD before one second of stream and accept it
after, and publish telemetry of the simulated state.
"""
import time

import numpy as np
import pytest

pytest.importorskip('rclpy')
pytest.importorskip('pymavlink')

import ros_support
from mavlink_support import free_port
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu

from coni_tracker.nodes import interface
from coni_tracker.px4.mav import MAIN_OFFBOARD, is_armed, mavlink, mavutil, px4_mode_name
from sim_bridge.sim_node import SimNode

ros_support.isolate()

R = mavlink
DURATION, PERIOD = 2.5, 0.01


class Companion:
    """Heartbeats at 2 Hz wall; one setpoint per telemetry frame; OFFBOARD requests."""

    def __init__(self, port: int):
        self.conn = mavutil.mavlink_connection(f'udpin:127.0.0.1:{port}', source_system=1,
                                               source_component=R.MAV_COMP_ID_ONBOARD_COMPUTER)
        self.heard = False
        self.next_hb = 0.0
        self.telemetry = []          # (time_boot_ms, LOCAL_POSITION_NED z)
        self.attitude_ms = []
        self.acks = []               # (sim time of the request, result)
        self.heartbeats = []
        self.requests = [0.5, 1.3]   # simulated times at which to ask for OFFBOARD

    def pump(self) -> None:
        now = time.monotonic()
        while (m := self.conn.recv_match(blocking=False)) is not None:
            kind = m.get_type()
            self.heard = True
            if kind == 'ATTITUDE_QUATERNION':
                self.attitude_ms.append(m.time_boot_ms)
                self.conn.mav.set_attitude_target_send(m.time_boot_ms, 1, 1, 128,
                                                       [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.5)
                t = m.time_boot_ms * 1e-3
                if self.requests and t >= self.requests[0]:
                    self.requests.pop(0)
                    self.conn.mav.command_long_send(1, 1, R.MAV_CMD_DO_SET_MODE, 0,
                                                    R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                                    MAIN_OFFBOARD, 0, 0, 0, 0, 0)
                    self.acks.append([t, None])
            elif kind == 'LOCAL_POSITION_NED':
                self.telemetry.append((m.time_boot_ms, m.z))
            elif kind == 'COMMAND_ACK' and m.command == R.MAV_CMD_DO_SET_MODE:
                pending = [a for a in self.acks if a[1] is None]
                if pending:
                    pending[0][1] = m.result
            elif kind == 'HEARTBEAT':
                self.heartbeats.append((px4_mode_name(m.custom_mode), is_armed(m.base_mode)))
        if self.heard and now >= self.next_hb:    # udpin: the endpoint's address is known
            if self.next_hb == 0.0:               # first: the telemetry at 100 Hz, as asked
                for msg_id in (R.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                               R.MAVLINK_MSG_ID_LOCAL_POSITION_NED):
                    self.conn.mav.command_long_send(1, 1, R.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                    msg_id, 1e6 / 100, 0, 0, 0, 0, 0)
            self.conn.mav.heartbeat_send(R.MAV_TYPE_ONBOARD_CONTROLLER,
                                         R.MAV_AUTOPILOT_INVALID, 0, 0, R.MAV_STATE_ACTIVE)
            self.next_hb = now + 0.5


@pytest.fixture(scope='module')
def mavlink_run():
    port = free_port()
    companion = Companion(port)
    received = {'imu': 0, 'rel': 0, 'uav': []}
    with ros_support.ros_context() as ctx:
        sim = SimNode(context=ctx, parameter_overrides=[
            Parameter('scenario', value='px4_handover'), Parameter('duration', value=DURATION),
            Parameter('uav_link', value='mavlink'),
            Parameter('mavlink_url', value=f'udpout:127.0.0.1:{port}'),
            Parameter('start_delay', value=0.2), Parameter('linger', value=0.1),
            Parameter('lockstep_timeout', value=5.0)])
        graph = Node('graph', context=ctx)
        graph.create_subscription(Imu, interface.UGV_IMU,
                                  lambda m: received.__setitem__('imu', received['imu'] + 1),
                                  interface.SENSOR_SUB_QOS)
        graph.create_subscription(Odometry, interface.RELATIVE_ODOM,
                                  lambda m: received.__setitem__('rel', received['rel'] + 1),
                                  interface.SENSOR_SUB_QOS)
        graph.create_subscription(Odometry, interface.SIM_UAV_ODOM,
                                  lambda m: received['uav'].append(m.pose.pose.position.z),
                                  interface.COMMAND_QOS)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(sim)
        executor.add_node(graph)
        # without the companion's HEARTBEAT the simulation must not start
        ros_support.spin_until(executor, lambda: False, 1.0)
        state_without_companion = sim.state
        wall0 = time.monotonic()
        deadline = wall0 + 25.0
        while not sim.finished.done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.001)
            companion.pump()
        wall = time.monotonic() - wall0
        result = {'state0': state_without_companion, 'finished': sim.finished.done(),
                  't': sim.sim.t, 'timeouts': sim.lockstep_timeouts,
                  'status': sim.endpoint.status(), 'diag': sim.diagnostics(), 'wall': wall,
                  'truth_z': sim.sim.uav.truth().p_W_A[2]}
        executor.shutdown()
        sim.destroy_node()
        graph.destroy_node()
    companion.conn.close()
    return result, companion, received


def test_the_stream_paces_the_lockstep_to_the_end(mavlink_run):
    result, _, received = mavlink_run
    assert result['state0'] == 'waiting'           # no companion HEARTBEAT yet (it listens)
    assert result['finished'], f"stopped at t = {result['t']:.2f} s"
    assert result['t'] == pytest.approx(DURATION)
    assert result['timeouts'] == 0                 # every period was answered over MAVLink
    n = round(DURATION / PERIOD)
    assert n <= result['status']['setpoints accepted'] <= n + 1
    assert result['status']['setpoints rejected'] == 0
    assert received['imu'] > 0 and received['rel'] > 0
    print(f"\n{DURATION:g} s over MAVLink lockstep in {result['wall']:.1f} s wall")


def test_offboard_refused_before_a_second_of_stream_then_accepted(mavlink_run):
    result, companion, _ = mavlink_run
    (t0, r0), (t1, r1) = companion.acks
    assert t0 < 1.0 and r0 == R.MAV_RESULT_TEMPORARILY_REJECTED
    assert t1 > 1.0 and r1 == R.MAV_RESULT_ACCEPTED
    assert result['status']['mode'] == 'OFFBOARD' and result['status']['armed']
    assert result['status']['failsafes'] == 0
    assert ('AUTO.LOITER', True) in companion.heartbeats       # started armed, holding
    values = result['diag'][2]
    assert values['uav link'] == 'mavlink' and values['px4 mode'] == 'OFFBOARD'


def test_telemetry_is_the_simulated_state_on_the_sim_clock(mavlink_run):
    result, companion, received = mavlink_run
    stamps = [ms for ms, _ in companion.telemetry]
    assert stamps[:3] == [0, 10, 20]
    assert stamps[-1] == round(DURATION * 1e3)
    assert companion.attitude_ms == stamps                      # one frame per period, in order
    # NED z is minus the ENU height: ~1.5 m up (hover throttle = the endpoint's hover)
    zs = [z for _, z in companion.telemetry]
    assert all(-1.8 < z < -1.2 for z in zs)
    assert zs[-1] == pytest.approx(-result['truth_z'], abs=0.05)
    assert received['uav'] and abs(received['uav'][-1] - result['truth_z']) < 0.05


def test_realtime_mode_flies_the_endpoint_on_the_wall_clock():
    """Real time: no pacing by the stream; the hold controller flies until OFFBOARD."""
    port = free_port()
    companion = Companion(port)
    companion.requests = []
    with ros_support.ros_context() as ctx:
        sim = SimNode(context=ctx, parameter_overrides=[
            Parameter('scenario', value='px4_handover'), Parameter('duration', value=1.0),
            Parameter('mode', value='realtime'), Parameter('uav_link', value='mavlink'),
            Parameter('mavlink_url', value=f'udpout:127.0.0.1:{port}'),
            Parameter('wait_for_subscribers', value=0), Parameter('start_delay', value=0.0),
            Parameter('linger', value=0.0)])
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(sim)
        wall0 = time.monotonic()
        while not sim.finished.done() and time.monotonic() < wall0 + 10.0:
            executor.spin_once(timeout_sec=0.001)
            companion.pump()
        wall = time.monotonic() - wall0
        done, status = sim.finished.done(), sim.endpoint.status()
        z = sim.sim.uav.truth().p_W_A[2]
        executor.shutdown()
        sim.destroy_node()
    companion.conn.close()
    assert done and 0.9 < wall < 3.0
    assert status['mode'] == 'AUTO.LOITER' and status['armed']
    assert status['setpoints accepted'] > 10             # the stream arrived meanwhile
    stamps = [ms for ms, _ in companion.telemetry]
    assert stamps and all(ms % 10 == 0 for ms in stamps)  # the 100 Hz grid asked for (sim time)
    assert z == pytest.approx(1.5, abs=0.05)              # held at the initial position


# -- uav_link:=external: the UGV simulated, the UAV from /uav/mavlink/odom ---------------------
EXTERNAL_SCENARIO = """
name: external_test
duration: 1.0
ugv: {yaw: 1.5707963267948966, segments: [], terrain: {roll: 0.0, pitch: 0.0}}
"""


def test_external_mode_needs_realtime(tmp_path):
    from coni_tracker.nodes.params import StartupError
    with ros_support.ros_context() as ctx, pytest.raises(StartupError, match='realtime'):
        SimNode(context=ctx, parameter_overrides=[Parameter('uav_link', value='external')])


def test_external_mode_relative_state_from_uav_odometry(tmp_path):
    """UGV at rest heading north (yaw 90 deg) at the origin; UAV at (1, 2, 1.5) level heading
    east, flying east at 0.5 m/s: in G it is at (2, -1, 1.5), moving at (0, -0.5, 0), yawed
    -90 deg."""
    from coni_tracker.nodes.conversions import relative_state_from_odom, sec_to_stamp, world_odom
    path = tmp_path / 'external.yaml'
    path.write_text(EXTERNAL_SCENARIO)
    rel, truth = [], []
    with ros_support.ros_context() as ctx:
        sim = SimNode(context=ctx, parameter_overrides=[
            Parameter('scenario', value=str(path)), Parameter('noise_scale', value=0.0),
            Parameter('mode', value='realtime'), Parameter('uav_link', value='external'),
            Parameter('start_delay', value=0.1), Parameter('linger', value=0.0)])
        fake = Node('fake_bridge', context=ctx)
        pub = fake.create_publisher(Odometry, interface.MAVLINK_ODOM, interface.SENSOR_PUB_QOS)
        deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
        fake.create_subscription(Odometry, interface.RELATIVE_ODOM, rel.append, deep)
        fake.create_subscription(Imu, interface.UGV_IMU, lambda m: None, interface.SENSOR_SUB_QOS)
        fake.create_subscription(Odometry, interface.SIM_UAV_ODOM, truth.append,
                                 interface.COMMAND_QOS)
        odom = world_odom(0.0, [1.0, 2.0, 1.5], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0],
                          [0.0, 0.0, 0.0], 'world', 'uav')
        publishing = [False]
        sent = []

        def publish():                    # stamped with the sample time, as the bridge does:
            if publishing[0]:             # system time (scenario time from the start on)
                t = sim.get_clock().now().nanoseconds * 1e-9
                odom.header.stamp = sec_to_stamp(t)
                sent.append(t)
                pub.publish(odom)
        fake.create_timer(0.01, publish)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(sim)
        executor.add_node(fake)
        ros_support.spin_until(executor, lambda: False, 0.5)
        assert sim.state == 'waiting' and not rel          # no UAV odometry yet
        publishing[0] = True
        assert ros_support.spin_until(executor, sim.finished.done, 10.0)
        diag = sim.diagnostics()[2]
        ros_support.spin_until(executor, lambda: False, 0.5)   # take what is still in flight
        executor.shutdown()
        sim.destroy_node()
        fake.destroy_node()
    # 100 Hz for 1 s on an idle machine (best effort, read by a deep queue); on a loaded one
    # this executor runs late and takes fewer
    assert len(rel) >= 50
    # one sample per odometry message, at its stamp (the UGV truth of that time)
    stamps = [relative_state_from_odom(m).t for m in rel]
    assert stamps == sorted(set(stamps))
    assert all(min(abs(t - u) for u in sent) < 1e-6 for t in stamps)
    rs = relative_state_from_odom(rel[-1])
    assert rs.p_G_A == pytest.approx([2.0, -1.0, 1.5], abs=1e-6)
    assert rs.v_G_A == pytest.approx([0.0, -0.5, 0.0], abs=1e-6)
    s = np.sqrt(0.5)
    assert rs.q_G_A == pytest.approx([s, 0.0, 0.0, -s], abs=1e-6)
    # /sim/uav/odom: an odometry stamped at or before the truth's stamp, carried at its
    # velocity (0.5 m/s east) to that stamp
    t_truth = relative_state_from_odom(truth[-1]).t
    ages = [t_truth - u for u in sent if 0.0 <= t_truth - u < 0.2]
    x = truth[-1].pose.pose.position.x
    assert any(x == pytest.approx(1.0 + 0.5 * age, abs=1e-6) for age in ages), (x, ages[-3:])
    assert diag['uav odometry received'] > 10


def test_external_truth_takes_the_state_of_its_own_time(tmp_path):
    """The truth at a stamp is the newest UAV state at or before it, carried at its velocity;
    a simulation running behind the UAV's stream does not take a state from its future; a
    stream whose time goes back starts anew."""
    from coni_tracker.nodes.conversions import world_odom
    path = tmp_path / 'external.yaml'
    path.write_text(EXTERNAL_SCENARIO)
    with ros_support.ros_context() as ctx:
        sim = SimNode(context=ctx, parameter_overrides=[
            Parameter('scenario', value=str(path)), Parameter('mode', value='realtime'),
            Parameter('uav_link', value='external')])
        for k in range(5):               # flying east at 2 m/s, a state every 10 ms
            t = 10.0 + 0.01 * k
            sim._on_uav_odom(world_odom(t, [2.0 * t, 0.0, 1.5], [2.0, 0.0, 0.0],
                                        [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 'world', 'uav'))
        between = sim._uav_state_at(10.025)[0]
        behind = sim._uav_state_at(9.97)[0]
        ahead = sim._uav_state_at(10.1)[0]
        sim._on_uav_odom(world_odom(3.0, [0.0, 0.0, 1.0], [0.0, 0.0, 0.0],
                                    [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 'world', 'uav'))
        restarted = sim._uav_state_at(10.025)[0]
        sim.destroy_node()
    assert between[0] == pytest.approx(20.05, abs=1e-9)    # the 10.02 state, 5 ms on
    assert behind[0] == pytest.approx(19.94, abs=1e-9)     # the oldest, carried back
    assert ahead[0] == pytest.approx(20.2, abs=1e-9)       # the newest, carried on
    assert restarted == pytest.approx([0.0, 0.0, 1.0])
