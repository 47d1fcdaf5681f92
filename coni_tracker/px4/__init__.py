"""The PX4 edge: MAVLink 2 link helpers, the thrust model and the offboard bridge (no ROS)."""
