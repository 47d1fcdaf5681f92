"""imu_preprocessor_node: UGV IMU -> platform motion at the G origin (paper Fig. 2, eq. 2.2).

Subscribes /ugv/imu (sensor_msgs/Imu: raw gyro and specific force in the IMU frame, REP-145).
Publishes /ugv/platform/measured/imu (sensor_msgs/Imu in `ugv`: omega_G and a_app_G) and
/ugv/platform/measured/accel (geometry_msgs/AccelStamped in `ugv`: a_app_G, alpha_meas), one
pair per accepted sample with the sample's stamp (in a composed process: the measurement
itself to the UKF node, `LocalLinks`, and the pair only while another process subscribes).
The computation is `coni_tracker.preprocessing.ImuPreprocessor`; non-finite and out-of-order
samples are dropped by it and counted here.
"""
from __future__ import annotations

import sys

import numpy as np
from geometry_msgs.msg import AccelStamped
from sensor_msgs.msg import Imu

from coni_tracker.nodes import interface
from coni_tracker.nodes.base import DiagnosedNode
from coni_tracker.nodes.conversions import imu_sample_from_msg, measurement_to_msgs
from coni_tracker.nodes.diagnostics import OK, WARN
from coni_tracker.nodes.links import subscribed
from coni_tracker.nodes.monitors import InputMonitor
from coni_tracker.nodes.params import ConfigParameters, declare, refuse_changes
from coni_tracker.nodes.process import run
from coni_tracker.preprocessing import ImuPreprocessor


class ImuPreprocessorNode(DiagnosedNode):
    NODE_NAME = 'imu_preprocessor'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.params = ConfigParameters(self, ('preprocess',), on_change=self._reconfigure)
        self.frame_id = declare(self, 'frame_id', interface.UGV_FRAME,
                                'frame of the outputs (the UGV frame G)', read_only=True)
        stale = declare(self, 'stale_timeout', 0.05, 'IMU older than this is reported stale',
                        lo=0.001, hi=10.0, unit='s')
        self.add_on_set_parameters_callback(refuse_changes(['frame_id']))
        self.pre = ImuPreprocessor(self.params.cfg.preprocess)
        self.imu_in = InputMonitor('imu', stale)
        self.time_base_restarts = 0
        self.dropped_before = np.zeros(2, dtype=int)   # core counters of replaced objects
        self.published = 0
        self._rejected_seen = 0
        self._out = None                 # the (Imu, AccelStamped) pair reused for publishing
        self.pub_imu = self.create_linked_publisher(Imu, interface.MEASURED_IMU,
                                                    interface.SENSOR_PUB_QOS)
        self.pub_accel = self.create_linked_publisher(AccelStamped, interface.MEASURED_ACCEL,
                                                      interface.SENSOR_PUB_QOS)
        self.create_decoded_subscription(Imu, interface.UGV_IMU, self._on_imu,
                                         interface.own(interface.SENSOR_SUB_QOS),
                                         qos_overriding_options=interface.OVERRIDABLE)

    def _reconfigure(self, cfg, quiet: bool = False) -> None:
        if not quiet:
            self.get_logger().info('preprocess settings changed: derivative filter restarted')
        self.dropped_before += self.pre.rejected_nonfinite, self.pre.rejected_time
        self.pre = ImuPreprocessor(cfg.preprocess)
        self._rejected_seen = 0
        self.imu_in.reset()

    def _on_imu(self, msg: Imu) -> None:
        sample = imu_sample_from_msg(msg)
        rebased = self.pre.order.rebased
        meas = self.pre.update(sample)
        if self.pre.order.rebased > rebased:      # the IMU's clock went back for good
            self.get_logger().warning('IMU time went back for good: preprocessor restarted')
            self.time_base_restarts += 1
            self._reconfigure(self.params.cfg, quiet=True)
            meas = self.pre.update(sample)
        if self.pre.rejected > self._rejected_seen:
            self.imu_in.drop(self.pre.rejected - self._rejected_seen)
            self._rejected_seen = self.pre.rejected
            return
        self.imu_in.accept(sample.t)
        if meas is None:
            return
        if self._links is None or subscribed(self.pub_imu, self.pub_accel):
            self._out = imu, accel = measurement_to_msgs(meas, self.frame_id, self._out)
            self.pub_imu.publish(imu)
            self.pub_accel.publish(accel)
        self.link_out('measurement', meas)
        self.published += 1

    def diagnostics(self):
        now = self.now()
        values = self.imu_in.window(now)
        values.update({
            'rejected non-finite': int(self.dropped_before[0] + self.pre.rejected_nonfinite),
            'rejected out-of-order': int(self.dropped_before[1] + self.pre.rejected_time),
            'rejected implausible': int(self.pre.rejected_implausible),
            'time-base restarts': self.time_base_restarts,
            'filter resets (gaps)': self.pre.resets,
            'calibrating gyro bias': self.pre.calibrating,
            'published': self.published,
        })
        if not self.imu_in.live(now):
            return WARN, 'no IMU input' if self.imu_in.last is None else 'IMU stale', values
        if values['imu dropped (window)']:
            return WARN, 'dropped invalid IMU samples', values
        return OK, 'ok', values


def main(args=None) -> int:
    return run(ImuPreprocessorNode, args)


if __name__ == '__main__':
    sys.exit(main())
