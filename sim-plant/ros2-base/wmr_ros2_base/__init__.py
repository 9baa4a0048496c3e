"""A simulated differential-drive base that speaks ROS 2 over Zenoh.

Written from the ROS 2 message definitions and the paper's robot model alone, sharing no code
with the controller: the robot's dynamics are integrated here (`robot.py`, the wheel-space model
of docs/control.md with a scheduled slip), every message is encoded and decoded by rosbags
(`ros.py`), and the keys are rmw_zenoh's (`<domain>/<topic>/<type>/<RIHS01 hash>`, with its
33-byte attachment) or zenoh-bridge-ros2dds' (the topic as the key). `cli.py` runs it in
lockstep against a controller: per period it publishes `cmd_vel` (the reference twist, as a
Nav2 local planner would), `imu`, `odom` and `joint_states`, waits for the
`std_msgs/Float64MultiArray` command and applies it.
"""
