"""The closed-loop simulator: UGV, UAV and sensors behind a small control-loop API.

    sim = Simulator(load_scenario('high_dynamic'))
    msgs = sim.advance(None, 0.0)              # the t = 0 samples (ImuSample, RelativeState)
    while sim.t < sim.scenario.duration:
        msgs = sim.advance(controller(msgs), 0.01)   # Setpoint held for 10 ms
        truth = sim.truth()                    # for evaluation only

A scenario with `uavs:` flies several UAVs over the one UGV (one IMU): `advance_fleet` takes
a setpoint per UAV name and returns (name, RelativeState) and (None, ImuSample) pairs,
`truth(name)` is one UAV's. Each UAV has its own relative sensor noise streams
(`noise_streams(seed, index)`); they do not interact (no downwash, no collisions).

Sampling: sensor k of rate f is sampled at exactly t = k / f; every sample time is emitted
once, by the `advance` call whose interval (t, t + duration] contains it (the first call also
covers t = 0). The UAV is integrated with RK4 at `uav.physics_rate`, with the steps cut at the
relative-state sample times so each measurement is of the state at its stamp.

Latency (all 0 by default), modelled in world truth: a relative sample of the state at its
stamp t is delivered at t + `relative.latency` (stamped t), an IMU sample at t + `imu.latency`
(stamped t), and a setpoint given at t (the start of its `advance` call) takes effect at
t + `uav.command_latency`; the integrator stops at that instant, and the previous command
holds until then. `advance` returns messages in delivery order.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from coni_tracker.frames import G_W, cross, quat_conjugate, quat_multiply, quat_to_rot, rot_to_quat
from coni_tracker.types import ImuSample, RelativeState, Setpoint
from sim_bridge.scenario import Scenario
from sim_bridge.sensors import ImuSensor, RelativeSensor, noise_streams, relative_from_world
from sim_bridge.uav import UavModel, UavTruth
from sim_bridge.ugv import UgvTrajectory, UgvTruth

_T_EPS = 1e-9  # s, times closer than this are the same instant


@dataclass(frozen=True)
class Truth:
    """Ground truth at time t: both vehicles in W and the UAV relative to G (eqs. 1.1-1.9).

    p_G_A, v_G_A, a_G_A = d^2 p_G_A / dt^2, q_G_A / R_G_A (A -> G); omega_G, alpha_G, a_app_G:
    the platform terms of eq. (1.8); u_G = R_G_W (a_W_A - g_W): the UAV's specific force in G
    (thrust plus drag), the `u` of eq. (1.8) for this simulator's UAV.
    """
    t: float
    ugv: UgvTruth
    uav: UavTruth
    p_G_A: np.ndarray
    v_G_A: np.ndarray
    a_G_A: np.ndarray
    q_G_A: np.ndarray
    R_G_A: np.ndarray
    omega_G: np.ndarray
    alpha_G: np.ndarray
    a_app_G: np.ndarray
    u_G: np.ndarray


def trim_state(ugv: UgvTruth, p_G_A, yaw_G: float, drag: float):
    """UAV world state that holds p_G_A with v_G_A = 0, a_G_A = 0 (eq. 1.3) right now.

    Returns (p_W_A, v_W_A, R_W_A, thrust, omega_A): thrust along the required specific force,
    heading `yaw_G` relative to G, and the body rate R_A_G omega_G that holds the relative
    attitude (eq. 1.9).
    """
    R_W_G, omega_G = ugv.R_W_G, ugv.omega_G
    p_G_A = np.asarray(p_G_A, dtype=float)
    p_W_A = ugv.p_W_G + R_W_G @ p_G_A
    v_W_A = ugv.v_W_G + R_W_G @ cross(omega_G, p_G_A)
    a_W_A = ugv.a_W_G + R_W_G @ (cross(ugv.alpha_G, p_G_A)
                                 + cross(omega_G, cross(omega_G, p_G_A)))
    f_W = a_W_A - G_W + drag * v_W_A
    thrust = float(np.linalg.norm(f_W))
    z = f_W / thrust if thrust > 1e-6 else R_W_G[:, 2]
    x_des = R_W_G @ np.array([math.cos(yaw_G), math.sin(yaw_G), 0.0])
    x = x_des - (x_des @ z) * z
    if np.linalg.norm(x) < 1e-6:  # heading along the thrust axis: any perpendicular will do
        x = cross(R_W_G[:, 1], z)
    x /= np.linalg.norm(x)
    R_W_A = np.column_stack([x, cross(z, x), z])
    omega_A = R_W_A.T @ R_W_G @ omega_G
    return p_W_A, v_W_A, R_W_A, thrust, omega_A


class Flight:
    """One UAV over the UGV: its model, its relative sensor and its delay queues."""

    def __init__(self, name: str, scenario: Scenario, ugv0: UgvTruth, reference, offset,
                 sensor: RelativeSensor):
        self.name = name
        self.relative_sensor = sensor
        u = scenario.uav
        p_G_A0 = np.add(reference.position, offset)
        p, v, R, thrust, omega = trim_state(ugv0, p_G_A0, reference.yaw, u.drag)
        thrust = min(max(thrust, u.thrust_min), u.thrust_max)
        omega = np.clip(omega, -u.rate_max, u.rate_max)
        self.uav = UavModel(u, p, v, rot_to_quat(R), omega, thrust)
        self.hover_setpoint = Setpoint(t=0.0, thrust=thrust, rates_A=omega)
        """The initial command (trim thrust, attitude-holding rates, within the actuator
        limits), active until the first setpoint."""
        self.t = 0.0                    # the UAV's integration time [s]
        self._dt = 1.0 / u.physics_rate
        self._cmd_latency = u.command_latency
        self.rel_queue: deque[RelativeState] = deque()   # sampled, not yet delivered
        self._cmd_queue: deque[tuple[float, Setpoint]] = deque()  # (time it acts, setpoint)

    def command(self, setpoint: Setpoint, t: float) -> None:
        """`setpoint`, given at t, acts from t + `uav.command_latency`."""
        if self._cmd_latency > 0.0:
            self._cmd_queue.append((t + self._cmd_latency, setpoint))
        else:
            self._apply(setpoint)

    def _apply(self, setpoint: Setpoint) -> None:
        self.uav.set_command(setpoint.thrust, np.asarray(setpoint.rates_A, dtype=float))

    def integrate_to(self, t_target: float) -> None:
        """Integrate to t_target, switching to each delayed command at the time it acts."""
        cmds = self._cmd_queue
        while cmds and cmds[0][0] <= t_target + _T_EPS:
            t_act, setpoint = cmds.popleft()
            self._integrate_uav_to(t_act)
            self._apply(setpoint)
        self._integrate_uav_to(t_target)

    def _integrate_uav_to(self, t_target: float) -> None:
        while t_target - self.t > _T_EPS:
            h = t_target - self.t
            if h > self._dt * (1.0 + 1e-6):
                h = self._dt
                self.uav.step(h)
                self.t += h
            else:
                self.uav.step(h)
                self.t = t_target

    def relative_truth(self, ugv_position, ugv: UgvTruth):
        """(p_G_A, v_G_A, q_G_A, R_G_A) from world truth, eqs. (1.1)-(1.2); ugv at the same
        time as the UAV's state, p_W_G = ugv_position."""
        p_W_A, v_W_A, q_W_A = self.uav.pose()
        p, v, R_G_A = relative_from_world(ugv_position, ugv.v_W_G, ugv.R_W_G, ugv.omega_G,
                                          p_W_A, v_W_A, quat_to_rot(q_W_A))
        q_G_A = quat_multiply(quat_conjugate(ugv.q_W_G), q_W_A)
        if q_G_A[0] < 0.0:
            q_G_A = -q_G_A
        return p, v, q_G_A, R_G_A


