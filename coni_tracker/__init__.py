"""coni_tracker: UAV companion flight in the non-inertial frame of a moving UGV.

The numeric core (frames, dynamics, preprocessing, UKF, scheduling, MPC, setpoint mapping)
imports no ROS; the ROS 2 nodes are thin wrappers over it.
"""

__version__ = '0.1.0'
