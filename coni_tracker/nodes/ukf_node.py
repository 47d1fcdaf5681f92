"""ukf_node: platform UKF over [omega_G, alpha_G, a_app_G] with the preview for the MPC.

Subscribes the preprocessor's pair /ugv/platform/measured/{imu,accel} (paired by stamp).
Publishes:
  /ugv/platform/estimate/{twist,accel}  x_{k|k}, P_{k|k} after each filter update (stamp: the
                                        filter time; only when someone subscribes): once per
                                        control tick (the mean of the tick's measurements, at
                                        their mean time), or with the lever arm in the UKF
                                        (preprocess.lever_arm_in: ukf) per accepted
                                        measurement;
  /ugv/platform/preview/{twist,accel}   the smoothed N_LA-step preview (eq. 2.10) the MPC
                                        uses (stamp: the previewed time t + N_LA dt), for the
                                        last measurement at or before each control tick;
  /ugv/platform/confidence              c_ukf (eq. 2.11), std_msgs/Float64, with the preview.
In a composed process the measurement comes from the preprocessor node and the preview goes
to the MPC node in-process (`LocalLinks`: the objects themselves); the preview topics are
then published only while another process subscribes.
The filter is `coni_tracker.platform.PlatformPipeline` fed at its measurement stage (without
the UKF, variants no_ukf/mpc_only, estimate = preview = the raw measurement).
"""
from __future__ import annotations

import sys

import numpy as np
from geometry_msgs.msg import AccelStamped, AccelWithCovarianceStamped, TwistWithCovarianceStamped
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64

from coni_tracker.nodes import interface
from coni_tracker.nodes.base import DiagnosedNode
from coni_tracker.nodes.conversions import (
    estimate_is_valid,
    estimate_to_msgs,
    finite,
    measurement_from_msgs,
    stamp_ns,
)
from coni_tracker.nodes.diagnostics import OK, WARN
from coni_tracker.nodes.links import subscribed
from coni_tracker.nodes.monitors import HalfPairs, InputMonitor
from coni_tracker.nodes.params import ConfigParameters, declare, refuse_changes
from coni_tracker.nodes.process import run
from coni_tracker.platform import PlatformPipeline
from coni_tracker.stamps import REBASED, REFUSED, StampOrder
from coni_tracker.types import PlatformMeasurement
from coni_tracker.ukf import closes_tick


