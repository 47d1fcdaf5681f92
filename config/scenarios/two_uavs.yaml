# Two UAVs over one UGV: "lead" ahead and to the left of G, "wing" behind and to the right,
# 0.5 m higher, each tracking its own reference in G with its own onboard stack (namespaces
# /lead and /wing). The UGV launches at 2 m/s^2 to 3 m/s, turns left and right at up to
# +-0.8 rad/s (turns entered at 1.6 rad/s^2), brakes to rest, over terrain rocking at 0.04 rad
# and 0.6 Hz; the IMU sits 0.3 m ahead of G. The references are 2.4 m apart: the UAVs know
# nothing of each other, so the references alone keep them apart.
name: two_uavs
duration: 20.0
seed: 0
uavs:
  - name: lead
    reference: {position: [1.0, 0.8, 1.5], yaw: 0.0}
  - name: wing
    reference: {position: [-1.0, -0.8, 2.0], yaw: 0.3}
    initial_offset: [0.1, -0.1, 0.0]
ugv:
  speed: 0.0
  yaw_rate: 0.0
  segments:
    - {duration: 1.0, accel: 0.0, yaw_accel: 0.0}    # at rest
    - {duration: 1.5, accel: 2.0, yaw_accel: 0.0}    # launch: 0 -> 3.0 m/s
    - {duration: 0.5, accel: 0.0, yaw_accel: 1.6}    # left turn in: 0 -> 0.8 rad/s
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}    # 3 m/s at 0.8 rad/s
    - {duration: 1.0, accel: 0.0, yaw_accel: -1.6}   # S-turn: 0.8 -> -0.8 rad/s
    - {duration: 2.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 0.5, accel: 0.0, yaw_accel: 1.6}    # turn out
    - {duration: 1.5, accel: -2.0, yaw_accel: 0.0}   # brake: 3.0 -> 0 m/s
    - {duration: 1.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 1.0, accel: 1.5, yaw_accel: 0.0}    # 0 -> 1.5 m/s
    - {duration: 3.0, accel: 0.0, yaw_accel: 0.0}
    - {duration: 1.0, accel: -1.5, yaw_accel: 0.0}   # stop
    - {duration: 4.0, accel: 0.0, yaw_accel: 0.0}    # at rest to the end
  terrain: {roll: 0.04, pitch: 0.04, frequency: 0.6}
imu:
  lever_arm: [0.3, 0.0, 0.2]