class Simulator:
    """Simulates one `Scenario`; the controller sees only `advance`'s messages and `t`."""

    def __init__(self, scenario: Scenario, fly_uav: bool = True):
        """`fly_uav` False: only the UGV (its IMU) is simulated; no relative samples, the UAV
        is not integrated (someone else flies it: an autopilot in the hybrid job)."""
        self.scenario = scenario
        self.fly_uav = fly_uav
        self.ugv = UgvTrajectory(scenario.ugv)
        """The UGV's analytic trajectory (truth; tests and plots may query it at any time)."""
        rng = noise_streams(scenario.seed)
        n = scenario.noise
        s = n.scale
        self.imu = ImuSensor(scenario.imu, s * n.gyro, s * n.accel, rng['gyro'], rng['accel'])
        ugv0 = self.ugv.state(0.0)
        self.flights: dict[str, Flight] = {}
        """The UAVs by name (`Scenario.fleet`; one named '' without `uavs:`)."""
        for i, entry in enumerate(scenario.fleet):
            r = rng if i == 0 else noise_streams(scenario.seed, i)
            sensor = RelativeSensor(s * n.position, s * n.velocity, s * n.attitude,
                                    r['position'], r['velocity'], r['attitude'])
            self.flights[entry.name] = Flight(entry.name, scenario, ugv0, entry.reference,
                                              entry.initial_offset, sensor)
        self._t = 0.0
        self._next_imu = 0
        self._next_rel = 0
        self._kin_last: UgvTruth | None = None   # kinematics at the last sample time of advance
        self._rel_latency = scenario.relative.latency
        self._imu_latency = scenario.imu.latency
        self._imu_queue: deque[ImuSample] = deque()       # taken, not delivered yet

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self._t

    def _only(self) -> Flight:
        if len(self.flights) != 1:
            raise ValueError(f'{len(self.flights)} UAVs: name one ({", ".join(self.flights)})')
        return next(iter(self.flights.values()))

    @property
    def uav(self) -> UavModel:
        """The UAV's model (a scenario of one UAV)."""
        return self._only().uav

    @property
    def relative_sensor(self) -> RelativeSensor:
        return self._only().relative_sensor

    @property
    def hover_setpoint(self) -> Setpoint:
        """The initial command of the UAV (a scenario of one UAV; `Flight.hover_setpoint`)."""
        return self._only().hover_setpoint

    def advance(self, setpoint: Setpoint | None, duration: float
                ) -> list[ImuSample | RelativeState]:
        """Hold `setpoint` (None: keep the previous one) for `duration` s; return the messages.

        The messages are all sensor samples delivered in (t, t + duration] (the first call
        also [0]), sorted by delivery time (IMU first at equal times); a relative sample is
        delivered `relative.latency` after its stamp, an IMU sample `imu.latency` after it.
        The setpoint acts from t + `uav.command_latency`; setpoint.t is not used. A scenario of
        one UAV.
        """
        name = self._only().name
        return [m for _, m in self.advance_fleet({name: setpoint}, duration)]

    def advance_fleet(self, setpoints: dict[str, Setpoint | None], duration: float
                      ) -> list[tuple[str | None, ImuSample | RelativeState]]:
        """`advance` for every UAV: `setpoints` by UAV name (a missing name or None keeps its
        previous one); the messages as (None, ImuSample) and (name, RelativeState), sorted
        by delivery time (IMU first, then the UAVs in fleet order at equal times)."""
        if duration < 0.0 or not math.isfinite(duration):
            raise ValueError(f'duration must be finite and >= 0, got {duration}')
        unknown = set(setpoints) - set(self.flights)
        if unknown:
            raise ValueError(f'no UAV named {sorted(unknown)} (fleet: {list(self.flights)})')
        for name, setpoint in setpoints.items():
            if setpoint is not None:
                self.flights[name].command(setpoint, self._t)
        t_end = self._t + duration
        imu_rate, rel_rate = self.scenario.imu.rate, self.scenario.relative.rate

        last_imu = math.floor((t_end + _T_EPS) * imu_rate)
        last_rel = math.floor((t_end + _T_EPS) * rel_rate) if self.fly_uav else -1
        imu_times = np.arange(self._next_imu, last_imu + 1) / imu_rate
        rel_times = np.arange(self._next_rel, last_rel + 1) / rel_rate
        self._next_imu = max(self._next_imu, last_imu + 1)
        self._next_rel = max(self._next_rel, last_rel + 1)
        # one vectorised evaluation of the UGV kinematics for all sample times
        n_imu = len(imu_times)
        kin = self.ugv.kinematics(np.concatenate([imu_times, rel_times]))
        self._kin_last = _take(kin, -1) if len(kin.t) else None
        merged: list[tuple[float, int, str | None, ImuSample | RelativeState]] = []
        if n_imu:
            self._imu_queue.extend(self.imu.sample(_take(kin, slice(0, n_imu))))
        imu_lat = self._imu_latency
        while self._imu_queue and self._imu_queue[0].t + imu_lat <= t_end + _T_EPS:
            m = self._imu_queue.popleft()
            merged.append((m.t + imu_lat, 0, None, m))
        lat = self._rel_latency
        if self.fly_uav:
            rows = [(float(t_k), _take(kin, n_imu + j)) for j, t_k in enumerate(rel_times)]
            positions = [self.ugv.position(t_k) for t_k, _ in rows]
            for order, flight in enumerate(self.flights.values(), start=1):
                queue = flight.rel_queue
                for (t_k, ugv), p_W_G in zip(rows, positions, strict=True):
                    flight.integrate_to(min(t_k, t_end))
                    p, v, q, _ = flight.relative_truth(p_W_G, ugv)
                    queue.append(flight.relative_sensor.measure(t_k, p, v, q))
                flight.integrate_to(t_end)
                flight.t = t_end        # snapped to the simulator's clock (drift < _T_EPS)
                while queue and queue[0].t + lat <= t_end + _T_EPS:
                    m = queue.popleft()
                    merged.append((m.t + lat, order, flight.name, m))
        self._t = t_end
        merged.sort(key=lambda e: e[:2])
        return [(name, m) for _, _, name, m in merged]

    def ugv_truth(self) -> UgvTruth:
        """The UGV's truth at the current time."""
        t = self._t
        kin = self._kin_last     # the batch of `advance` usually ends at t: reuse its last row
        if kin is not None and abs(float(kin.t) - t) > _T_EPS:
            kin = None
        return self.ugv.state(t, kin)

    def truth(self, name: str | None = None) -> Truth:
        """Ground truth at the current time (for evaluation; a controller must not use it) of
        the UAV `name` (None: the only one)."""
        t = self._t
        ugv = self.ugv_truth()
        flight = self._only() if name is None else self.flights[name]
        uav = flight.uav.truth()
        p_G_A, v_G_A, q_G_A, R_G_A = flight.relative_truth(self.ugv.position(t), ugv)
        R_G_W = ugv.R_W_G.T
        w, al = ugv.omega_G, ugv.alpha_G
        # eq. (1.3) solved for a_G_A
        a_G_A = (R_G_W @ (uav.a_W_A - ugv.a_W_G) - 2.0 * cross(w, v_G_A)
                 - cross(al, p_G_A) - cross(w, cross(w, p_G_A)))
        return Truth(t=t, ugv=ugv, uav=uav, p_G_A=p_G_A, v_G_A=v_G_A, a_G_A=a_G_A,
                     q_G_A=q_G_A, R_G_A=R_G_A, omega_G=w, alpha_G=al, a_app_G=ugv.a_app_G,
                     u_G=R_G_W @ (uav.a_W_A - G_W))


def _take(kin: UgvTruth, index) -> UgvTruth:
    """One sample (int) or a slice of a batch of UGV kinematics."""
    return UgvTruth(**{k: v[index] for k, v in kin.__dict__.items()})


__all__ = ['Flight', 'Simulator', 'Truth', 'trim_state']
