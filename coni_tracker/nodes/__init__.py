"""ROS 2 nodes over the core: message <-> numpy conversion, parameters, timers, diagnostics.

One module per node (`imu_preprocessor_node`, `ukf_node`, `mpc_node`, `mavlink_bridge_node`;
the simulator node is `sim_bridge.sim_node`; `composed` runs several in one process), the
shared message conversion in `conversions`, topic names, frames and QoS in `interface`,
parameter and diagnostics plumbing in `base`. docs/ros_interface.md documents the interface.
Every computation stays in the core (`coni_tracker.*`).
"""
