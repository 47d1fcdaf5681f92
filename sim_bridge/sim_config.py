"""Typed parameters of sim_node (one ROS parameter per field, `declare_config`)."""
from __future__ import annotations

from dataclasses import dataclass

from coni_tracker import topics
from coni_tracker.params import param

MODES = ('lockstep', 'realtime')
UAV_LINKS = ('ros', 'mavlink', 'external')
LOSS_ACTIONS = ('hold', 'land')


@dataclass(frozen=True)
class SimNodeConfig:
    """The scenario, the pacing, the start and end, the UAV link and the frame ids."""
    scenario: str = param('high_dynamic', doc='scenario YAML path or the name of a shipped one')
    duration: float = param(0.0, 0.0, 3600.0, 's', 'simulated time (0: the scenario\'s)')
    seed: int = param(-1, -1, 2 ** 31 - 1, doc='noise seed (-1: the scenario\'s)')
    noise_scale: float = param(-1.0, -1.0, 100.0, doc='noise scale (-1: the scenario\'s)')
    mode: str = param('lockstep', doc='lockstep or realtime', choices=MODES)
    period: float = param(0.01, 0.001, 0.1, 's', 'the control period: lockstep step '
                                                  '(simulated time per setpoint) and /clock '
                                                  'period')
    realtime_step: float = param(0.005, 0.001, 0.1, 's', 'realtime: simulation step')
    realtime_factor: float = param(1.0, 0.01, 100.0, doc='realtime: simulated seconds per wall '
                                                         'second')
    truth_rate: float = param(100.0, 1.0, 1000.0, 'Hz', 'rate of the truth topics')
    start_delay: float = param(1.0, 0.0, 60.0, 's', 'wall time between the graph being ready '
                                                    'and the start')
    wait_for_subscribers: int = param(1, 0, 100, doc='subscribers to wait for on the IMU and '
                                                     'relative-state topics (0: start at once)')
    lockstep_timeout: float = param(2.0, 0.01, 600.0, 's', 'lockstep: wall time to wait for a '
                                                           'setpoint before holding the '
                                                           'previous one')
    exit_at_end: bool = param(True, doc='exit the process when the scenario ends')
    linger: float = param(0.5, 0.0, 60.0, 's', 'wall time between the end and the exit (lets '
                                               'subscribers receive the last messages)')
    uav_link: str = param('ros', doc='how setpoints reach the simulated UAV: ros '
                                     '(/uav/cmd/rate_thrust), mavlink (a PX4-like endpoint) or '
                                     'external (UGV only; the UAV from /uav/mavlink/odom)',
                          choices=UAV_LINKS)
    mavlink_url: str = param('udpout:127.0.0.1:14540',
                             doc='mavlink: the endpoint\'s connection (PX4 SITL sends to the '
                                 'companion\'s udpin port 14540)')
    mavlink_hover_throttle: float = param(0.5, 0.05, 0.95, doc='mavlink: normalized thrust '
                                                               'that hovers the simulated UAV '
                                                               '(its MPC_THR_HOVER)')
    mavlink_signing_key_file: str = param('', doc='mavlink: MAVLink 2 signing key file (empty: '
                                                  'no signing)')
    offboard_loss_timeout: float = param(0.5, 0.05, 60.0, 's', 'mavlink: offboard loss after '
                                                               'this long without a setpoint '
                                                               '(COM_OF_LOSS_T)')
    loss_action: str = param('hold', doc='mavlink: on offboard loss, hold (AUTO.LOITER) or '
                                         'land (AUTO.LAND)', choices=LOSS_ACTIONS)
    world_frame: str = param(topics.WORLD_FRAME, doc='frame id of the world')
    ugv_frame: str = param(topics.UGV_FRAME, doc='frame id of the ugv')
    imu_frame: str = param(topics.UGV_IMU_FRAME, doc='frame id of the imu')
    uav_frame: str = param(topics.UAV_FRAME, doc='frame id of the uav')

    def validate(self):
        if self.uav_link == 'external' and (self.mode != 'realtime'
                                            or self.realtime_factor != 1.0):
            raise ValueError('external takes the UAV from /uav/mavlink/odom as it flies and '
                             'cannot be lockstepped or slowed; set mode:=realtime and '
                             'realtime_factor:=1.0 (uav_link)')

    def scenario_overrides(self) -> dict:
        """The scenario keys these parameters override (duration, seed, noise scale)."""
        out = {}
        if self.duration > 0.0:
            out['duration'] = self.duration
        if self.seed >= 0:
            out['seed'] = self.seed
        if self.noise_scale >= 0.0:
            out['noise.scale'] = self.noise_scale
        return out
