"""Platform motion for the MPC: UGV IMU -> preprocessing -> UKF preview (or raw, no_ukf)."""
from __future__ import annotations

import numpy as np

from coni_tracker.config import ControllerConfig
from coni_tracker.platform_model import alpha_meas_std
from coni_tracker.preprocessing import ImuPreprocessor
from coni_tracker.types import ImuSample, PlatformEstimate, PlatformMeasurement
from coni_tracker.ukf import PlatformUkf


class PlatformPipeline:
    """Feeds one IMU sample at a time; `estimate()` is what the MPC receives.

    With the UKF (variants full, no_aw, no_comp) that is the smoothed N_LA-step preview
    (eq. 2.10) with its covariance and confidence (eq. 2.11). Without it (no_ukf, mpc_only)
    it is the latest preprocessed measurement, with the measurement covariance as P.
    """

    def __init__(self, cfg: ControllerConfig):
        self.cfg = cfg
        pre = cfg.preprocess
        self.preprocessor = ImuPreprocessor(pre)
        self.ukf = (PlatformUkf.from_config(pre, cfg.ukf, tick=cfg.mpc.dt) if cfg.use_ukf
                    else None)
        self.last: PlatformMeasurement | None = None
        u = cfg.ukf
        sigma_alpha = alpha_meas_std(u, pre.alpha_cutoff_hz, u.sigma_omega)
        self._raw_P = np.diag([u.sigma_omega ** 2] * 3 + [sigma_alpha ** 2] * 3
                              + [u.sigma_a ** 2] * 3)

    def on_imu(self, sample: ImuSample) -> PlatformMeasurement | None:
        meas = self.preprocessor.update(sample)
        if meas is None:
            return None
        self.on_measurement(meas)
        return meas

    def on_measurement(self, meas: PlatformMeasurement) -> None:
        """Feed one preprocessed measurement (where the UKF node enters the pipeline)."""
        self.last = meas
        if self.ukf is not None:
            self.ukf.update(meas)

    def estimate(self) -> PlatformEstimate | None:
        if self.last is None:
            return None
        if self.ukf is not None:
            return self.ukf.preview(dt=self.cfg.mpc.dt)
        m = self.last
        return PlatformEstimate(m.t, m.omega_G, m.alpha_G, m.a_app_G, self._raw_P, 1.0)
