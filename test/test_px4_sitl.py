"""The hybrid job against PX4 SITL itself (opt-in: CONI_TRACKER_PX4_SITL names a built
px4 binary of px4_sitl_default; skipped otherwise, as in CI).

PX4 runs its SIH quadrotor (airframe 10040) headless from a fresh working directory, with the
parameters that let it fly without RC or ground station; its offboard link is the default
one (it sends to 127.0.0.1:14540), so no other PX4 SITL may run on this machine meanwhile.
The demo takes off, flies px4_drive at 1x, lands and waits for the disarm; the flight must
meet the bounds of `hybrid_support.check_flight`. Five flights in a row:
    for i in 1 2 3 4 5; do CONI_TRACKER_PX4_SITL=... pytest test/test_px4_sitl.py; done
CONI_TRACKER_PX4_SETPOINT_MODE=attitude flies on attitude targets (default: rates).
"""
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

BINARY = os.environ.get('CONI_TRACKER_PX4_SITL', '')
SETPOINT_MODE = os.environ.get('CONI_TRACKER_PX4_SETPOINT_MODE', 'rates')
pytestmark = pytest.mark.skipif(not BINARY, reason='CONI_TRACKER_PX4_SITL is not set')

PX4_PARAMS = {'COM_RC_IN_MODE': 4, 'NAV_DLL_ACT': 0, 'COM_RCL_EXCEPT': 4, 'COM_OF_LOSS_T': 1.0,
              'COM_OBL_RC_ACT': 4}
"""No RC or GCS needed; offboard loss after 1 s lands."""


@pytest.fixture(scope='module')
def px4_flight(tmp_path_factory):
    pytest.importorskip('rclpy')
    import ros_support
    from hybrid_support import fly, start_autopilot
    ros_support.isolate()
    binary = Path(BINARY).resolve()
    if not binary.is_file():
        pytest.fail(f'CONI_TRACKER_PX4_SITL={BINARY}: no such file')
    root = tmp_path_factory.mktemp('px4')
    rootfs = root / 'rootfs'
    rootfs.mkdir()
    env = {**os.environ, 'PX4_SYS_AUTOSTART': '10040', 'PX4_SIM_MODEL': 'sihsim_quadx',
           'PX4_SIMULATOR': 'sihsim',
           **{f'PX4_PARAM_{k}': str(v) for k, v in PX4_PARAMS.items()}}
    log = (root / 'px4.log').open('w')
    px4 = start_autopilot([str(binary), '-d', '-w', str(rootfs), str(binary.parents[1] / 'etc')],
                          cwd=rootfs, env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60.0
        while 'Ready for takeoff' not in (root / 'px4.log').read_text(errors='replace'):
            assert px4.poll() is None, (root / 'px4.log').read_text()[-2000:]
            assert time.monotonic() < deadline, 'PX4 SITL did not get ready in 60 s'
            time.sleep(0.5)
        run = fly('udpin:127.0.0.1:14540', root / 'demo', setpoint_mode=SETPOINT_MODE)
    finally:
        px4.send_signal(signal.SIGINT)
        try:
            px4.wait(timeout=15)
        except subprocess.TimeoutExpired:
            px4.kill()
            px4.wait()
        log.close()
        shutil.rmtree(rootfs, ignore_errors=True)
    run['px4_log'] = (root / 'px4.log').read_text(errors='replace')
    return run


def test_px4_takes_off_tracks_lands_and_disarms(px4_flight):
    from hybrid_support import check_flight
    log = px4_flight['px4_log']
    assert 'Takeoff detected' in log and 'Landing detected' in log
    check_flight(px4_flight)