class UkfNode(DiagnosedNode):
    NODE_NAME = 'ukf'

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self.params = ConfigParameters(self, ('variant', 'preprocess', 'ukf', 'mpc'),
                                       on_change=self._reconfigure)
        self.frame_id = declare(self, 'frame_id', interface.UGV_FRAME,
                                'frame of the outputs (the UGV frame G)', read_only=True)
        stale = declare(self, 'stale_timeout', 0.05,
                        'measurements older than this are reported stale',
                        lo=0.001, hi=10.0, unit='s')
        self.add_on_set_parameters_callback(refuse_changes(['frame_id']))
        self._build(self.params.cfg)
        self.meas_in = InputMonitor('measurement', stale)
        self.order = StampOrder()          # the measurements' time order
        self.published = 0
        self.halves = HalfPairs()          # /measured/imu + /measured/accel of one sample
        self._out = {}                  # publisher -> its (twist, accel) pair, reused
        self.pub_est_twist = self.create_publisher(
            TwistWithCovarianceStamped, interface.ESTIMATE_TWIST, interface.SENSOR_PUB_QOS)
        self.pub_est_accel = self.create_publisher(
            AccelWithCovarianceStamped, interface.ESTIMATE_ACCEL, interface.SENSOR_PUB_QOS)
        self.pub_prev_twist = self.create_linked_publisher(
            TwistWithCovarianceStamped, interface.PREVIEW_TWIST, interface.SENSOR_PUB_QOS)
        self.pub_prev_accel = self.create_linked_publisher(
            AccelWithCovarianceStamped, interface.PREVIEW_ACCEL, interface.SENSOR_PUB_QOS)
        self.pub_conf = self.create_linked_publisher(Float64, interface.CONFIDENCE,
                                                     interface.SENSOR_PUB_QOS)
        if not self.link_in('measurement', self._on_measurement):
            self.create_decoded_subscription(Imu, interface.MEASURED_IMU, self._on_imu,
                                             interface.SENSOR_SUB_QOS)
            self.create_decoded_subscription(AccelStamped, interface.MEASURED_ACCEL, self._on_accel,
                                             interface.SENSOR_SUB_QOS)

    def _build(self, cfg) -> None:
        self.cfg = cfg
        self.pipeline = PlatformPipeline(cfg)
        if hasattr(self, 'meas_in'):
            self.meas_in.reset()

    def _reconfigure(self, cfg) -> None:
        self.get_logger().info('UKF settings changed: filter restarted')
        self._build(cfg)

    # -- pairing of the two halves of one measurement ----------------------------------------
    def _on_imu(self, msg: Imu) -> None:
        self._half(stamp_ns(msg.header.stamp), 0, msg)

    def _on_accel(self, msg: AccelStamped) -> None:
        self._half(stamp_ns(msg.header.stamp), 1, msg)

    def _half(self, key: int, index: int, msg) -> None:
        pair = self.halves.add(key, index, msg)
        if pair is not None:
            self._on_measurement(measurement_from_msgs(*pair))

    # -- filter ---------------------------------------------------------------------------
    def _on_measurement(self, meas: PlatformMeasurement) -> None:
        vals = (meas.t, meas.omega_G, meas.alpha_G, meas.a_app_G, meas.f_imu_G)
        order = self.order.accept(meas.t) if finite(*vals) else REFUSED
        if order == REBASED:
            self.get_logger().warning('measurement time went back for good: filter restarted')
            self._build(self.cfg)
        elif order == REFUSED:
            self.meas_in.drop()
            self.get_logger().warning('dropped a non-finite or out-of-order measurement',
                                      throttle_duration_sec=5.0)
            return
        ukf = self.pipeline.ukf
        updates = (ukf.updates, ukf.filter_updates) if ukf is not None else (0, 0)
        self.pipeline.on_measurement(meas)
        if ukf is not None and ukf.updates == updates[0]:   # refused by the filter
            self.meas_in.drop()
            return
        self.meas_in.accept(meas.t)
        if ukf is not None and ukf.filter_updates == updates[1]:   # batched for the tick
            return
        # the preview's smoothing runs at the rate preview() is called: only when published
        publish_preview = self._serves_tick(meas.t)
        preview = self.pipeline.estimate() if publish_preview or ukf is None else None
        # x_{k|k} only for a subscriber: nobody else reads it
        wanted = subscribed(self.pub_est_twist, self.pub_est_accel)
        estimate = (ukf.estimate() if ukf is not None else preview) if wanted else None
        if not all(estimate_is_valid(e) for e in (preview, estimate) if e is not None):
            self.get_logger().error('non-finite filter output: restarting the filter')
            self._build(self.cfg)
            return
        if publish_preview:
            self.pub_conf.publish(Float64(data=float(preview.confidence)))
            if subscribed(self.pub_prev_twist, self.pub_prev_accel):
                self._publish(preview, self.pub_prev_twist, self.pub_prev_accel)
            self.link_out('preview', preview)
        if estimate is not None:
            self._publish(estimate, self.pub_est_twist, self.pub_est_accel)
        self.published += 1

    def _publish(self, est, pub_twist, pub_accel) -> None:
        """Publish `est` as the (twist, accel) pair (the messages reused per publisher)."""
        self._out[pub_twist] = tw, ac = estimate_to_msgs(est, self.frame_id,
                                                         self._out.get(pub_twist))
        pub_accel.publish(ac)
        pub_twist.publish(tw)

    def _serves_tick(self, t: float) -> bool:
        """True if the measurement at t is the last one at or before a control tick k dt."""
        return closes_tick(t, self.cfg.mpc.dt, self.meas_in.period)

    def diagnostics(self):
        now = self.now()
        ukf = self.pipeline.ukf
        values = self.meas_in.window(now)
        values['unpaired halves'] = self.halves.unpaired
        values['time-base restarts'] = self.order.rebased
        values['published'] = self.published
        values['variant'] = self.cfg.variant
        if ukf is not None:
            values.update({'initialised': ukf.initialised, 'updates': ukf.updates,
                           'rejected by filter': ukf.rejected, 'resets (gaps)': ukf.resets,
                           'covariance repairs': ukf.repairs,
                           'divergence restarts': ukf.divergences})
            if ukf.initialised:
                values['confidence c_ukf'] = float(ukf.confidence())
                values['trace P'] = float(np.trace(ukf.P))
        if not self.meas_in.live(now):
            return WARN, ('no measurement input' if self.meas_in.last is None
                          else 'measurements stale'), values
        if values['measurement dropped (window)']:
            return WARN, 'dropped invalid measurements', values
        return OK, 'ok', values


def main(args=None) -> int:
    return run(UkfNode, args)


if __name__ == '__main__':
    sys.exit(main())
