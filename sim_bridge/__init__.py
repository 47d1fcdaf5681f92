"""sim_bridge: a pure-Python simulator of a UAV flying over a moving UGV (no ROS).

The UGV is a kinematic 6-DoF rigid body with analytic motion (`ugv.py`), the UAV a rigid body
driven by collective thrust and body rates through first-order actuator lags (`uav.py`), and
the sensors produce what the controller sees: the UGV IMU at a lever arm and the noisy relative
state in the UGV frame G (`sensors.py`, eqs. 1.1-1.2, 1.7). `Simulator` (`simulator.py`) ties
them together behind a small control-loop API; scenarios are typed YAML (`scenario.py`).
"""

from sim_bridge.scenario import Scenario, load_scenario
from sim_bridge.simulator import Simulator, Truth, UavTruth, UgvTruth

__all__ = ['Scenario', 'Simulator', 'Truth', 'UavTruth', 'UgvTruth', 'load_scenario']
